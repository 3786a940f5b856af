"""Two "machines" and the network between them, made of Linux network namespaces.

::

    operator host            wan (the relay)                robot host
    ┌──────────────┐ veth ┌──────────────────────┐ veth ┌──────────────┐
    │ op0 10.77.1.2├──────┤10.77.1.1    10.77.2.1├──────┤rb0 10.77.2.2 │
    └──────────────┘      └──────────────────────┘      └──────────────┘

The operator host has a route to 10.77.1.0/24 only and ``wan`` does not forward (IP forwarding
is off in a new namespace), so the only way between the hosts is a relay running in ``wan``:
the operator dials ``10.77.1.1``, the relay passes the traffic, with faults, to ``10.77.2.2``.
Each namespace has its own loopback, ports and interfaces, so addresses never clash with the
machine's, nor with another test run's (names carry the pid). Nothing leaves the machine.
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from dataclasses import dataclass, field

OPERATOR_ADDRESS = "10.77.1.2"
RELAY_OPERATOR_SIDE = "10.77.1.1"  # what the operator dials: in the router certificate's SANs
RELAY_ROBOT_SIDE = "10.77.2.1"
ROBOT_ADDRESS = "10.77.2.2"

_counter = itertools.count()


def unavailable() -> str | None:
    """Why namespaces cannot be made here, or None."""
    if os.geteuid() != 0:
        return "network namespaces need root (run the tests as root)"
    if shutil.which("ip") is None:
        return "no `ip` command (apt-get install iproute2)"
    probe = f"seiko-probe-{os.getpid()}"
    made = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f"`ip netns add` failed: {made.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    subprocess.run(["ip", *args], check=True, capture_output=True, text=True)


@dataclass
class Lab:
    """The three namespaces of one test; ``create`` then, always, ``delete``."""

    prefix: str = field(default_factory=lambda: f"seiko{os.getpid()}x{next(_counter)}")
    created: list[str] = field(default_factory=list)

    @property
    def operator(self) -> str:
        return f"{self.prefix}-op"

    @property
    def wan(self) -> str:
        return f"{self.prefix}-wan"

    @property
    def robot(self) -> str:
        return f"{self.prefix}-rb"

    def create(self) -> None:
        for name in (self.operator, self.wan, self.robot):
            _ip("netns", "add", name)
            self.created.append(name)
            _ip("-n", name, "link", "set", "lo", "up")
        # Each veth pair is made inside the namespaces: the machine's own namespace never sees it.
        _ip("-n", self.operator, "link", "add", "op0", "type", "veth", "peer", "name", "wan-op", "netns", self.wan)
        _ip("-n", self.robot, "link", "add", "rb0", "type", "veth", "peer", "name", "wan-rb", "netns", self.wan)
        for namespace, interface, address in (
            (self.operator, "op0", OPERATOR_ADDRESS),
            (self.wan, "wan-op", RELAY_OPERATOR_SIDE),
            (self.wan, "wan-rb", RELAY_ROBOT_SIDE),
            (self.robot, "rb0", ROBOT_ADDRESS),
        ):
            _ip("-n", namespace, "addr", "add", f"{address}/24", "dev", interface)
            _ip("-n", namespace, "link", "set", interface, "up")

    def exec_prefix(self, namespace: str) -> list[str]:
        """Prepend to a command to run it on that "host"."""
        return ["ip", "netns", "exec", namespace]

    def delete(self) -> None:
        """Remove the namespaces (their veths go with them). Stop their processes first."""
        for name in reversed(self.created):
            subprocess.run(["ip", "netns", "del", name], capture_output=True)
        self.created.clear()
