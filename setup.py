"""The compiled parts of seiko, C++ on Pinocchio's C++ API: ``seiko._linearization`` (the model
terms of each SEIKO step), ``seiko._feasibility`` (the numbers of the feasibility check) and
``seiko._pose_error`` (the pose errors of the QP's pose rows), ``seiko._qp_layout`` (the
stacking arithmetic of the QP) and ``seiko._pose_command`` (a cycle of the pose command filter).

Everything else is declared in pyproject.toml. Each extension compiles against the headers and
libraries that the ``pin`` wheel ships under ``cmeel.prefix`` (Pinocchio, Boost.Python, eigenpy)
and the Eigen headers of ``cmeel-eigen``, both build requirements; each links the very libraries
the runtime's ``pin`` loads (the version is pinned to the same one), which the modules that use
them import first.
"""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

import numpy
from setuptools import Extension, setup


def cmeel_prefix(provides: str) -> Path:
    """The first ``cmeel.prefix`` on the path whose ``include`` has ``provides`` (a build
    environment and the venv may both have one: pin's headers can be in one, Eigen's in the other)."""
    for entry in sys.path:
        include = Path(entry or ".") / "cmeel.prefix" / "include"
        if (include / provides).is_dir():
            return include.parent
    sys.exit(f"building seiko needs {provides} headers under a cmeel.prefix: pip install pin cmeel-eigen")


prefix, eigen = cmeel_prefix("pinocchio"), cmeel_prefix("eigen3")
# SEIKO_MARCH=native (what `make venv` sets) builds the plain-CPython kernels for this CPU: Eigen
# picks its AVX2/FMA kernels at compile time, and the Hessian's product takes half the time. The
# kernels on Pinocchio's C++ API keep the wheel's instruction set: Eigen's fixed-size types must
# have the alignment the pin wheel's libraries were built with.
march = [f"-march={os.environ['SEIKO_MARCH']}"] if os.environ.get("SEIKO_MARCH") else []
python = f"python{sys.version_info.major}{sys.version_info.minor}"


def kernel(name: str, link_pinocchio: bool = True) -> Extension:
    """``seiko.<name>`` from ``seiko/<name>.cpp``, compiled against the pin wheel's Pinocchio
    (``link_pinocchio=False``: its headers alone, a module of plain CPython)."""
    return Extension(
        f"seiko.{name}",
        sources=[f"seiko/{name}.cpp"],
        depends=["seiko/_kernel.hpp", "seiko/_numpy_arguments.hpp"],
        include_dirs=[
            str(prefix / "include"), str(eigen / "include" / "eigen3"),
            sysconfig.get_paths()["include"], numpy.get_include(),
        ],
        library_dirs=[str(prefix / "lib")] if link_pinocchio else [],
        libraries=["pinocchio_default", f"boost_{python}", "eigenpy"] if link_pinocchio else [],
        # The definitions pinocchio's CMake config gives its users: the same layouts as the wheel's build.
        define_macros=[
            ("PINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION", None), ("PINOCCHIO_WITH_COLLISION", None),
            ("BOOST_MPL_LIMIT_LIST_SIZE", "30"), ("BOOST_MPL_LIMIT_VECTOR_SIZE", "30"),
            ("BOOST_MPL_CFG_NO_PREPROCESSED_HEADERS", None), ("NDEBUG", None),
        ],
        extra_compile_args=["-std=c++17", "-O3", "-g0", *([] if link_pinocchio else march)],
        # Where the libraries are beside an installed wheel (site-packages/seiko/ -> cmeel.prefix/lib);
        # an editable checkout finds them already loaded by `import pinocchio`.
        runtime_library_dirs=["$ORIGIN/../cmeel.prefix/lib"] if link_pinocchio else [],
        language="c++",
    )


# One compiler per module, side by side: each of the first two takes ~30 s (Pinocchio's templates).
extensions = [
    kernel("_linearization"), kernel("_feasibility"),
    kernel("_pose_error", link_pinocchio=False), kernel("_qp_layout", link_pinocchio=False),
    kernel("_pose_command", link_pinocchio=False),
]
setup(ext_modules=extensions, options={"build_ext": {"parallel": 2}})
