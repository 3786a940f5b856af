"""Helpers shared by the CAN adapter tests (a uniquely named module, importable from the test files)."""

from __future__ import annotations

import socket
from pathlib import Path

DEPLOY = Path(__file__).resolve().parents[3] / "deploy" / "can"
REPO = Path(__file__).resolve().parents[3]


def free_port() -> int:
    """A TCP port on 127.0.0.1 that was free a moment ago."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


SMALL_MIT_MAP = """
[driver]
rate_hz = 500.0
command_timeout = 0.1
damping_timeout = 0.3
reply_timeout = 0.1
enable_timeout = 0.5

[channels.can0]
interface = "virtual"

[[joints]]
name = "dm"
channel = "can0"
protocol = "mit"
can_id = 0x01
master_id = 0x11
actuator = "dm4310"
gear_ratio = 2.0
direction = -1
offset = 0.3
kp = 20.0
kd = 0.8
damping_kd = 0.6
position_limits = [-1.0, 1.0]
velocity_limit = 10.0
torque_limit = 15.0

[[joints]]
name = "ak"
channel = "can0"
protocol = "mit"
can_id = 0x02
master_id = 0x00
actuator = "ak80_9"
kp = 30.0
kd = 1.0
position_limits = [-2.0, 2.0]
velocity_limit = 20.0
torque_limit = 10.0
"""


class Sniffer:
    """Records every frame on a virtual channel (a second node on the same wire).

    Frames are stamped with the virtual bus's send time (``time.time()``), not
    with when this sniffer's thread got round to them, so compare with ``time.time()``.
    """

    def __init__(self, channel: str) -> None:
        import threading

        import can

        self.frames: list[tuple[float, can.Message]] = []
        self._lock = threading.Lock()
        self.bus = can.Bus(interface="virtual", channel=channel)
        self.notifier = can.Notifier(self.bus, [self._on_message], timeout=0.05)

    def _on_message(self, msg) -> None:
        with self._lock:
            self.frames.append((msg.timestamp, msg))

    def snapshot(self, arbitration_id: int | None = None, since: float = 0.0):
        with self._lock:
            return [
                (t, m)
                for t, m in self.frames
                if t >= since and (arbitration_id is None or m.arbitration_id == arbitration_id)
            ]

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()


def wait_until(predicate, timeout: float, interval: float = 0.005) -> bool:
    """Poll ``predicate`` until true or ``timeout`` s passed; returns its last value."""
    import time

    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
