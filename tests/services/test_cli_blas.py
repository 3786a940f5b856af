"""A ``seiko`` process runs numpy's BLAS on one thread unless its environment asks for more.

Each case starts a fresh interpreter that imports the command line first, as ``seiko`` does,
then asks the OpenBLAS that numpy loaded how many threads it runs.
"""

from __future__ import annotations

import os
import subprocess
import sys

ASK_OPENBLAS = """
import seiko.services.cli
import ctypes, glob, os
import numpy
libraries = glob.glob(os.path.join(os.path.dirname(numpy.__file__), os.pardir, "numpy.libs", "libscipy_openblas*.so*"))
assert libraries, "numpy's OpenBLAS not found"
print(ctypes.CDLL(libraries[0]).scipy_openblas_get_num_threads64_())
"""


def blas_threads(**environment: str) -> int:
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    env.update(environment)
    done = subprocess.run([sys.executable, "-c", ASK_OPENBLAS], capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr
    return int(done.stdout)


def test_blas_runs_on_one_thread_by_default():
    assert blas_threads() == 1


def test_the_environment_still_decides():
    assert blas_threads(OPENBLAS_NUM_THREADS="2") == 2
