"""``seiko operator ... --record FILE.jsonl``: the operator's command stream, to a file.

``SessionRecorder`` is the ``OperatorClient``'s recorder (it hands over every message it sends
while it holds the lease); each becomes a line of the session format (``seiko.recording``),
stamped with the operator loop's clock (its time is the recording's: t = 0 where the loop's
clock starts), written at once (line-buffered: a crash loses at most the line being written).
"""

from __future__ import annotations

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
    Message,
    PushMessage,
    SessionHeader,
    header_line,
    message_line,
)
from seiko.services.operator.client import OperatorClient


class SessionRecorder:
    def __init__(self, path: str | Path, header: SessionHeader, clock: Callable[[], float]) -> None:
        self.path = Path(path)
        self.clock = clock
        self._last = 0.0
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

    def _write(self, message: Message) -> None:
        self._file.write(message_line(message) + "\n")
        self.count += 1

    def effectors(self, commands: list[EffectorCommand]) -> None:
        self._write(EffectorsMessage(self._now(), tuple(commands)))

    def contact(self, effector: str, action: ContactAction) -> None:
        self._write(ContactMessage(self._now(), effector, action))

    def base_wrench(self, wrench: np.ndarray, frame: WrenchFrame) -> None:
        self._write(BaseWrenchMessage(self._now(), tuple(float(x) for x in wrench), frame))

    def push(self, effector: str, wrench: np.ndarray) -> None:
        self._write(PushMessage(self._now(), effector, tuple(float(x) for x in wrench)))

    def close(self) -> None:
        self._file.close()
