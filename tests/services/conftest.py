"""Real processes over real Zenoh sessions on loopback: the robot service, adapters, operators.

Each test gets its own port (the ``stack`` fixture of ``tests/support/harness.py``), so tests
never see each other's traffic.
"""

from harness import stack  # noqa: F401 - the fixture
