"""Runs of the simulated robot through the real processes (``tests/support/harness.py``)."""

from harness import stack  # noqa: F401 - the fixture
