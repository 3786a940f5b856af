"""The adapter node: references in, joint commands out, measured state back.

An adapter runs a fixed-rate loop around a *backend* (a simulated robot or hardware drivers):

1. take the newest ``reference`` (arrival timed in the subscriber callback, for latency); one
   older than the reference already applied (a lower ``seq`` *and* an earlier ``stamp``: a
   message the network delivered late) is dropped, so the joints never go back in time — a
   restarted robot service starts its ``seq`` again but stamps later, and is followed;
2. watchdog: without a fresh reference for ``watchdog_timeout`` the backend goes safe
   (``hold``: a simulator keeps its last command, hardware goes to damping);
3. otherwise command ``joint_positions_ahead`` (and the reference torques as feed-forward),
   clamped into the joint limits and changed by at most ``max_velocity · dt`` per tick — so
   that a service restart or a bad reference can never make the joints jump;
4. step the backend, publish ``joints/state`` (and measured wrenches where it has them).

It declares ``alive/adapter/<id>`` and records the end-to-end latency of every operator command:
the time from the command's send stamp to the arrival of the first reference carrying it.

In lock-step (a simulator, ``AdapterConfig.lockstep``) the loop does not follow the clock: it
steps once per reference and the robot service ticks once per joint state, so the simulated
robot and SEIKO advance together at whatever speed the machine allows.

Simulators also take pushes: a ``Wrench`` streamed on ``sim/push/<effector>`` is applied on that
effector while it keeps arriving (a person pushing the simulated robot, for tests and demos).
"""

from __future__ import annotations

import logging
import threading
import time
from collections import deque
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import zenoh

from seiko.protocol import JointState, Keys, Kind, ProtocolError, Reference, Sequencer, Wrench, WrenchFrame
from seiko.rate_loop import SPIN, RateLoop, freeze_heap, percentiles, realtime_priority

log = logging.getLogger("seiko.adapter")

PUSH_TIMEOUT = 0.1  # s: a push stops this long after its last message
# s: at most one "holding" line per this, however often the watchdog trips (a loaded machine
# can stall the references for a watchdog period every few seconds: the log must not flap).
HOLD_LOG_INTERVAL = 5.0


@dataclass
class Measurement:
    positions: np.ndarray
    velocities: np.ndarray
    torques: np.ndarray
    base_pose: np.ndarray = field(default_factory=lambda: np.zeros(0))  # [x y z qx qy qz qw] or empty
    wrenches: dict[str, np.ndarray] = field(default_factory=dict)  # effector → world [f; τ] on the robot
    valid: bool = True  # False until every joint has been measured: nothing is published then


class Backend(Protocol):
    """What an adapter drives. All vectors are in the robot's joint order."""

    def command(self, positions: np.ndarray, torques: np.ndarray, reference: Reference) -> None:
        """Track these joint positions (rad) with these feed-forward torques (Nm)."""

    def hold(self) -> None:
        """Watchdog: no fresh reference. Go to the backend's safe mode."""

    def step(self, dt: float) -> Measurement:
        """Advance one tick (simulate, or exchange frames with the drives) and measure."""


@dataclass
class AdapterConfig:
    rate: float = 1000.0  # Hz
    watchdog_timeout: float = 0.1  # s
    identity: str = "adapter"
    # Lock-step (simulators): step once per reference, the robot service ticking once per joint
    # state (``seiko robot --lockstep``), instead of both following the clock. A reference that
    # does not come within ``lockstep_resend`` s has been lost (the reference key drops under
    # congestion): the state is sent again. After ``lockstep_timeout`` s (wall) the simulation
    # steps on, holding.
    lockstep: bool = False
    lockstep_resend: float = 0.05
    lockstep_timeout: float = 2.0
    # SCHED_FIFO priority of the loop's thread (0: normal scheduling), below the robot service's
    # (50): a simulated robot starved by the machine's other work would fall for the scheduler,
    # and drives left without fresh commands go to damping.
    realtime_priority: int = 40
    spin: float = SPIN  # s of busy-wait before each tick (seiko.rate_loop): less jitter for CPU


class AdapterNode:
    def __init__(
        self,
        session: zenoh.Session,
        keys: Keys,
        backend: Backend,
        position_lower: np.ndarray,
        position_upper: np.ndarray,
        max_velocity: np.ndarray,
        config: AdapterConfig = AdapterConfig(),
    ) -> None:
        self.session = session
        self.keys = keys
        self.backend = backend
        self.lower, self.upper = np.asarray(position_lower), np.asarray(position_upper)
        self.max_velocity = np.asarray(max_velocity)
        self.config = config
        self.sequencer = Sequencer(f"adapter/{config.identity}")
        self._lock = threading.Lock()
        self._latest: tuple[bytes, float] | None = None
        self._arrived = threading.Event()
        self.latencies: deque[float] = deque(maxlen=200_000)
        self._last_command_seq = 0
        self.received = 0
        self.malformed = 0
        self.out_of_order = 0
        self._applied: tuple[int, float] = (0, -np.inf)  # (seq, stamp) of the newest reference taken
        self.watchdog_trips = 0
        self.holding = True
        self._hold_start = 0.0
        self._hold_logged_at = -np.inf  # when a hold was last logged
        self._hold_logged = False  # the current hold was logged, so its end is too
        self._unlogged_holds = 0  # holds since then, within HOLD_LOG_INTERVAL: counted, not logged
        self._commanded: np.ndarray | None = None
        self._last_reference_time = -np.inf
        self._subscriber = session.declare_subscriber(keys.reference, self._on_reference)
        self._state_pub = self._declare(keys.joints_state)
        self._last_state: bytes | None = None  # re-sent in lock-step when its answer is lost
        self.lockstep_resends = 0
        self._wrench_pubs: dict[str, zenoh.Publisher] = {}
        self._token = session.liveliness().declare_token(keys.alive("adapter", config.identity))
        self._push_sub = session.declare_subscriber(keys.sim_push("*"), zenoh.handlers.RingChannel(64))
        self._pushes: dict[str, tuple[np.ndarray, float]] = {}  # effector -> (world wrench, arrival)

    def _declare(self, key: str) -> zenoh.Publisher:
        # Measurement streams (protocol QoS "joints/state", "wrench"): newest wins, no batching.
        return self.session.declare_publisher(
            key, congestion_control=zenoh.CongestionControl.DROP, priority=zenoh.Priority.REAL_TIME, express=True
        )

    def _on_reference(self, sample: zenoh.Sample) -> None:
        arrival = time.time()
        with self._lock:
            self._latest = (sample.payload.to_bytes(), arrival)
        self._arrived.set()

    def _take_reference(self) -> Reference | None:
        with self._lock:
            latest, self._latest = self._latest, None
        if latest is None:
            return None
        payload, arrival = latest
        try:
            reference = Reference.decode(payload)
        except ProtocolError as error:
            self.malformed += 1
            log.warning("malformed reference dropped: %s", error)
            return None
        if reference.joint_positions_ahead.shape != self.lower.shape:
            self.malformed += 1
            log.warning("reference for %d joints, this adapter drives %d", reference.tau.shape[0], self.lower.shape[0])
            return None
        seq, stamp = reference.header.seq, reference.header.stamp
        if seq < self._applied[0] and stamp < self._applied[1]:
            self.out_of_order += 1
            log.warning("reference %d dropped: older than reference %d, already applied", seq, self._applied[0])
            return None
        self._applied = (seq, stamp)
        self.received += 1
        if reference.command_seq and reference.command_seq != self._last_command_seq:
            self._last_command_seq = reference.command_seq
            self.latencies.append(arrival - reference.command_stamp)
        self._last_reference_time = time.perf_counter()
        return reference

    def tick(self, dt: float) -> Measurement:
        reference = self._take_reference()
        fresh = time.perf_counter() - self._last_reference_time < self.config.watchdog_timeout
        if reference is not None:
            target = np.clip(reference.joint_positions_ahead, self.lower, self.upper)
            if self._commanded is not None:
                step = self.max_velocity * dt
                target = np.clip(target, self._commanded - step, self._commanded + step)
            self._commanded = target
            self.backend.command(target, reference.tau, reference)
            if self.holding:
                self._log_tracking()
            self.holding = False
        elif not fresh and not self.holding:
            self.watchdog_trips += 1
            self.holding = True
            self._log_hold()
            self.backend.hold()
        self._apply_pushes(dt)
        measurement = self.backend.step(dt)
        if not measurement.valid:
            return measurement
        header = self.sequencer.header(Kind.JOINT_STATE)
        self._last_state = JointState(
            header, measurement.positions, measurement.velocities, measurement.torques, measurement.base_pose
        ).encode()
        self._state_pub.put(self._last_state)
        for name, wrench in measurement.wrenches.items():
            publisher = self._wrench_pubs.get(name)
            if publisher is None:
                publisher = self._wrench_pubs[name] = self._declare(self.keys.wrench(name))
            publisher.put(Wrench(self.sequencer.header(Kind.WRENCH), WrenchFrame.WORLD, wrench).encode())
        return measurement

    def _log_hold(self) -> None:
        """A watchdog hold: logged unless one was within HOLD_LOG_INTERVAL (then counted, and
        the count told with the next hold that is logged)."""
        now = self._hold_start = time.perf_counter()
        self._hold_logged = now - self._hold_logged_at >= HOLD_LOG_INTERVAL
        if not self._hold_logged:
            self._unlogged_holds += 1
            return
        n = self._unlogged_holds
        more = f" ({n} more hold{'s' if n > 1 else ''} since the last such line)" if n else ""
        log.warning("no reference for %.0f ms: holding%s", self.config.watchdog_timeout * 1e3, more)
        self._hold_logged_at, self._unlogged_holds = now, 0

    def _log_tracking(self) -> None:
        """References flowing: the first time, and at the end of a hold that was logged."""
        if self.received == 1:
            log.info("references flowing: tracking")
        elif self._hold_logged:
            log.info("references back after %.0f ms of holding: tracking", (time.perf_counter() - self._hold_start) * 1e3)

    def _apply_pushes(self, dt: float) -> None:
        """Fresh pushes act for this tick only, so a stream of them is one continuous push."""
        now = time.perf_counter()
        while (sample := self._push_sub.try_recv()) is not None:
            name = str(sample.key_expr).rsplit("/", 1)[-1]
            try:
                message = Wrench.decode(sample.payload.to_bytes())
            except ProtocolError as error:
                log.warning("malformed push on %s dropped: %s", name, error)
                continue
            if message.frame is not WrenchFrame.WORLD:
                log.warning("push on %s dropped: pushes are given in world axes", name)
                continue
            self._pushes[name] = (message.wrench.copy(), now)
        apply = getattr(self.backend, "apply_external_wrench", None)
        for name, (wrench, arrival) in list(self._pushes.items()):
            if now - arrival > PUSH_TIMEOUT:
                del self._pushes[name]
            elif apply is not None:
                try:
                    apply(name, wrench, dt)
                except (KeyError, ValueError) as error:
                    log.warning("push dropped: %s", error)
                    del self._pushes[name]

    def run(self, stop: threading.Event) -> dict:
        freeze_heap()
        if self.config.realtime_priority and not self.config.lockstep:
            realtime_priority(self.config.realtime_priority, "adapter loop")
        loop = RateLoop(self.config.rate, spin=self.config.spin)
        dt = 1.0 / self.config.rate
        waited = 0
        log.info("waiting for references on %s (from seiko robot)", self.keys.reference)
        while not stop.is_set():
            if self.config.lockstep:
                # Each tick publishes the state the robot answers; step when the answer is here.
                if not self._wait_for_answer():
                    waited += 1
                self._arrived.clear()
                loop.mark()
            else:
                loop.wait()
            try:
                self.tick(dt)
            except Exception:  # noqa: BLE001 - keep driving; the watchdog makes it safe
                log.exception("adapter tick failed")
        latency50, latency99 = percentiles(self.latencies)
        return {
            "ticks": loop.ticks,
            "overruns": loop.overruns,
            "references": self.received,
            "malformed": self.malformed,
            "out_of_order": self.out_of_order,
            "watchdog_trips": self.watchdog_trips,
            "commands_seen": len(self.latencies),
            "latency_ms": [latency50 * 1e3, latency99 * 1e3],
            "period_jitter_p99_us": loop.jitter_p99() * 1e6,
            "lockstep_timeouts": waited,
            "lockstep_resends": self.lockstep_resends,
        }

    def _wait_for_answer(self) -> bool:
        """Lock-step: wait for the reference that answers the last state, sending the state
        again every ``lockstep_resend`` s (one of the two was dropped); False after
        ``lockstep_timeout`` s."""
        deadline = time.perf_counter() + self.config.lockstep_timeout
        while not self._arrived.wait(self.config.lockstep_resend):
            if time.perf_counter() > deadline:
                return False
            if self._last_state is not None:
                self.lockstep_resends += 1
                self._state_pub.put(self._last_state)
        return True

    def close(self) -> None:
        for entity in (self._subscriber, self._push_sub, self._state_pub, self._token, *self._wrench_pubs.values()):
            try:
                entity.undeclare()
            except Exception:  # noqa: BLE001
                pass
