"""The operator's side of the protocol over Zenoh: the lease, commands, and the robot's status.

``OperatorClient`` is what every operator input (scenario, keyboard, gamepad, replay) drives: it
acquires the robot's ``control`` lease for the effectors it drives (all of them unless told
otherwise; as the supervisor, with the robot's supervisor key, whoever holds them), declares the
operator's liveliness, publishes effector commands, contact requests, base wrenches and
simulated pushes (and hands what it sends to a session recorder, when one is attached), and
keeps the newest ``status`` with the rejections and events the robot reported. Keeping the
lease through losses is ``lease_keeper``'s job.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import zenoh

from seiko.contact import ContactAction
from seiko.protocol import (
    ContactCommand,
    ControlAction,
    ControlReply,
    ControlRequest,
    EffectorCommand,
    EffectorCommands,
    Keys,
    Kind,
    ProtocolError,
    Sequencer,
    Status,
    Wrench,
    WrenchFrame,
    decode_info,
)
from seiko.services import session as zsession

log = logging.getLogger("seiko.operator")

STATUS_BACKLOG = 256  # statuses a follower may fall behind by (~13 s at 20 Hz) before the oldest go


class Recorder(Protocol):
    """Where the client copies what it sends (``services.operator.recorder``)."""

    def effectors(self, commands: list[EffectorCommand], seq: int) -> None: ...
    def contact(self, effector: str, action: ContactAction, seq: int) -> None: ...
    def base_wrench(self, wrench: np.ndarray, frame: WrenchFrame, seq: int) -> None: ...
    def push(self, effector: str, wrench: np.ndarray) -> None: ...
    def applied(self, entries: list[tuple[int, int]]) -> None: ...  # (seq, tick), from a status thread


class PendingControl:
    """A control request on its way to the robot: ``poll()`` it until it is over, without
    blocking (an input's loop keeps streaming meanwhile), or ``wait()`` for it."""

    def __init__(self, replies: zenoh.handlers.Handler) -> None:
        self._replies = replies
        self.reply: ControlReply | None = None  # the robot's answer (None: nobody answered)
        self.replier = ""  # who answered: its Zenoh session (a restarted robot service is a new one)
        self.done = False

    def _take(self, reply: zenoh.Reply) -> None:
        if reply.ok is None or self.reply is not None:
            return
        try:
            self.reply = ControlReply.decode(reply.ok.payload.to_bytes())
        except ProtocolError as error:
            log.warning("malformed control reply: %s", error)
            return
        self.replier = str(reply.replier_id.zid) if reply.replier_id is not None else ""

    def poll(self) -> bool:
        """True once the request is over: answered, or timed out with no answer."""
        while not self.done and self.reply is None:
            try:
                reply = self._replies.try_recv()
            except zenoh.ZError:  # the query is over: every answer is in, or its timeout passed
                self.done = True
                break
            if reply is None:
                return False
            self._take(reply)
        self.done = True  # one robot answers a control request: its first answer is the one
        return True

    def wait(self) -> ControlReply | None:
        for reply in self._replies:
            self._take(reply)
            if self.reply is not None:
                break
        self.done = True
        return self.reply


class OperatorClient:
    """The operator's side of the protocol: lease, commands, status.

    ``effectors``: those this operator drives, the lease it asks for (empty: all of them).
    ``supervisor_key``: the robot's supervisor key: ``acquire`` then takes the effectors from
    whoever holds them (docs/protocol.md, *The lease*). ``endpoints``: where the session
    connects, named when no robot answers.
    """

    def __init__(
        self, session: zenoh.Session, keys: Keys, identity: str, effectors: Sequence[str] = (),
        supervisor_key: str | None = None, endpoints: Sequence[str] = (),
    ) -> None:
        self.session = session
        self.keys = keys
        self.identity = identity
        self.wanted = list(effectors)
        self.supervisor_key = supervisor_key
        self.effectors: list[str] = []  # what the robot's last granted reply says this client holds
        self.endpoints = list(endpoints)
        self.sequencer = Sequencer(identity)
        self._status_lock = threading.Lock()
        self.status: Status | None = None
        self.status_count = 0
        self.rejections: list[tuple[str, int]] = []
        self.events: list[str] = []
        self._followers: list[deque[Status]] = []
        self.holding_lease = False
        # The robot's stamp on the reply that granted the lease: statuses stamped before it may
        # still name the previous holder (they were on their way while the grant went out).
        self.lease_stamp = 0.0
        self.lease_granter = ""  # the Zenoh session of the robot service that granted it
        self.recorder: Recorder | None = None
        self._effector_pub = zsession.declare_publisher(session, keys.cmd_effectors, "cmd/effectors")
        self._contact_pub = zsession.declare_publisher(session, keys.cmd_contacts, "cmd/contacts")
        self._base_wrench_pub = zsession.declare_publisher(session, keys.cmd_base_wrench, "cmd/base_wrench")
        self._push_pubs: dict[str, zenoh.Publisher] = {}
        self._status_sub = session.declare_subscriber(keys.status, self._on_status)
        self._token = session.liveliness().declare_token(keys.alive("operator", identity))

    def _on_status(self, sample: zenoh.Sample) -> None:
        try:
            status = Status.decode(sample.payload.to_bytes())
        except ProtocolError as error:
            log.warning("malformed status: %s", error)
            return
        with self._status_lock:
            self.status = status
            self.status_count += 1
            self.rejections.extend(status.rejections)
            self.events.extend(status.events)
            self.events.extend(f"fault: {fault}" for fault in status.faults)
            for follower in self._followers:
                follower.append(status)
        recorder = self.recorder
        if recorder is not None:
            mine = [(seq, tick) for sender, seq, tick in status.applied if sender == self.identity]
            if mine:
                recorder.applied(mine)

    def follow_status(self) -> deque[Status]:
        """Every status from now on, in order, for one more reader that pops them (``popleft``)
        at its own pace; bounded (``STATUS_BACKLOG``): a reader that stops reading loses the oldest."""
        follower: deque[Status] = deque(maxlen=STATUS_BACKLOG)
        with self._status_lock:
            self._followers.append(follower)
        return follower

    def latest_status(self) -> Status | None:
        with self._status_lock:
            return self.status

    def drain_rejections(self) -> list[tuple[str, int]]:
        with self._status_lock:
            rejections, self.rejections = self.rejections, []
            return rejections

    def drain_events(self) -> list[str]:
        """Events and faults the robot reported since the last call."""
        with self._status_lock:
            events, self.events = self.events, []
            return events

    def wait_for_status(self, timeout: float) -> Status | None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            status = self.latest_status()
            if status is not None:
                return status
            time.sleep(0.01)
        return None

    def info(self, timeout: float = 2.0) -> dict | None:
        for reply in self.session.get(self.keys.info, timeout=timeout):
            if reply.ok is not None:
                return decode_info(reply.ok.payload.to_bytes())
        return None

    def ask_control(self, action: ControlAction, timeout: float = 2.0) -> PendingControl:
        """Send a control request — an acquire of this client's effectors (a supervisor's with its
        key), or a release of all it holds; its answer comes later (``PendingControl``)."""
        acquire = ControlAction(action) is ControlAction.ACQUIRE
        supervise = acquire and self.supervisor_key is not None
        request = ControlRequest(
            self.sequencer.header(Kind.CONTROL_REQUEST), action, self.wanted if acquire else [], supervise,
            self.supervisor_key if supervise else "",
        )
        return PendingControl(self.session.get(self.keys.control, payload=request.encode(), timeout=timeout))

    def request_control(self, action: ControlAction, timeout: float = 2.0) -> ControlReply | None:
        return self.ask_control(action, timeout).wait()

    def take_lease(self, answer: PendingControl) -> None:
        """The robot granted the lease (``answer``): every command carries its token from now on."""
        self.holding_lease = True
        self.sequencer.lease = answer.reply.lease
        self.lease_stamp = answer.reply.header.stamp
        self.lease_granter = answer.replier
        self.effectors = list(answer.reply.effectors)

    def drop_lease(self) -> None:
        """The lease is gone (the robot ended it): its token is void."""
        self.holding_lease = False
        self.sequencer.lease = 0
        self.effectors = []

    def acquire(self, timeout: float = 10.0, stop: threading.Event | None = None) -> bool:
        """Ask for the lease of this client's effectors until granted, ``timeout`` or ``stop``
        (Ctrl-C); logs why it is refused."""
        stop = stop or threading.Event()
        deadline = time.monotonic() + timeout
        last_reason = None
        while time.monotonic() < deadline and not stop.is_set():
            answer = self.ask_control(ControlAction.ACQUIRE)
            reply = answer.wait()
            if reply is not None and reply.granted:
                self.take_lease(answer)
                log.info("%s holds the lease of %s on %s", self.identity, ", ".join(self.effectors), self.keys.prefix)
                return True
            reason = reply.reason if reply else self.no_answer()
            if reason != last_reason:
                log.warning("lease refused: %s", reason)
                last_reason = reason
            stop.wait(0.2)
        return False

    def no_answer(self) -> str:
        """Why no robot answered, naming where it was asked: nothing reachable there at all, or
        no robot of this id behind what is."""
        where = ", ".join(self.endpoints) or "the Zenoh network"
        if not list(self.session.info.links()):
            return f"no robot answered: nothing reachable at {where} (is `seiko robot` or `seiko router` running there?)"
        return f"no robot answered on {self.keys.control} via {where} (is its --robot-id {self.keys.robot_id!r}?)"

    def release(self) -> None:
        if self.holding_lease:
            self.request_control(ControlAction.RELEASE)
            self.drop_lease()

    def holds_its_lease(self, status: Status) -> bool:
        """Whether ``status`` says this client holds every effector it was granted (and some):
        False after a robot restart, a preemption, or the lease's end."""
        holders = {e.name: e.holder for e in status.effectors}
        return bool(self.effectors) and all(holders.get(name) == self.identity for name in self.effectors)

    def send_effectors(self, commands: list[EffectorCommand]) -> None:
        message = EffectorCommands(self.sequencer.header(Kind.EFFECTOR_COMMANDS), commands)
        self._effector_pub.put(message.encode())
        if self._recording():
            self.recorder.effectors(commands, message.header.seq)

    def _recording(self) -> bool:
        """Only what the robot could accept is recorded: what was sent while holding the lease."""
        return self.recorder is not None and self.holding_lease

    def send_base_wrench(self, wrench: np.ndarray, frame: WrenchFrame = WrenchFrame.WORLD) -> None:
        """The known external wrench on the base ``[f; τ]``, torque about the base origin, in
        world axes (or, ``WrenchFrame.LOCAL``, the base's)."""
        wrench = np.asarray(wrench, dtype=float)
        message = Wrench(self.sequencer.header(Kind.WRENCH), frame, wrench)
        self._base_wrench_pub.put(message.encode())
        if self._recording():
            self.recorder.base_wrench(wrench, frame, message.header.seq)

    def send_push(self, effector: str, wrench: np.ndarray) -> None:
        """A push on a *simulated* robot's effector (``sim/push/<effector>``, world ``[f; τ]``):
        what a person's hand would apply; it acts while it keeps arriving."""
        publisher = self._push_pubs.get(effector)
        if publisher is None:
            publisher = self._push_pubs[effector] = zsession.declare_publisher(
                self.session, self.keys.sim_push(effector), "wrench"
            )
        wrench = np.asarray(wrench, dtype=float)
        message = Wrench(self.sequencer.header(Kind.WRENCH), WrenchFrame.WORLD, wrench)
        publisher.put(message.encode())
        if self._recording():
            self.recorder.push(effector, wrench)

    def send_contact(self, effector: str, action: str) -> None:
        message = ContactCommand(self.sequencer.header(Kind.CONTACT_COMMAND), effector, ContactAction(action))
        self._contact_pub.put(message.encode())
        if self._recording():
            self.recorder.contact(effector, message.action, message.header.seq)

    def close(self) -> None:
        for entity in (
            self._effector_pub, self._contact_pub, self._base_wrench_pub, *self._push_pubs.values(), self._status_sub,
            self._token,
        ):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001
                pass
