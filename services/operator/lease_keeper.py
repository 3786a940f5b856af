"""Keeping the operator's lease: notice that it is gone, say why, and ask for it again.

The robot ends a lease on its own (docs/protocol.md, "The lease"): when its holder is silent for
2 s (a stalled operator: the *idle timeout*), when the holder's liveliness token disappears (its
network or process was gone past the Zenoh lease: *connection lost*), on a release, or because
the robot service restarted (every token it gave is void). Someone else may hold it by the time
we notice (*taken by another*). ``LeaseKeeper`` is the one place every input (scenario, keyboard,
gamepad, replay) keeps its lease, polled once per period by the operator loop (``loop``):

- it reads every ``status``: the holder it names, the robot's tick count and status sequence
  (going back: the robot restarted) and the events the robot words lease changes in;
- when the status names another holder than us (a status stamped after our grant: older ones
  may predate it), the lease is lost: ``loss`` says why, the log says it once;
- it then asks for the lease again without blocking the loop (``OperatorClient.ask_control``),
  at once and then with a backoff (``first_retry`` doubling up to ``max_retry``), and logs each
  new refusal reason once, and the recovery. When the status left the cause to a guess (its
  words were in a status we missed), the first answer settles it before the log says it: from
  another Zenoh session than the one that granted the lease, the robot service restarted.

``line()`` is the state in a few words, for the keyboard screen.
"""

from __future__ import annotations

import logging
import re
import time
from collections.abc import Callable
from dataclasses import dataclass
from enum import Enum

from seiko.protocol import ControlAction, Status
from seiko.services.operator.client import OperatorClient, PendingControl

log = logging.getLogger("seiko.operator")

SILENT_ROBOT = 2.0  # s without a status (due every 50 ms) before the screen says so: not just a busy machine


class LossCause(Enum):
    ROBOT_RESTARTED = "robot restarted"
    IDLE_TIMEOUT = "idle timeout"
    CONNECTION_LOST = "connection lost"
    TAKEN = "taken by another"
    RELEASED = "released"
    ENDED = "ended"  # the robot did not say why (its words were in a status we missed)


@dataclass(frozen=True)
class LeaseLoss:
    cause: LossCause
    detail: str  # the robot's own words when it gave them, else what we saw
    at: float  # when we noticed (the keeper's clock)


RESTARTED = "the robot service restarted: its lease tokens are void"
GUESSES = (LossCause.TAKEN, LossCause.ENDED)  # causes read from the holder alone, not the robot's words


def loss_cause(status: Status, identity: str, restarted: bool) -> tuple[LossCause, str]:
    """Why ``identity`` no longer holds the lease, from the status that says so."""
    if restarted:
        return LossCause.ROBOT_RESTARTED, RESTARTED
    # The robot words its lease changes in ``events`` (seiko.services.robot.lease): "lease: X
    # lost E (no command for 2.0 s)", "... (liveliness token gone)", "... (preempted by
    # supervisor S)", "lease: X released E". X whole: not alice in alice-2.
    named = re.compile(rf"(?<![\w-]){re.escape(identity)}(?![\w-])")
    for event in status.events:
        if not named.search(event):
            continue
        if "no command for" in event:
            return LossCause.IDLE_TIMEOUT, event
        if "preempted" in event:
            return LossCause.TAKEN, event
        if "lost" in event:
            return LossCause.CONNECTION_LOST, event
        if "released" in event:
            return LossCause.RELEASED, event
    if any(event.startswith("initialized from") for event in status.events):
        return LossCause.ROBOT_RESTARTED, RESTARTED
    if status.lease_holder:
        return LossCause.TAKEN, f"{status.lease_holder} holds it now"
    return LossCause.ENDED, "nobody holds it now"


class LeaseKeeper:
    def __init__(
        self, client: OperatorClient, first_retry: float = 0.2, max_retry: float = 2.0, request_timeout: float = 1.0,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.client = client
        self.first_retry, self.max_retry, self.request_timeout = first_retry, max_retry, request_timeout
        self.clock = clock
        self.statuses = client.follow_status()
        self.loss: LeaseLoss | None = None  # the last loss (kept after a recovery, for the screen)
        self.recoveries = 0
        self._ticks = -1
        self._status_seq = 0
        self._last_status = clock()
        self._pending: PendingControl | None = None
        self._retry_at = 0.0
        self._delay = first_retry
        self._refusal: str | None = None
        self._unsaid = False  # a guessed cause, logged once the first answer settled it

    @property
    def holding(self) -> bool:
        return self.client.holding_lease

    def update(self) -> None:
        """Once per period: read the new statuses; without the lease, ask for it again."""
        now = self.clock()
        while self.statuses:
            self._read(self.statuses.popleft(), now)
        if not self.holding:
            self._ask(now)

    def _read(self, status: Status, now: float) -> None:
        # Both restart with the robot service (from 0 and 1): whichever it reached before.
        restarted = status.ticks < self._ticks or status.header.seq < self._status_seq
        self._ticks, self._status_seq = status.ticks, status.header.seq
        self._last_status = now
        if not self.holding:
            return
        if not restarted and (self.client.holds_its_lease(status) or status.header.stamp <= self.client.lease_stamp):
            return
        cause, detail = loss_cause(status, self.client.identity, restarted)
        self.loss = LeaseLoss(cause, detail, now)
        self.client.drop_lease()
        self._delay, self._retry_at, self._refusal = self.first_retry, now, None
        self._unsaid = cause in GUESSES
        if not self._unsaid:
            self._say_loss()

    def _say_loss(self) -> None:
        log.warning("lease lost (%s): %s; asking for it again", self.loss.cause.value, self.loss.detail)
        self._unsaid = False

    def _settle(self, answer: PendingControl) -> None:
        """The first answer after a guessed loss: from a new robot service, it restarted."""
        granter = self.client.lease_granter
        if answer.reply is not None and granter and answer.replier and answer.replier != granter:
            holder = answer.reply.holder
            detail = RESTARTED + (f"; {holder} holds it now" if holder and holder != self.client.identity else "")
            self.loss = LeaseLoss(LossCause.ROBOT_RESTARTED, detail, self.loss.at)
        self._say_loss()

    def _ask(self, now: float) -> None:
        if self._pending is None:
            if now >= self._retry_at:
                self._pending = self.client.ask_control(ControlAction.ACQUIRE, self.request_timeout)
            return
        if not self._pending.poll():
            return
        answer, self._pending = self._pending, None
        if self._unsaid:
            self._settle(answer)
        reply = answer.reply
        if reply is not None and reply.granted:
            self.client.take_lease(answer)
            self.recoveries += 1
            lost = f" after {now - self.loss.at:.1f} s ({self.loss.cause.value})" if self.loss else ""
            log.info("%s holds the lease of %s again%s", self.client.identity, self.client.keys.prefix, lost)
            return
        reason = reply.reason if reply is not None else "no robot answered"
        if reason != self._refusal:
            log.warning("lease refused: %s; asking again every %.1f s at most", reason, self.max_retry)
            self._refusal = reason
        self._retry_at = now + self._delay
        self._delay = min(2.0 * self._delay, self.max_retry)

    def line(self) -> str:
        """The lease's state in a few words: held, or lost, why, and what the keeper does about it."""
        now = self.clock()
        silent = now - self._last_status
        robot = f"; no status from the robot for {silent:.0f} s" if silent > SILENT_ROBOT else ""
        if self.holding:
            again = f" (again, after: {self.loss.cause.value})" if self.loss else ""
            return f"lease held{again}{robot}"
        why = f"lost ({self.loss.cause.value}: {self.loss.detail})" if self.loss else "not held"
        if self._pending is not None:
            doing = "asking for it"
        else:
            doing = f"asking again in {max(0.0, self._retry_at - now):.1f} s"
        refused = f" [{self._refusal}]" if self._refusal else ""
        return f"lease {why}; {doing}{refused}{robot}"
