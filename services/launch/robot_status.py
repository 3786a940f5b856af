"""A launcher's view of the robot: its ``status`` over Zenoh, as one line.

``StatusWatch`` subscribes to ``seiko/<id>/status`` (~20 Hz) from a session of its own that
connects to the robot service's endpoint, and keeps the newest status with the control rate it
measures from the ticks; ``status_line`` writes that as what a person starting a stack wants to
see: is it running, at what rate, how long a step takes, who holds the lease.
"""

from __future__ import annotations

import json
import logging
import threading
from collections import deque

import zenoh

from seiko.protocol import Keys, ProtocolError, Status
from seiko.services import session as zsession

log = logging.getLogger("seiko.up")


class StatusWatch:
    """The newest ``status`` of one robot, and its tick rate over the last ``window`` s.

    The rate is timed by the statuses' send stamps, not their arrival: on a busy machine they
    arrive in bursts (two ticks apart, a microsecond apart), the robot sent them 50 ms apart.
    """

    def __init__(self, endpoint: str, robot_id: str, window: float = 1.0) -> None:
        config = zsession.zenoh_config(listen=("tcp/127.0.0.1:0",), connect=(endpoint,))
        self.session = zenoh.open(zenoh.Config.from_json5(json.dumps(config)))
        self.window = window
        self._lock = threading.Lock()
        self._latest: Status | None = None
        self._ticks: deque[tuple[float, int]] = deque()  # (send stamp, ticks)
        self._subscriber = self.session.declare_subscriber(Keys(robot_id).status, self._on_status)

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            status = Status.decode(sample.payload.to_bytes())
        except ProtocolError as error:
            log.debug("malformed status: %s", error)
            return
        stamp = status.header.stamp
        with self._lock:
            self._latest = status
            if self._ticks and not (status.ticks > self._ticks[-1][1] and stamp > self._ticks[-1][0]):
                self._ticks.clear()  # a restarted robot (or a status out of order)
            self._ticks.append((stamp, status.ticks))
            while stamp - self._ticks[0][0] > self.window:
                self._ticks.popleft()

    @property
    def latest(self) -> Status | None:
        with self._lock:
            return self._latest

    def rate(self) -> float | None:
        """Control steps per second over the last ``window``; None over less than half of it."""
        with self._lock:
            if len(self._ticks) < 2 or self._ticks[-1][0] - self._ticks[0][0] < self.window / 2:
                return None
            (t0, n0), (t1, n1) = self._ticks[0], self._ticks[-1]
            return (n1 - n0) / (t1 - t0)

    def close(self) -> None:
        try:
            self._subscriber.undeclare()
        finally:
            zsession.close_session(self.session)


def status_line(status: Status | None, rate: float | None, progress: str = "") -> str:
    """``robot running  498 Hz  step 520 us  lease demo-operator  scenario 3.2 / 13 s``."""
    if status is None:
        return "robot: waiting for its status" + (f"  {progress}" if progress else "")
    parts = [
        f"robot {status.state}",
        f"{rate:.0f} Hz" if rate is not None else "- Hz",
        f"step {status.step_time_us:.0f} us",
        f"lease {status.lease_holder or 'nobody'}",
    ]
    if status.faults:
        parts.append(f"fault: {status.faults[-1]}")
    if progress:
        parts.append(progress)
    return "  ".join(parts)
