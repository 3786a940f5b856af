"""``seiko operator``: the operator-side process.

It acquires the robot's ``control`` lease, declares its liveliness, publishes effector commands
at a steady rate (every effector it drives, every period, so that silence means "operator
gone") and contact requests as they happen, and reports what the robot rejects.

Input sources (``--input``):

- ``scenario:FILE`` — a ``seiko retarget`` scenario played in real time;
- ``keyboard`` — a terminal UI (``seiko.services.keyboard``);
- ``gamepad`` — a game controller through pygame/SDL (``seiko.services.gamepad``).
"""

from __future__ import annotations

import argparse
import logging
import signal
import threading
import time
from dataclasses import dataclass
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
    PoseMode,
    ProtocolError,
    Sequencer,
    Status,
    Wrench,
    WrenchFrame,
    decode_info,
)
from seiko.scenario import BaseWrenchEvent, ContactEvent, PoseEvent, Scenario, WrenchEvent, load_scenario
from seiko.services import session as zsession

log = logging.getLogger("seiko.operator")


class OperatorClient:
    """The operator's side of the protocol: lease, commands, status."""

    def __init__(self, session: zenoh.Session, keys: Keys, identity: str) -> None:
        self.session = session
        self.keys = keys
        self.identity = identity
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
        request = ControlRequest(self.sequencer.header(Kind.CONTROL_REQUEST), action)
        for reply in self.session.get(self.keys.control, payload=request.encode(), timeout=timeout):
            if reply.ok is not None:
                try:
                    return ControlReply.decode(reply.ok.payload.to_bytes())
                except ProtocolError as error:
                    log.warning("malformed control reply: %s", error)
        return None

    def acquire(self, timeout: float = 10.0) -> bool:
        """Ask for the lease until granted or ``timeout``; logs why it is refused."""
        deadline = time.monotonic() + timeout
        last_reason = None
        while time.monotonic() < deadline:
            reply = self.request_control(ControlAction.ACQUIRE)
            if reply is not None and reply.granted:
                self.holding_lease = True
                self.sequencer.lease = reply.lease  # every command carries it from now on
                log.info("%s holds the lease of %s", self.identity, self.keys.prefix)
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


class InputSource(Protocol):
    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        """The effector commands to publish now (contact requests are sent directly)."""

    def finished(self, elapsed: float) -> bool: ...


@dataclass
class _Target:
    position: np.ndarray
    orientation: np.ndarray  # xyzw


class ScenarioInput:
    """A scenario in real time: absolute pose targets, contact requests, base wrenches and
    pushes at their times.

    ``offset`` events are taken from the effector pose the robot reports on ``status`` when the
    event fires. A push (``wrench`` event) goes to a simulated robot on ``sim/push/<effector>``
    every period for its duration: it is the simulation that measures it and feeds it back.
    """

    def __init__(self, scenario: Scenario) -> None:
        self.scenario = scenario
        self.pending = list(scenario.events)
        self.targets: dict[str, _Target] = {}
        self.pushes: dict[str, tuple[np.ndarray, float]] = {}  # effector -> (wrench, end time)

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        while self.pending and self.pending[0].t <= elapsed:
            event = self.pending.pop(0)
            if isinstance(event, WrenchEvent):
                self.pushes[event.effector] = (np.array(event.wrench), event.t + event.duration)
                log.info("t=%.2f s: push %s with %s for %.1f s", elapsed, event.effector, list(event.wrench), event.duration)
            elif isinstance(event, BaseWrenchEvent):
                client.send_base_wrench(np.array(event.wrench))
                log.info("t=%.2f s: base wrench %s", elapsed, list(event.wrench))
            elif isinstance(event, ContactEvent):
                client.send_contact(event.contact, event.action.value)
                if event.action.value == "enable":
                    # A contact has no pose to command: stop streaming its target.
                    self.targets.pop(event.contact, None)
                log.info("t=%.2f s: %s %s", elapsed, event.action.value, event.contact)
            elif isinstance(event, PoseEvent):
                self._pose(client, event, elapsed)
        for name, (wrench, end) in list(self.pushes.items()):
            if elapsed >= end:
                del self.pushes[name]
            else:
                client.send_push(name, wrench)
        return [
            EffectorCommand(name, PoseMode.ABSOLUTE, False, target.position, target.orientation)
            for name, target in self.targets.items()
        ]

    def _pose(self, client: OperatorClient, event: PoseEvent, elapsed: float) -> None:
        status = client.latest_status()
        try:
            current = status.effector(event.effector) if status else None
        except KeyError:
            log.error("the robot has no effector %r", event.effector)
            return
        if event.position is not None:
            position = np.array(event.position)
        elif current is not None:
            position = current.position + np.array(event.offset)
        else:
            log.error("t=%.2f s: no status yet, cannot apply an offset to %s", elapsed, event.effector)
            return
        if event.orientation_wxyz is not None:
            w, x, y, z = event.orientation_wxyz
            orientation = np.array([x, y, z, w]) / np.linalg.norm(event.orientation_wxyz)
        elif event.effector in self.targets:
            orientation = self.targets[event.effector].orientation
        elif current is not None:
            orientation = current.orientation
        else:
            orientation = np.array([0.0, 0.0, 0.0, 1.0])
        self.targets[event.effector] = _Target(position, orientation)
        log.info("t=%.2f s: %s target %s", elapsed, event.effector, np.round(position, 3).tolist())

    def finished(self, elapsed: float) -> bool:
        return elapsed >= self.scenario.duration


class RobotClock:
    """Seconds of the robot's own time since it was started: its ticks (on ``status``) over its
    control rate. A scenario played on it keeps its timing in what the robot did — a robot
    service starved by the machine, or a simulation in lock-step slower than real time, slows
    the script down with it instead of having events overtake the motions they wait for."""

    def __init__(self, client: OperatorClient, rate_hz: float) -> None:
        self.client, self.rate = client, rate_hz
        self._origin: int | None = None

    def __call__(self) -> float:
        status = self.client.latest_status()
        if status is None:
            return 0.0
        if self._origin is None or status.ticks < self._origin:  # first status, or a restarted robot
            self._origin = status.ticks
        return (status.ticks - self._origin) / self.rate


def run(
    client: OperatorClient, source: InputSource, rate: float, stop: threading.Event, exit_at_end: bool,
    clock: str = "wall",
) -> int:
    """Publish ``source``'s commands at ``rate`` Hz; its time is the wall clock, or with
    ``clock="robot"`` the robot's (``RobotClock``)."""
    if not client.acquire():
        log.error("could not acquire the lease")
        return 1
    client.wait_for_status(2.0)
    period = 1.0 / rate
    start = time.monotonic()
    robot_clock = None
    if clock == "robot":
        info = client.info()
        robot_clock = RobotClock(client, float(info["rate_hz"]) if info else 500.0)
        robot_clock()
    next_tick = start
    last_lease_check = start
    while not stop.is_set():
        now = time.monotonic()
        elapsed = robot_clock() if robot_clock is not None else now - start
        if exit_at_end and source.finished(elapsed):
            break
        commands = source.update(client, elapsed)
        client.send_effectors(commands)
        for reason, count in client.drain_rejections():
            log.warning("robot rejected: %s (x%d)", reason, count)
        for event in client.drain_events():
            log.info("robot: %s", event)
        status = client.latest_status()
        if status is not None and status.lease_holder != client.identity and now - last_lease_check > 0.5:
            # The robot restarted (or revoked us): ask again.
            last_lease_check = now
            log.warning("lease held by %r, not us: re-acquiring", status.lease_holder or "nobody")
            client.acquire(timeout=0.5)
        next_tick += period
        delay = next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            next_tick = time.monotonic()
    client.release()
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--input", default="keyboard", help="scenario:FILE | keyboard | gamepad (default: keyboard)")
    parser.add_argument("--rate", type=float, default=100.0, help="command rate, Hz (default: 100)")
    parser.add_argument("--name", default=None, help="operator identity (default: operator-<pid>)")
    parser.add_argument("--exit-at-end", action="store_true", help="stop when a scenario ends")
    parser.add_argument("--clock", choices=["robot", "wall"], default="robot",
                        help="a scenario's time: the robot's own (its ticks; the default: a slow robot slows "
                             "the script down with it) or the wall clock")
    zsession.add_arguments(parser, robot_side=False)


def main(args: argparse.Namespace) -> int:
    import os

    identity = args.name or f"operator-{os.getpid()}"
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    session = zsession.open_session(args)
    client = OperatorClient(session, Keys(args.robot_id), identity)
    try:
        if args.input.startswith("scenario:"):
            source = ScenarioInput(load_scenario(args.input.split(":", 1)[1]))
            return run(client, source, args.rate, stop, args.exit_at_end, clock=args.clock)
        if args.input == "keyboard":
            from seiko.services.keyboard import run_keyboard

            return run_keyboard(client, args.rate, stop)
        if args.input == "gamepad":
            from seiko.services.gamepad import run_gamepad

            return run_gamepad(client, args.rate, stop)
        raise SystemExit(f"unknown input {args.input!r}: use scenario:FILE, keyboard or gamepad")
    finally:
        client.close()
        zsession.close_session(session)

