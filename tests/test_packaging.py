"""One import root: the wheel installs ``seiko`` only (``seiko.services``, ``seiko.adapters``
inside it), so it installs beside the distributions named ``services`` or ``adapters``.

The package list in ``pyproject.toml`` is checked against the folders (setuptools' ``find``
cannot map ``services/`` to ``seiko.services``, so the packages are listed by hand). The
integration test builds the wheel, installs it into a fresh virtual environment next to the
``adapters`` distribution from the package index, and runs ``seiko --help`` there (the wheel
compiles the extensions ``seiko._linearization``, ``_feasibility``, ``_pose_error`` and ``_qp_layout``, which
must import from the installed package).
"""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest
from source_tree import REPO, packages, setuptools_config


def test_every_folder_of_the_three_parts_is_a_listed_package():
    """A new subpackage (or data folder) left out of ``packages`` would silently be missing from the wheel."""
    roots = {REPO / folder: name for name, folder in setuptools_config()["package-dir"].items()}
    on_disk = set()
    for root, name in roots.items():
        for folder in [root, *root.rglob("*")]:
            if folder.is_dir() and folder.name != "__pycache__":
                on_disk.add(".".join([name, *folder.relative_to(root).parts]))
    assert set(packages()) == on_disk
    for package, folder in packages().items():
        assert (folder / "__init__.py").exists() or not list(folder.glob("*.py")), f"{package} has code but no __init__.py"


# --- the wheel beside the `adapters` distribution ---------------------------------------------------------

# Run in the fresh environment: where everything comes from.
PROBE = r"""
import hashlib, base64, importlib.metadata as metadata, importlib.util, json, sys, traceback
import seiko, seiko.adapters.can.zenoh_bus, seiko.services.cli, seiko.linearization
import seiko._linearization, seiko._feasibility, seiko._pose_error, seiko._qp_layout

def changed_files(dist):
    # The files of `dist` whose content differs from its RECORD (what another wheel overwrote).
    changed = []
    for file in dist.files or ():
        if file.hash is None:
            continue
        digest = base64.urlsafe_b64encode(hashlib.new(file.hash.mode, file.locate().read_bytes()).digest()).rstrip(b"=")
        if digest.decode() != file.hash.value:
            changed.append(str(file))
    return changed

ours = metadata.distribution("seiko-teleop")
theirs = metadata.distribution("adapters")
package = theirs.locate_file("adapters")
try:
    import adapters
    adapters_import = {"version": getattr(adapters, "__version__", None)}
except ModuleNotFoundError as error:  # its own dependencies are not installed (--no-deps)
    frames = [f.filename for f in traceback.extract_tb(error.__traceback__) if f.filename.startswith(str(package))]
    adapters_import = {"missing": error.name, "raised_in": frames[-1] if frames else None}
print(json.dumps({
    "seiko": seiko.__file__,
    "seiko.services": seiko.services.cli.__file__,
    "seiko.adapters": seiko.adapters.can.zenoh_bus.__file__,
    **{m.__name__: m.__file__ for m in (seiko._linearization, seiko._feasibility, seiko._pose_error, seiko._qp_layout)},
    "adapters": importlib.util.find_spec("adapters").origin,
    "adapters_record": str(theirs.locate_file("adapters/__init__.py")),
    "adapters_version": theirs.version,
    "adapters_changed": changed_files(theirs),
    "adapters_import": adapters_import,
    "services": getattr(importlib.util.find_spec("services"), "origin", None),
    "our_top_level": sorted({f.parts[0] for f in ours.files if f.parts[0] != ".."}),
    "can_interface": [ep.value for ep in metadata.entry_points(group="can.interface") if ep.name == "zenoh"],
    "finders": [getattr(f, "__module__", "") + "." + getattr(f, "__name__", type(f).__name__) for f in sys.meta_path],
}))
"""


def run(*args: str | Path, cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([str(a) for a in args], cwd=cwd, env=env, capture_output=True, text=True)


def build_wheel(tmp_path: Path) -> Path:
    """Our wheel, built from a copy of the sources (an in-tree build would reuse a stale ``build/``)."""
    source = tmp_path / "source"
    # Not the extension an editable install compiled into the checkout: the wheel compiles its own.
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "*.so")
    for folder in set(setuptools_config()["package-dir"].values()):
        shutil.copytree(REPO / folder, source / folder, ignore=ignore)
    for name in ("pyproject.toml", "setup.py", "README.md"):
        shutil.copy(REPO / name, source / name)
    wheels = tmp_path / "wheels"
    built = run(sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--wheel-dir", wheels, source,
                cwd=tmp_path)
    assert built.returncode == 0, built.stdout + built.stderr
    (wheel,) = wheels.glob("seiko_teleop-*.whl")
    return wheel


def runtime_path_file() -> str:
    """A ``.pth`` for the fresh environment: our runtime dependencies from this environment, without
    our editable install. A path line does not run the ``.pth`` files in that folder, so theirs
    (the compiled robotics libraries' path set-up) are copied, all but our distribution's own."""
    here = Path(sysconfig.get_path("purelib"))
    # Our distribution as installed here (not the egg-info an in-tree build leaves in the repository).
    installed = importlib.metadata.distributions(name="seiko-teleop", path=[str(here)])
    editable = {here / str(f) for dist in installed for f in dist.files or () if f.suffix == ".pth"}
    lines = [str(here)]
    for pth in sorted(here.glob("*.pth")):
        if pth not in editable:
            lines += pth.read_text().splitlines()
    return "\n".join(lines) + "\n"


@pytest.mark.integration
def test_the_wheel_installs_beside_the_adapters_distribution_and_runs(tmp_path: Path):
    wheel = build_wheel(tmp_path)
    venv = tmp_path / "fresh"
    made = run(sys.executable, "-m", "venv", "--without-pip", venv, cwd=tmp_path)
    assert made.returncode == 0, made.stderr
    python = venv / "bin" / "python"
    site_packages = Path(run(python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))", cwd=tmp_path)
                         .stdout.strip())
    # The other distribution first, then ours: a top-level `adapters` in our wheel would overwrite its files.
    theirs = run(sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", "adapters", cwd=tmp_path)
    if theirs.returncode != 0:
        pytest.fail("could not install the `adapters` distribution from the package index (is it reachable?):\n"
                    + theirs.stdout + theirs.stderr)
    ours = run(sys.executable, "-m", "pip", "--python", python, "install", "--no-deps", wheel, cwd=tmp_path)
    assert ours.returncode == 0, ours.stdout + ours.stderr
    (site_packages / "seiko_test_runtime.pth").write_text(runtime_path_file())
    # Outside the repository, so that neither its folders nor PYTHONPATH can stand in for the wheel.
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME", "VIRTUAL_ENV")}

    helped = run(venv / "bin" / "seiko", "--help", cwd=tmp_path, env=env)
    assert helped.returncode == 0, helped.stdout + helped.stderr
    assert all(command in helped.stdout for command in ("robot", "operator", "adapter", "monitor", "demo"))

    probe = run(python, "-c", PROBE, cwd=tmp_path, env=env)
    assert probe.returncode == 0, probe.stderr
    found = json.loads(probe.stdout)
    kernels = ("seiko._linearization", "seiko._feasibility", "seiko._pose_error", "seiko._qp_layout")
    for name in ("seiko", "seiko.services", "seiko.adapters", *kernels):
        assert Path(found[name]).is_relative_to(site_packages / "seiko"), (name, found[name])
    name, version = wheel.name.split("-")[:2]
    assert found["our_top_level"] == ["seiko", f"{name}-{version}.dist-info"]
    assert found["services"] is None  # no top-level `services` from us
    # `adapters` is still the index's: its own files, unchanged, and `import adapters` runs its
    # code — which stops, with --no-deps, at one of its own dependencies (transformers, torch).
    assert Path(found["adapters"]) == Path(found["adapters_record"])
    assert Path(found["adapters"]).is_relative_to(site_packages)
    assert found["adapters_changed"] == []
    imported = found["adapters_import"]
    if "version" in imported:
        assert imported["version"] == found["adapters_version"]
    else:
        assert imported["raised_in"] is not None and not imported["missing"].startswith("seiko"), imported
    assert found["can_interface"] == ["seiko.adapters.can.zenoh_bus:ZenohCanBus"]
    assert not any("__editable__" in finder for finder in found["finders"]), found["finders"]
