"""``seiko operator ... --record FILE.jsonl``: the operator's command stream, to a file.

``SessionRecorder`` is the ``OperatorClient``'s recorder (it hands over every message it sends
while it holds the lease); each becomes a line of the session format (``seiko.recording``),
stamped with the operator loop's clock (its time is the recording's: t = 0 where the loop's
clock starts), written at once (line-buffered: a crash loses at most the line being written).
The robot's statuses say when it acted on each message (``Status.applied``): those ticks are
written as they come, as ``applied`` lines, from the client's status thread (hence the lock).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from seiko.contact import ContactAction
from seiko.protocol import EffectorCommand, WrenchFrame
from seiko.recording import (
    BaseWrenchMessage,
    ContactMessage,
    EffectorsMessage,
    PushMessage,
    SessionHeader,
    applied_line,
    header_line,
    message_line,
)
from seiko.services.operator.client import OperatorClient


class SessionRecorder:
    def __init__(self, path: str | Path, header: SessionHeader, clock: Callable[[], float]) -> None:
        self.path = Path(path)
        self.clock = clock
        self._last = 0.0
        self._lock = threading.Lock()
        self.count = 0
        self._file = open(self.path, "w", buffering=1)  # noqa: SIM115 - open for the session, closed by close()
        self._file.write(header_line(header) + "\n")

    @classmethod
    def for_client(cls, path: str | Path, client: OperatorClient, input_name: str, clock: Callable[[], float],
                   clock_kind: str, robot_ticks: int | None) -> SessionRecorder:
        """A recorder of ``client``'s session, its header from the robot's ``info``; attached to
        the client (it records from now on). ``robot_ticks``: the robot's ticks at the clock's 0."""
        info = client.info() or {}
        header = SessionHeader(
            robot_id=client.keys.robot_id,
            preset=str(info.get("preset", "")),
            rate_hz=float(info.get("rate_hz", 500.0)),
            operator=client.identity,
            input=input_name,
            clock=clock_kind,
            started=time.time() - clock(),
            robot_ticks=robot_ticks,
        )
        recorder = cls(path, header, clock)
        client.recorder = recorder
        return recorder

    def _now(self) -> float:
        # Never back in time (a robot clock starts again from 0 when the robot restarts).
        self._last = max(self._last, self.clock())
        return self._last

    def _write(self, line: Callable[[float], str], message: bool = True) -> None:
        """``line(t)`` at the time now; t and the line taken together, so lines written from two
        threads stay in the order of their times."""
        with self._lock:
            if self._file.closed:  # a status may come in after the session ended
                return
            self._file.write(line(self._now()) + "\n")
            self.count += message

    def effectors(self, commands: list[EffectorCommand], seq: int) -> None:
        self._write(lambda t: message_line(EffectorsMessage(t, tuple(commands), seq)))

    def contact(self, effector: str, action: ContactAction, seq: int) -> None:
        self._write(lambda t: message_line(ContactMessage(t, effector, action, seq)))

    def base_wrench(self, wrench: np.ndarray, frame: WrenchFrame, seq: int) -> None:
        values = tuple(float(x) for x in wrench)
        self._write(lambda t: message_line(BaseWrenchMessage(t, values, frame, seq)))

    def push(self, effector: str, wrench: np.ndarray) -> None:
        values = tuple(float(x) for x in wrench)
        self._write(lambda t: message_line(PushMessage(t, effector, values)))

    def applied(self, entries: list[tuple[int, int]]) -> None:
        self._write(lambda t: applied_line(t, entries), message=False)

    def close(self) -> None:
        with self._lock:
            self._file.close()
