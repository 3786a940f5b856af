"""The services' process fixtures (``Stack``, ``Process``), for runs through real processes.

They live in ``tests/services/conftest.py``; loaded here by path (the test tree has no packages).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

_path = Path(__file__).resolve().parents[2] / "services" / "conftest.py"
_spec = importlib.util.spec_from_file_location("services_conftest", _path)
services_conftest = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(services_conftest)

Process = services_conftest.Process
stack = services_conftest.stack  # the fixture: processes of one test on their own port
