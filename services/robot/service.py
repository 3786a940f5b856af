"""``seiko robot``: the robot-side service — SEIKO at a fixed rate behind Zenoh.

Each tick (default 500 Hz): take the operators' commands (sorted as they arrive by
``seiko.services.robot.inbox``: the lease holders', with their tokens, within a rate limit), validate them
(decodable, newer than the last one, fresh and not from the future, known effectors, finite,
unit quaternions, sane magnitudes — anything else is rejected and counted per reason on
``status``), apply the newest, step the retargeter, check the result with the independent
feasibility check, publish it on ``reference`` — or, on any fault, publish the last feasible
reference again and continue from its state. ``status`` goes out at ~20 Hz; ``info`` and
``control`` (the operator lease, ``seiko.services.robot.lease``) are queryables.

Safety: the lease is per effector (``seiko.services.robot.lease``): an operator commands only
the effectors it holds, several operators at once. Losing a holder (its liveliness token
disappears: killed, crashed, or frozen past its lease), its commands going stale, or its
effectors changing hands (released, preempted by the supervisor) freezes the targets of those
effectors at the current feasible pose; the other holders keep driving theirs. Measured wrenches
and joint states are validated too.
Nothing that arrives over the network can raise out of the loop or put a non-finite number into
SEIKO's state.
"""

from __future__ import annotations

import argparse
import heapq
import logging
import threading
import time
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from operator import itemgetter
from typing import TypeVar

import numpy as np
import pinocchio as pin
import zenoh

from seiko.contact import ContactPhase
from seiko.feasibility import FeasibilityChecker, WorstMargins
from seiko.filters import quaternion
from seiko.preset import Preset, load_preset
from seiko.protocol import (
    MAX_APPLIED,
    ContactCommand,
    ControlAction,
    ControlReply,
    ControlRequest,
    EffectorCommands,
    EffectorStatus,
    JointState,
    Keys,
    Kind,
    PoseMode,
    ProtocolError,
    Reference,
    Sequencer,
    Status,
    Wrench,
    WrenchFrame,
    encode_info,
)
from seiko.rate_loop import SPIN, PhaseAligner, RateLoop, freeze_heap, percentiles, realtime_priority
from seiko.retargeter import Retargeter
from seiko.robot import Robot
from seiko.services import session as zsession
from seiko.services import summary as summaries
from seiko.services import usage
from seiko.services.loop_arguments import add_loop_arguments
from seiko.services.robot.inbox import Inbox, Received
from seiko.services.robot.lease import Lease
from seiko.services.robot.rejections import Rejections
from seiko.services.robot.watchers import ContactPhases, JointStateWatch, OverrunBursts
from seiko.services.supervisor_key import load_or_create
from seiko.stop_signals import stop_on_signals

M = TypeVar("M")  # an operator message type: EffectorCommands, ContactCommand, Wrench

log = logging.getLogger("seiko.robot")

JOINT_RANGE_SLACK = 0.2  # rad beyond the URDF range a measured joint may be (encoder past a soft stop)
INBOX_RING = 4096  # messages per operator key between two drains (0.25 ms apart): more is a flood
LIVELINESS_QUEUE = 4096  # operators' token changes between two drains (none dropped: a lost DELETE would keep a lease)


@dataclass
class RobotConfig:
    preset: str = "talos"
    robot_id: str = "robot"
    rate: float = 500.0  # Hz
    init_timeout: float = 1.0  # s to wait for a measured joint state at start
    command_timeout: float = 0.5  # s without a command from a lease holder: its targets freeze
    lease_timeout: float = 2.0  # s without one: its lease ends (seiko.services.robot.lease)
    supervisor_key: str | None = None  # the supervisor key file (seiko.services.supervisor_key); None: no supervisor
    max_command_age: float = 0.5  # s; older stamps are stale (needs synced clocks; 0 disables)
    max_clock_ahead: float = 0.5  # s a stamp may lie in the future (clock skew); checked with the age
    max_command_rate: float = 1000.0  # messages/s per operator key (cmd/*)
    velocity_timeout: float = 0.1  # s a streamed velocity keeps acting after its message
    status_rate: float = 20.0  # Hz
    solver: str = "daqp"
    dt_ahead: float = 0.006  # s
    summary_path: str | None = None
    plain_ik: bool = False  # UNSAFE baseline: no feasibility constraints and no check
    align_to_commands: bool = True  # lock the tick phase to the operator's command stream
    admittance: bool = True  # measured wrenches on free effectors move them (seiko.admittance)
    wrench_timeout: float = 0.1  # s after which a measured wrench no longer acts
    joint_state_timeout: float = 0.5  # s without a joint state: the adapter is reported lost (in the log)
    # Lock-step with a simulator: one tick per measured joint state instead of the clock, so
    # that SEIKO and the simulated robot advance together whatever the machine's load.
    lockstep: bool = False
    # SCHED_FIFO priority of the control loop's thread (0: leave the scheduler alone): it then
    # preempts everything else the machine runs, its own Zenoh threads included. Needs
    # CAP_SYS_NICE (root, or `setcap cap_sys_nice+ep`, or a systemd unit's CPUSchedulingPolicy).
    realtime_priority: int = 50
    # s before each tick the loop busy-waits instead of sleeping (seiko.rate_loop): less jitter
    # for CPU; 0 on a machine whose cores are shared with other work.
    spin: float = SPIN


class RobotService:
    def __init__(
        self, config: RobotConfig, session: zenoh.Session, preset: Preset | None = None, robot: Robot | None = None,
    ) -> None:
        self.config = config
        self.session = session
        self.preset = preset or load_preset(config.preset)
        self.keys = Keys(config.robot_id)
        self.retargeter = Retargeter(self.preset, robot, solver=config.solver, dt_ahead=config.dt_ahead)
        self.robot = self.retargeter.robot
        if config.plain_ik:
            log.warning("PLAIN IK MODE: no balance, torque or contact constraints and no feasibility check. "
                        "For comparisons in simulation only.")
            self.retargeter.seiko.set_plain_ik(True)
        self.effector_names = set(self.retargeter.effector_names)
        self.checker = FeasibilityChecker(self.robot, com_margin=self.preset.support.com_margin)
        # What a measured joint state may hold (poll_joint_state): the URDF's range with slack, 10x its speeds.
        model = self.robot.model
        self._joint_state_bounds = (
            model.lowerPositionLimit[self.robot.nq_base :] - JOINT_RANGE_SLACK,
            model.upperPositionLimit[self.robot.nq_base :] + JOINT_RANGE_SLACK,
            10.0 * model.velocityLimit[self.robot.nv_base :],
        )
        # One sequence per key (reference, status, control): a gap in a stream's seq is what a
        # receiver missed of it.
        self.sequencers = {kind: Sequencer(f"robot/{config.robot_id}") for kind in (Kind.REFERENCE, Kind.STATUS, Kind.CONTROL_REPLY)}
        key = load_or_create(config.supervisor_key) if config.supervisor_key else None
        self.lease = Lease(self.retargeter.effector_names, config.lease_timeout, key)
        self.rejections = Rejections()
        self.inbox = Inbox(self.lease, self.rejections, self.effector_names, config.max_command_rate)
        self.events: list[str] = []
        self.faults: list[str] = []
        self.fault_count = 0
        self.state = "initializing"
        self.last_seq: dict[tuple[str, str], int] = {}
        self.last_command: EffectorCommands | None = None  # the newest accepted, of any holder
        # (sender, seq, tick) of each operator message acted on since the last status (Status.applied).
        self.applied: deque[tuple[str, int, int]] = deque(maxlen=MAX_APPLIED)
        # Each holder's newest accepted command and when it was accepted (perf_counter).
        self.drivers: dict[str, tuple[EffectorCommands, float]] = {}
        self.frozen = set(self.effector_names)  # effectors whose targets are held: nobody drives them
        self.last_feasible: Reference | None = None
        self.joint_state: JointState | None = None  # the newest valid measurement
        self._tick_start = time.perf_counter()
        self.published = 0
        self.step_times: deque[float] = deque(maxlen=200_000)
        self.command_ages: deque[float] = deque(maxlen=200_000)  # s from send stamp to the tick applying it
        self.publish_delays: deque[float] = deque(maxlen=200_000)  # s from tick start to reference put
        self.solve_times: deque[float] = deque(maxlen=200_000)
        self.worst = WorstMargins()
        self.infeasible = 0
        self.loop = RateLoop(config.rate, spin=config.spin)
        self.aligner = PhaseAligner(1.0 / config.rate)
        # Change-only log lines: a loop at 500 Hz must not log per tick.
        self.watch_phases = ContactPhases()
        self.watch_joint_states = JointStateWatch(config.joint_state_timeout)
        self.watch_overruns = OverrunBursts(1.0 / config.rate)

        s, k, inbox = session, self.keys, self.inbox
        # Operator keys arrive in Zenoh-side ring buffers (no Python per message on arrival) that
        # the loop drains while it waits for its tick: a stranger's flood costs a header read per
        # message in otherwise idle time, not a Python callback contending with the loop.
        ring = zenoh.handlers.RingChannel(INBOX_RING)
        self._channels = [
            (s.declare_subscriber(k.cmd_effectors, ring), inbox.on_effector_commands),
            (s.declare_subscriber(k.cmd_contacts, zenoh.handlers.RingChannel(INBOX_RING)), inbox.on_contact_command),
            (s.declare_subscriber(k.cmd_base_wrench, zenoh.handlers.RingChannel(INBOX_RING)), inbox.on_base_wrench),
            (s.declare_subscriber(k.wrench_all, zenoh.handlers.RingChannel(INBOX_RING)), inbox.on_wrench),
        ]
        # Joint states wake the lock-step loop: a callback.
        self._joints_sub = s.declare_subscriber(k.joints_state, inbox.on_joint_state)
        self._wrenches: dict[str, tuple[np.ndarray, float]] = {}  # effector -> (world wrench, arrival)
        self._reference_pub = zsession.declare_publisher(s, k.reference, "reference")
        self._status_pub = zsession.declare_publisher(s, k.status, "status")
        self._info_queryable = s.declare_queryable(k.info, self._on_info)
        self._control_queryable = s.declare_queryable(k.control, self._on_control)
        # Operators' tokens queue in Zenoh (no callback): a control request sorts what arrived
        # before it first. As callbacks on Zenoh's threads, a request could be served before the
        # token that came ahead of it on the wire (whichever got the GIL first), and an operator
        # that had just connected was refused ("no live liveliness token") until its retry.
        self._liveliness_sub = s.liveliness().declare_subscriber(
            k.alive_role("operator"), zenoh.handlers.FifoChannel(LIVELINESS_QUEUE), history=True
        )
        self._liveliness_lock = threading.Lock()  # PUT and DELETE of a token applied in order
        self._token = s.liveliness().declare_token(k.alive("robot", config.robot_id))

    # --- callbacks (zenoh threads) ---------------------------------------------------------------

    def reject(self, reason: str) -> None:
        self.rejections.add(reason)

    def _on_info(self, query: zenoh.Query) -> None:
        with query:
            query.reply(self.keys.info, encode_info(self.info()))

    def _on_control(self, query: zenoh.Query) -> None:
        """Acquire or release effectors' leases; every request gets a ControlReply, a malformed
        one too."""
        with query:
            try:
                if query.payload is None:
                    raise ProtocolError("empty control request")
                request = ControlRequest.decode(query.payload.to_bytes())
            except ProtocolError as error:
                reason = f"malformed control request: {error}"
                self.reject(reason)
                reply = ControlReply(self.sequencers[Kind.CONTROL_REPLY].header(Kind.CONTROL_REPLY), False, self.lease.summary(), reason)
                query.reply(self.keys.control, reply.encode())
                return
            header = request.header
            self.sort_liveliness()
            if request.action is ControlAction.ACQUIRE:
                decision = self.lease.acquire(
                    header.sender, header.lease, request.effectors, request.supervisor, request.supervisor_key
                )
                if decision.granted and decision.token != header.lease:
                    # A new grant: a (re)started operator counts its sequence numbers from 1 again.
                    # (list(): a copy taken at once, while the loop may add keys.)
                    for key in [k for k in list(self.last_seq) if k[0] == header.sender]:
                        del self.last_seq[key]
            else:
                decision = self.lease.release(header.sender, header.lease, request.effectors)
            if not decision.granted:
                self.reject(f"control {request.action.name.lower()} from {header.sender or '?'}: {decision.reason}")
            reply = ControlReply(
                self.sequencers[Kind.CONTROL_REPLY].header(Kind.CONTROL_REPLY), decision.granted, self.lease.summary(),
                decision.reason, decision.token, list(decision.effectors),
            )
            query.reply(self.keys.control, reply.encode())

    def collect(self) -> None:
        """Sort what arrived on the operator and sensor keys (``seiko.services.robot.inbox``) and
        the operators' liveliness tokens."""
        for subscriber, sort in self._channels:
            while (sample := subscriber.try_recv()) is not None:
                sort(sample)
        self.inbox.flush()
        self.sort_liveliness()

    def sort_liveliness(self) -> None:
        """Operators' tokens that appeared or disappeared since the last call, in order, into the
        lease (from the loop and from control requests: hence the lock)."""
        with self._liveliness_lock:
            while (sample := self._liveliness_sub.try_recv()) is not None:
                identity = str(sample.key_expr).rsplit("/", 1)[-1]
                self.lease.liveliness(identity, sample.kind == zenoh.SampleKind.PUT)

    # --- description ---------------------------------------------------------------------------

    def info(self) -> dict:
        robot, preset = self.robot, self.preset
        limits = robot.limits
        return {
            "robot_id": self.config.robot_id,
            "preset": preset.name,
            "description": preset.description,
            "urdf": str(robot.urdf_path),
            "floating_base": robot.floating_base,
            "nq": robot.nq,
            "nv": robot.nv,
            "joint_names": robot.joint_names,
            "effectors": [
                {"name": e.name, "frame": e.frame, "contact": e.contact, "enabled_at_start": e.enabled}
                for e in preset.effectors
            ],
            "limits": limits.as_dict(),
            "rate_hz": self.config.rate,
            "dt_ahead": self.config.dt_ahead,
        }

    # --- the loop ----------------------------------------------------------------------------------

    def initialize(self, stop: threading.Event | None = None) -> None:
        """Start SEIKO from the first valid measured joint state, or the default posture (at
        once when ``stop`` is set: a Ctrl-C while waiting)."""
        deadline = time.perf_counter() + self.config.init_timeout
        while time.perf_counter() < deadline and self.joint_state is None and not (stop and stop.is_set()):
            if self.inbox.joint_state_arrived.wait(0.005):
                self.inbox.joint_state_arrived.clear()
                self.poll_joint_state()
        joints = self.joint_state.positions if self.joint_state is not None else None
        ok = self.retargeter.reset(joints)
        source = "measured joint state" if joints is not None else "the preset's default posture"
        self.events.append(f"initialized from {source}")
        if not ok:
            self.faults.append(f"reset: {self.retargeter.fault}")
        log.info("SEIKO initialized from %s (%s)", source, "ok" if ok else self.retargeter.fault)
        self.watch_phases.update(self.phases())  # where the contacts start: not a change to log
        self.retargeter.freeze()
        self.frozen = set(self.effector_names)
        self.state = "frozen"

    def run(self, stop: threading.Event) -> dict:
        self.initialize(stop)
        freeze_heap()
        if self.config.realtime_priority:
            self.events.append(realtime_priority(self.config.realtime_priority, "control loop"))
        if self.config.lockstep:
            self.inbox.joint_state_arrived.set()  # answer the state SEIKO started from: the simulator waits for it
        dt = 1.0 / self.config.rate
        status_every = max(1, int(round(self.config.rate / self.config.status_rate)))
        self.loop = RateLoop(self.config.rate, spin=self.config.spin)
        self.lease.restart_idle_clocks(self.lease.clock())
        log.info("running %s at %.0f Hz on %s", self.preset.name, self.config.rate, self.keys.prefix)
        while not stop.is_set():
            self.log_loop_changes(time.perf_counter())
            if self.config.lockstep:
                # The simulator's next state is the tick (it waits for this reference to step).
                if not self._wait_for_state(0.1):
                    continue
                self._tick_start = self.loop.mark()
            else:
                self._tick_start = self.loop.wait(poll=self.collect)
                if self.config.align_to_commands:
                    self.loop.shift(self.aligner.shift())
            try:
                self.tick(dt)
            except Exception as error:  # noqa: BLE001 - the loop must never die
                log.exception("tick failed")
                self.fault(f"internal error {type(error).__name__}: {error}")
                self.publish_held()
            if self.loop.ticks % status_every == 0:
                try:
                    self.publish_status()
                except Exception:  # noqa: BLE001
                    log.exception("status publication failed")
        return self.summary()

    def phases(self) -> dict[str, ContactPhase]:
        """Every effector's contact phase now."""
        return {name: self.retargeter.phase(name) for name in self.retargeter.effector_names}

    def log_loop_changes(self, now: float) -> None:
        """Overrun bursts and the adapter's joint states stopping, as they happen (not per tick)."""
        period = self.loop.last_period
        for line in (self.watch_overruns.update(now, self.loop.overruns, period), self.watch_joint_states.check(now)):
            if line:
                log.warning("%s", line)

    def _wait_for_state(self, timeout: float) -> bool:
        """Lock-step: until the simulator's next state arrives (False after ``timeout`` s),
        sorting what arrives meanwhile, so that commands do not pile up in Zenoh's buffers."""
        deadline = time.perf_counter() + timeout
        while not self.inbox.joint_state_arrived.wait(0.0005):
            self.collect()
            if time.perf_counter() > deadline:
                return False
        self.inbox.joint_state_arrived.clear()
        return True

    def tick(self, dt: float) -> None:
        now = time.perf_counter()
        self.collect()
        self.poll_joint_state()
        # The lease first: the commands below are checked against it as it is now, so that none
        # from an effector's previous holder is applied after the freeze of its change.
        self.update_lease(now)
        self.poll_contacts()
        self.poll_base_wrench()
        fresh = self.poll_effector_commands()
        for message in fresh:
            self.command_ages.append(time.time() - message.header.stamp)
        self.drive(now, fresh)
        self.poll_wrenches(now)

        published = self.retargeter.snapshot()  # the state of the last reference sent
        start = time.perf_counter()
        result = self.retargeter.update(dt, prepare_next=False)
        self.step_times.append(time.perf_counter() - start)
        self.solve_times.append(result.timings.solve)
        self.events.extend(result.events)
        for line in self.watch_phases.update(self.phases()):
            log.info("%s", line)
        if not result.ok:
            self.fault(result.fault or "step failed")
            self.publish_held()
            return
        report = self.checker.check(
            self.retargeter.seiko.q, self.retargeter.seiko.tau, self.retargeter.contact_samples(),
            self.retargeter.base_wrench,
        )
        if not report.feasible and not self.config.plain_ik:
            self.infeasible += 1
            self.fault("feasibility check failed: " + report.summary())
            # Continue from what was published, so the next reference follows on from it.
            self.retargeter.restore(published)
            self.publish_held()
            return
        self.worst.add(report)
        self.state = "frozen" if len(self.frozen) == len(self.effector_names) else "running"
        reference = self.make_reference()
        self.last_feasible = reference
        self._reference_pub.put(reference.encode())
        self.publish_delays.append(time.perf_counter() - now)
        self.published += 1
        # Off the command-to-reference path: the next QP's kinematics and equilibrium terms.
        self.retargeter.prepare(dt)

    def update_lease(self, now: float) -> None:
        """End the grants of silent holders; hold the targets of the effectors that changed hands
        (a new holder starts from where the effector is, never from its previous holder's target)."""
        self.lease.expire_idle(now)
        for change in self.lease.drain_changes():
            self.events.append(change.text)
            log.info("%s", change.text)
            self.retargeter.freeze(change.effectors)
            newly = [name for name in change.effectors if name not in self.frozen]
            if newly:
                self.events.append(f"targets frozen ({', '.join(newly)}): their lease changed hands")
            self.frozen.update(change.effectors)

    def drive(self, now: float, fresh: list[EffectorCommands]) -> None:
        """Each holder's fresh poses for the effectors it holds; the targets of a holder silent
        for ``command_timeout`` held; streamed rates applied for ``velocity_timeout``."""
        for message in fresh:
            sender = message.header.sender
            held = self.lease.effectors_of(sender, message.header.lease)
            resumed = [name for name in self.retargeter.effector_names if name in held and name in self.frozen]
            if resumed:
                self.events.append(f"commands from {sender} resumed ({', '.join(resumed)})")
            self.frozen.difference_update(held)
            self.apply_poses(message)
        holding: dict[str, list[str]] = {}
        for name, holder in self.lease.holders().items():
            holding.setdefault(holder, []).append(name)
        for sender in [s for s in self.drivers if s not in holding]:
            del self.drivers[sender]  # its lease ended: its commands are void
        for holder, names in holding.items():
            _, heard = self.drivers.get(holder, (None, -np.inf))
            newly = [name for name in names if name not in self.frozen]
            if newly and now - heard > self.config.command_timeout:
                self.retargeter.freeze(newly)
                self.frozen.update(newly)
                self.events.append(f"targets frozen ({', '.join(newly)}): no command from {holder} "
                                   f"for {self.config.command_timeout:.2f} s")
        for sender, (message, heard) in self.drivers.items():
            if now - heard < self.config.velocity_timeout:
                live = self.lease.effectors_of(sender, message.header.lease) - self.frozen
                self.apply_rates(message, live)

    def fault(self, message: str) -> None:
        self.fault_count += 1
        self.state = "holding"
        if not self.faults or self.faults[-1] != message:
            self.faults.append(message)
            log.warning("%s", message)

    def publish_held(self) -> None:
        if self.last_feasible is None:
            return
        held = self.last_feasible
        held.header = self.sequencers[Kind.REFERENCE].header(Kind.REFERENCE)
        held.v = np.zeros_like(held.v)
        self._reference_pub.put(held.encode())
        self.published += 1

    def make_reference(self) -> Reference:
        """SEIKO's reference now, carrying the newest operator command it applied (for latency)."""
        command = self.last_command
        return self.retargeter.reference(
            self.sequencers[Kind.REFERENCE].header(Kind.REFERENCE),
            command.header.seq if command else 0, command.header.stamp if command else 0.0,
        )

    # --- commands ----------------------------------------------------------------------------------

    def _accept(self, received: Received, key: str) -> frozenset[str] | None:
        """The checks the loop makes on a kept operator message — the lease as it is now (it may
        have changed since the message arrived), order and time: the effectors its sender
        holds, or None if it is refused."""
        header = received.header
        held = self.lease.effectors_of(header.sender, header.lease)
        if not held:
            self.reject(f"{key} from {header.sender}: {self.lease.refusal(header.sender)}")
            return None
        last = self.last_seq.get((header.sender, key), 0)
        if header.seq <= last:
            self.reject(f"{key} from {header.sender}: out of order (seq {header.seq} after {last})")
            return None
        return held if self._fresh(header, f"{key} from {header.sender}") else None

    def _fresh(self, header, what: str) -> bool:
        """A stamp neither stale nor in the future (when clocks are trusted: max_command_age > 0)."""
        if self.config.max_command_age <= 0:
            return True
        age = time.time() - header.stamp
        if age > self.config.max_command_age:
            self.reject(f"{what}: stale ({age * 1e3:.0f} ms old)")
            return False
        if age < -self.config.max_clock_ahead:
            self.reject(f"{what}: stamped {-age:.3g} s in the future (clocks out of sync?)")
            return False
        return True

    def _decoded(self, kept: list[Received], key: str, kind: type[M]) -> Iterator[tuple[Received, frozenset[str], M]]:
        """The kept operator messages on ``key`` that pass the loop's checks (``_accept``) and
        decode as ``kind``: (what arrived, the effectors its sender holds, the message). Each
        refusal is recorded with its reason; each message decoded moves its sender's sequence on."""
        for received in kept:
            held = self._accept(received, key)
            if held is None:
                continue
            try:
                message = kind.decode(received.payload)
            except ProtocolError as error:
                self.reject(f"invalid {key}: {error}")
                continue
            self.last_seq[(received.header.sender, key)] = received.header.seq
            yield received, held, message

    def poll_effector_commands(self) -> list[EffectorCommands]:
        """The newest valid effector command of each lease holder since the last tick, without
        its entries for effectors the holder does not hold (each refused with its reason)."""
        fresh = []
        for received, held, message in self._decoded(self.inbox.effector_commands(), "cmd/effectors", EffectorCommands):
            unknown = [c.name for c in message.commands if c.name not in self.effector_names]
            if unknown:
                self.reject(f"cmd/effectors: unknown effector {unknown[0][:64]!r}")
                continue
            sender = message.header.sender
            foreign = [c for c in message.commands if c.name not in held]
            for command in foreign:
                self.reject(f"cmd/effectors from {sender}: {self.lease.not_held(command.name)}")
            if foreign:
                message.commands = [c for c in message.commands if c.name in held]
            self.last_command = message
            self.drivers[sender] = (message, time.perf_counter())
            self.aligner.observe(max(0.0, self._tick_start - received.arrival))
            self.applied.append((sender, message.header.seq, self.loop.ticks))
            fresh.append(message)
        return fresh

    def poll_contacts(self) -> None:
        for received, held, command in self._decoded(self.inbox.contact_commands(), "cmd/contacts", ContactCommand):
            header = received.header
            if command.effector not in self.effector_names:
                self.reject(f"cmd/contacts: unknown effector {command.effector[:64]!r}")
                continue
            if command.effector not in held:
                self.reject(f"cmd/contacts from {header.sender}: {self.lease.not_held(command.effector)}")
                continue
            action = command.action
            self.applied.append((header.sender, header.seq, self.loop.ticks))
            reason = self.retargeter.request_contact(command.effector, action)
            if reason:
                self.reject(f"{action.value} {command.effector}: {reason}")
            else:
                self.events.append(f"{action.value} {command.effector} requested by {header.sender}")

    def poll_base_wrench(self) -> None:
        """The operators' known external base wrench (a payload, a tether): from any lease holder
        (it describes the world, not an effector; the newest one counts)."""
        for received, _, message in self._decoded(self.inbox.base_wrenches(), "cmd/base_wrench", Wrench):
            header = received.header
            self.applied.append((header.sender, header.seq, self.loop.ticks))
            wrench = message.wrench
            if message.frame is WrenchFrame.LOCAL:
                rotation = pin.Quaternion(self.retargeter.seiko.q[3:7]).toRotationMatrix()
                wrench = np.concatenate((rotation @ wrench[:3], rotation @ wrench[3:]))
            reason = self.retargeter.set_base_wrench(wrench)
            if reason:
                self.reject(f"cmd/base_wrench: {reason}")
            else:
                self.events.append(f"base wrench {np.round(wrench, 1).tolist()} set by {header.sender}")

    def poll_joint_state(self) -> None:
        """Validate the newest measured joint state: the right size, finite, within the joints'
        range (URDF limits, with slack for encoders past a soft stop) and plausible speeds."""
        received = self.inbox.joint_state()
        if received is None:
            return
        try:
            state = JointState.decode(received.payload)
        except ProtocolError as error:
            self.reject(f"malformed joints/state: {error}")
            return
        robot, nj = self.robot, self.robot.nj
        if state.positions.shape != (nj,):
            self.reject(f"joints/state has {state.positions.shape[0]} joints, {self.preset.name} has {nj}")
            return
        lower, upper, speed = self._joint_state_bounds
        outside = np.nonzero((state.positions < lower) | (state.positions > upper))[0]
        if outside.size:
            joint = robot.joint_names[outside[0]]
            self.reject(f"joints/state: {joint} at {state.positions[outside[0]]:.3g} rad, outside its range")
            return
        if state.velocities.size and np.any(np.abs(state.velocities) > speed):
            self.reject("joints/state: velocities beyond 10x the URDF limits")
            return
        self.joint_state = state
        if line := self.watch_joint_states.arrived(time.perf_counter(), state.header.sender):
            log.info("%s", line)

    def poll_wrenches(self, now: float) -> None:
        """Measured external wrenches (sensors, simulation) feed the admittance of free effectors."""
        for name, received in self.inbox.wrenches().items():
            try:
                message = Wrench.decode(received.payload)
            except ProtocolError as error:
                self.reject(f"invalid wrench/{name}: {error}")
                continue
            wrench = message.wrench
            if message.frame is WrenchFrame.LOCAL:
                _, rotation = self.retargeter.effector_pose(name)
                wrench = np.concatenate((rotation @ wrench[:3], rotation @ wrench[3:]))
            self._wrenches[name] = (wrench, received.arrival)
        if not self.config.admittance:
            return
        for name, (wrench, arrival) in self._wrenches.items():
            # Pushes act even while the operator's targets are frozen: the robot stays compliant.
            fresh = now - arrival < self.config.wrench_timeout
            reason = self.retargeter.set_external_wrench(name, wrench if fresh else None)
            if reason:
                self.reject(f"wrench/{name}: {reason}")
                self._wrenches[name] = (np.zeros(6), arrival)

    def apply_poses(self, message: EffectorCommands) -> None:
        for command in message.commands:
            if command.mode is PoseMode.NONE:
                continue
            rotation = quaternion.to_matrix(quaternion.normalized(command.orientation.tolist()))
            reason = self.retargeter.set_pose_target(
                command.name, command.position, rotation,
                relative=command.mode is PoseMode.RELATIVE, clutch=command.clutch,
            )
            if reason:
                self.reject(f"cmd/effectors: {reason}")

    def apply_rates(self, message: EffectorCommands, names: frozenset[str]) -> None:
        """The streamed velocities and force rates of ``message`` for the effectors ``names``."""
        for command in message.commands:
            if command.name not in names:
                continue
            for reason in self.retargeter.set_streamed_rates(
                command.name, command.linear_velocity, command.angular_velocity, command.normal_force_rate
            ):
                self.reject(f"cmd/effectors: {reason}")

    # --- status ----------------------------------------------------------------------------------

    def publish_status(self) -> None:
        retargeter = self.retargeter
        top = heapq.nlargest(10, retargeter.constraint_ratios().items(), key=itemgetter(1))
        # Stamped before the lease is read: a grant answered (on Zenoh's query thread) before
        # this stamp shows in this status. An operator drops its lease when a status stamped
        # after the grant does not show it (LeaseKeeper), so the other order makes it flap.
        header = self.sequencers[Kind.STATUS].header(Kind.STATUS)
        holders = self.lease.holders()
        effectors = []
        for name in retargeter.effector_names:
            position, rotation = retargeter.effector_pose(name)
            effector = retargeter.seiko.effectors[name]
            effectors.append(
                EffectorStatus(
                    name, retargeter.phase(name),
                    effector.normal_force if effector.enabled else 0.0,
                    position, np.array(quaternion.from_array(rotation)), holders.get(name, ""),
                )
            )
        rejections = self.rejections.drain()
        seiko = retargeter.seiko
        # Largest magnitudes in floats: np.max's wrapper costs more than a few dozen numbers.
        residual = max(map(abs, seiko.base_residual.tolist()), default=0.0)
        torque = max(map(abs, (seiko.tau / seiko.tau_max).tolist()), default=0.0)
        status = Status(
            header,
            self.state,
            self.lease.summary(),
            self.loop.ticks,
            self.loop.overruns,
            self.loop.jitter_p99() * 1e6,
            self.step_times[-1] * 1e6 if self.step_times else 0.0,
            self.solve_times[-1] * 1e6 if self.solve_times else 0.0,
            residual,
            torque,
            effectors,
            top,
            retargeter.active_constraints()[:16],
            self.faults[-8:],
            rejections,
            self.events[-32:],
            list(self.applied),
        )
        self.applied.clear()
        self.events.clear()
        self.faults.clear()
        self._status_pub.put(status.encode())

    def summary(self) -> dict:
        step50, step99 = percentiles(self.step_times)
        solve50, solve99 = percentiles(self.solve_times)
        periods = self.loop.periods
        age50, age99 = percentiles(self.command_ages)
        delay50, delay99 = percentiles(self.publish_delays)
        return {
            "command_age_at_tick_ms": [age50 * 1e3, age99 * 1e3],
            "tick_to_publish_us": [delay50 * 1e6, delay99 * 1e6],
            "ticks": self.loop.ticks,
            "published": self.published,
            "overruns": self.loop.overruns,
            "faults": self.fault_count,
            "infeasible": self.infeasible,
            # QPs the primary solver failed on and a fallback solved (or not: then a fault too).
            "solver_fallbacks": getattr(self.retargeter.seiko.solver, "fallbacks", 0),
            "step_time_us": [step50 * 1e6, step99 * 1e6],
            "solve_time_us": [solve50 * 1e6, solve99 * 1e6],
            "period_jitter_p99_us": self.loop.jitter_p99() * 1e6,
            "period_us": [float(np.median(periods) * 1e6) if periods.size else 0.0],
            "worst": {
                key: getattr(self.worst, key)
                for key in ("base_residual", "torque_ratio", "friction_ratio", "cop_ratio", "com_margin")
            },
            "rejected": self.rejections.totals(),
        }

    def close(self) -> None:
        for entity in (
            *(subscriber for subscriber, _ in self._channels), self._joints_sub, self._reference_pub, self._status_pub,
            self._info_queryable, self._control_queryable, self._liveliness_sub, self._token,
        ):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001 - best effort at shutdown
                pass


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="talos", help=usage.preset_help("talos"))
    parser.add_argument("--rate", type=float, default=500.0, help="control rate, Hz (default: 500)")
    parser.add_argument("--solver", default="daqp", choices=["daqp", "piqp"])
    parser.add_argument("--init-timeout", type=float, default=1.0, help="s to wait for a joint state (default: 1)")
    parser.add_argument("--command-timeout", type=float, default=0.5, help="s of operator silence before targets freeze")
    parser.add_argument("--max-command-age", type=float, default=0.5, help="s; older commands are stale (0: off)")
    parser.add_argument("--supervisor-key", metavar="FILE",
                        help="the supervisor's key, created (mode 0600) if missing: whoever can read it may take "
                             "every effector (seiko freeze); default: no supervisor")
    parser.add_argument("--summary", metavar="FILE", help="write a JSON run summary here on exit")
    parser.add_argument("--plain-ik", action="store_true",
                        help="UNSAFE comparison baseline: drop every feasibility constraint and check")
    parser.add_argument("--no-admittance", action="store_true", help="ignore measured wrenches on free effectors")
    parser.add_argument("--no-phase-alignment", action="store_true",
                        help="keep the tick phase fixed instead of aligning it to the operator's commands")
    add_loop_arguments(parser, RobotConfig.realtime_priority)
    parser.add_argument("--lockstep", action="store_true",
                        help="tick once per joint state from a simulator in lock-step (seiko adapter sim --lockstep) "
                             "instead of by the clock: simulations then measure balance, not the scheduler")
    zsession.add_arguments(parser, robot_side=True)


def main(args: argparse.Namespace) -> int:
    config = RobotConfig(
        preset=args.preset, robot_id=args.robot_id, rate=args.rate, init_timeout=args.init_timeout,
        command_timeout=args.command_timeout, max_command_age=args.max_command_age,
        solver=args.solver, summary_path=args.summary, plain_ik=args.plain_ik, admittance=not args.no_admittance,
        align_to_commands=not args.no_phase_alignment, lockstep=args.lockstep, realtime_priority=args.priority,
        supervisor_key=args.supervisor_key, spin=args.spin,
    )
    stop = threading.Event()
    stop_on_signals(stop)
    # The user's mistakes (a misspelt preset, a broken model, a busy port) before anything runs.
    preset = usage.load_preset(args.preset)
    robot = usage.build_robot(preset)
    session = zsession.open_session(args)
    service = RobotService(config, session, preset, robot)
    try:
        summary = service.run(stop)
    finally:
        service.close()
        zsession.close_session(session)
    log.info("stopped after %d ticks: %s", summary["ticks"], summaries.dumps(summary))
    if config.summary_path:
        summaries.write(config.summary_path, summary)
    return 0
