"""The operator's side of the protocol over Zenoh: the lease, commands, and the robot's status.

``OperatorClient`` is what every operator input (scenario, keyboard, gamepad) drives: it acquires
the robot's ``control`` lease for the effectors it drives (all of them unless told otherwise;
as the supervisor, with the robot's supervisor key, whoever holds them), declares the
operator's liveliness, publishes effector commands, contact requests, base wrenches and
simulated pushes, and keeps the newest ``status`` with the rejections and events the robot
reported.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence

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


class OperatorClient:
    """The operator's side of the protocol: lease, commands, status.

    ``effectors``: those this operator drives, the lease it asks for (empty: all of them).
    ``supervisor_key``: the robot's supervisor key: ``acquire`` then takes the effectors from
    whoever holds them (docs/protocol.md, *The lease*).
    """

    def __init__(
        self, session: zenoh.Session, keys: Keys, identity: str, effectors: Sequence[str] = (),
        supervisor_key: str | None = None,
    ) -> None:
        self.session = session
        self.keys = keys
        self.identity = identity
        self.wanted = list(effectors)
        self.supervisor_key = supervisor_key
        self.effectors: list[str] = []  # what the robot's last granted reply says this client holds
        self.sequencer = Sequencer(identity)
        self._status_lock = threading.Lock()
        self.status: Status | None = None
        self.status_count = 0
        self.rejections: list[tuple[str, int]] = []
        self.events: list[str] = []
        self.holding_lease = False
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

    def request_control(self, action: ControlAction, timeout: float = 2.0) -> ControlReply | None:
        """An acquire of this client's effectors (a supervisor's with its key), or a release of
        all it holds."""
        acquire = ControlAction(action) is ControlAction.ACQUIRE
        supervise = acquire and self.supervisor_key is not None
        request = ControlRequest(
            self.sequencer.header(Kind.CONTROL_REQUEST), action, self.wanted if acquire else [], supervise,
            self.supervisor_key if supervise else "",
        )
        for reply in self.session.get(self.keys.control, payload=request.encode(), timeout=timeout):
            if reply.ok is not None:
                try:
                    return ControlReply.decode(reply.ok.payload.to_bytes())
                except ProtocolError as error:
                    log.warning("malformed control reply: %s", error)
        return None

    def acquire(self, timeout: float = 10.0) -> bool:
        """Ask for the lease of this client's effectors until granted or ``timeout``; logs why
        it is refused."""
        deadline = time.monotonic() + timeout
        last_reason = None
        while time.monotonic() < deadline:
            reply = self.request_control(ControlAction.ACQUIRE)
            if reply is not None and reply.granted:
                self.holding_lease = True
                self.sequencer.lease = reply.lease  # every command carries it from now on
                self.effectors = list(reply.effectors)
                log.info("%s holds the lease of %s on %s", self.identity, ", ".join(self.effectors), self.keys.prefix)
                return True
            reason = reply.reason if reply else "no robot answered"
            if reason != last_reason:
                log.warning("lease refused: %s", reason)
                last_reason = reason
            time.sleep(0.2)
        return False

    def release(self) -> None:
        if self.holding_lease:
            self.request_control(ControlAction.RELEASE)
            self.holding_lease = False
            self.sequencer.lease = 0
            self.effectors = []

    def holds_its_lease(self, status: Status) -> bool:
        """Whether ``status`` says this client holds every effector it was granted (and some):
        False after a robot restart, a preemption, or the lease's end."""
        holders = {e.name: e.holder for e in status.effectors}
        return bool(self.effectors) and all(holders.get(name) == self.identity for name in self.effectors)

    def send_effectors(self, commands: list[EffectorCommand]) -> None:
        message = EffectorCommands(self.sequencer.header(Kind.EFFECTOR_COMMANDS), commands)
        self._effector_pub.put(message.encode())

    def send_base_wrench(self, wrench: np.ndarray) -> None:
        """The known external wrench on the base (world ``[f; τ]``, torque about the base origin)."""
        message = Wrench(self.sequencer.header(Kind.WRENCH), WrenchFrame.WORLD, np.asarray(wrench, dtype=float))
        self._base_wrench_pub.put(message.encode())

    def send_push(self, effector: str, wrench: np.ndarray) -> None:
        """A push on a *simulated* robot's effector (``sim/push/<effector>``, world ``[f; τ]``):
        what a person's hand would apply; it acts while it keeps arriving."""
        publisher = self._push_pubs.get(effector)
        if publisher is None:
            publisher = self._push_pubs[effector] = zsession.declare_publisher(
                self.session, self.keys.sim_push(effector), "wrench"
            )
        message = Wrench(self.sequencer.header(Kind.WRENCH), WrenchFrame.WORLD, np.asarray(wrench, dtype=float))
        publisher.put(message.encode())

    def send_contact(self, effector: str, action: str) -> None:
        message = ContactCommand(self.sequencer.header(Kind.CONTACT_COMMAND), effector, ContactAction(action))
        self._contact_pub.put(message.encode())

    def close(self) -> None:
        for entity in (
            self._effector_pub, self._contact_pub, self._base_wrench_pub, *self._push_pubs.values(), self._status_sub,
            self._token,
        ):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001
                pass
