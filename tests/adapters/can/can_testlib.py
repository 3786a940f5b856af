"""Helpers shared by the CAN adapter tests (a uniquely named module, importable from the test files)."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
from harness import wait_until

from seiko.adapters.can.driver import CanJointDriver

DEPLOY = Path(__file__).resolve().parents[3] / "deploy" / "can"
REPO = Path(__file__).resolve().parents[3]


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
    Its thread may lag behind the wire on a busy machine: ``flush`` before reading what was sent.
    """

    MARKER_ID = 0x7FF  # no motor of the small rig answers to it; the driver and the emulator ignore it

    def __init__(self, channel: str) -> None:
        import threading

        import can

        self.frames: list[tuple[float, can.Message]] = []
        self._lock = threading.Lock()
        self._markers_seen = 0
        self.bus = can.Bus(interface="virtual", channel=channel)
        self._marker_bus = can.Bus(interface="virtual", channel=channel)
        self.notifier = can.Notifier(self.bus, [self._on_message], timeout=0.05)

    def _on_message(self, msg) -> None:
        with self._lock:
            if msg.arbitration_id == self.MARKER_ID:
                self._markers_seen += 1
            else:
                self.frames.append((msg.timestamp, msg))

    def flush(self, timeout: float = 5.0) -> None:
        """Return once every frame sent before the call is recorded.

        A virtual bus hands a frame to every node's queue as it is sent, so a marker sent now
        arrives after all of them."""
        import can

        with self._lock:
            expected = self._markers_seen + 1
        self._marker_bus.send(can.Message(arbitration_id=self.MARKER_ID, is_extended_id=False))
        if not wait_until(lambda: self._markers_seen >= expected, timeout):
            raise TimeoutError(f"the sniffer did not record its marker within {timeout} s")

    def snapshot(self, arbitration_id: int | None = None, since: float = 0.0):
        """The frames sent since ``since`` (all of them, once ``flush`` has returned)."""
        with self._lock:
            return [
                (t, m)
                for t, m in self.frames
                if t >= since and (arbitration_id is None or m.arbitration_id == arbitration_id)
            ]

    def close(self) -> None:
        self.notifier.stop()
        self.bus.shutdown()
        self._marker_bus.shutdown()


def track(
    driver: CanJointDriver,
    center: np.ndarray,
    amp: float,
    freq: float,
    seconds: float,
    settle: float = 0.5,
    latency: float = 0.02,
) -> np.ndarray:
    """Command q = center + amp sin(2 pi f t) with its velocity; return the |error|
    (samples x joints) after ``settle`` between each feedback and the commands in force
    around its stamp.

    A feedback stamped s is compared with every command sent in [s - latency - gap, s] and
    with the one that was in force at its start, where gap is the silence of that joint's
    feedback before s (the stamp seen before it): the driver holds the last command, so a
    stall of this (test) thread shows up as a later command, and one of the driver or the
    motors' side as a silence the reply that ends it may lag by, not as a tracking error,
    while a joint that does not follow still fails.
    """
    capacity = int(seconds / 0.002) + 1  # at most one command per 2 ms sleep
    stamps = np.full(capacity, np.inf)
    commands = np.zeros((capacity, len(center)))
    errors = []
    w = 2 * math.pi * freq
    seen = np.full(len(center), np.nan)  # each joint's latest feedback stamp seen so far
    gaps = np.zeros(len(center))  # the silence before it
    t0 = time.monotonic()
    for k in range(capacity):
        if (t := time.monotonic() - t0) >= seconds:
            break
        commands[k] = center + amp * math.sin(w * t)
        stamps[k] = time.time()
        driver.command(commands[k], np.full(len(center), amp * w * math.cos(w * t)))
        time.sleep(0.002)
        if t <= settle:
            continue
        state = driver.state()
        new = state.stamps != seen
        gaps[new] = np.nan_to_num(state.stamps - seen, nan=0.0)[new]
        seen = state.stamps.copy()
        error = np.empty(len(center))
        for j, (position, stamp) in enumerate(zip(state.positions, state.stamps)):
            first = max(int(np.searchsorted(stamps[: k + 1], stamp - latency - gaps[j])) - 1, 0)
            last = max(int(np.searchsorted(stamps[: k + 1], stamp)), first + 1)
            error[j] = np.abs(commands[first:last, j] - position).min()
        errors.append(error)
    return np.array(errors)


def assert_tracks(errors: np.ndarray, names) -> None:
    """Every joint follows: a median error of a few mrad, and nine samples in ten within
    30 mrad. The tail is left free: on a loaded machine the driver thread itself stalls
    for tens of ms, which is the scheduler's doing, not the driver's."""
    median, q90 = np.median(errors, axis=0), np.quantile(errors, 0.9, axis=0)
    assert (median < 0.01).all(), dict(zip(names, median.round(4)))
    assert (q90 < 0.03).all(), dict(zip(names, q90.round(4)))
