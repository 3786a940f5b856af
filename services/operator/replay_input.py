"""``seiko operator --input replay:FILE.jsonl``: a recorded session played again over Zenoh.

``ReplayInput`` sends each recorded message when its time comes, on the clock the session was
recorded on (``seiko.recording``): contact requests, base wrenches and pushes as they were
sent; each period, the newest effector commands that came due in it — or nothing, where the
recording has nothing, so that a recorded silence is one again (and freezes the robot as it
did). Without the lease, messages wait (the robot would refuse them): they go, in order, once
it is back. It ends with its last message.
"""

from __future__ import annotations

import logging
from collections import deque

from seiko.protocol import EffectorCommand
from seiko.recording import BaseWrenchMessage, ContactMessage, EffectorsMessage, PushMessage, Recording
from seiko.services.operator.client import OperatorClient

log = logging.getLogger("seiko.operator")


class ReplayInput:
    name = "replay"

    def __init__(self, recording: Recording) -> None:
        self.recording = recording
        self.pending = deque(recording.messages)

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand] | None:
        due: EffectorsMessage | None = None
        while client.holding_lease and self.pending and self.pending[0].t <= elapsed:
            message = self.pending.popleft()
            if isinstance(message, EffectorsMessage):
                due = message
            elif isinstance(message, ContactMessage):
                client.send_contact(message.effector, message.action.value)
                log.info("t=%.2f s: %s %s", elapsed, message.action.value, message.effector)
            elif isinstance(message, BaseWrenchMessage):
                client.send_base_wrench(message.wrench, message.frame)
            elif isinstance(message, PushMessage):
                client.send_push(message.effector, message.wrench)
        return list(due.commands) if due is not None else None

    def finished(self, elapsed: float) -> bool:
        return not self.pending and elapsed >= self.recording.duration
