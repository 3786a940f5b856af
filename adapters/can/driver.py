"""``CanJointDriver``: a fixed-rate loop that drives every joint of a joint map over CAN.

The driver owns one python-can bus per channel and one thread that does all
bus I/O, once per period (``driver.rate_hz`` of the map)::

    1. drain every bus: replies -> latest measured joint state; error frames -> bus state
    2. bus housekeeping: bus-off / failures -> re-open with backoff; recovery -> re-enable
    3. run API requests (enable, disable, estop, set_zero, clear_faults)
    4. watchdog:  no fresh command() for command_timeout  -> DAMPING   (counted from when enable() completes)
                  DAMPING for damping_timeout               -> DISABLED (disable frames)
                  a fresh command() while DAMPING           -> ENABLED again
    5. per joint: supervision (reply timeout, actuator error, reported disable) and its frames

Per joint, in ENABLED mode, the sent set-point is the commanded one clamped to
the joint limits and slewed (the change per tick is bounded)::

    q_sent   += clip(clip(q_cmd, q_lo, q_hi) - q_sent, ±velocity_limit / rate_hz)
    qd_sent   = clip(qd_cmd, ±velocity_limit), or the slew velocity while the slew limits
    tau_sent += clip(clip(tau_cmd, ±torque_limit) - tau_sent, ±max_torque_rate / rate_hz)
    kp, kd    = command gains (or the map's), >= 0

and the slew starts from the *measured* position whenever a joint (re)activates,
so enabling and every recovery are bumpless.

**Damping** (watchdog, and every joint that is enabling or faulted) is
``kp = 0, kd = damping_kd, velocity = 0, torque = 0``: no stiffness pulling
toward a stale target, but braked motion, and MIT actuators keep replying.

**Joint modes**: DISABLED → ENABLING (enable frames re-sent every 50 ms until the
feedback confirms: a fresh position, plus ``enabled`` where the protocol
reports it) → ACTIVE. ACTIVE → FAULT when feedback is older than
``reply_timeout``, when the bus fails, or (latched) when the actuator reports
an error code. A non-latched fault re-enables the joint as soon as fresh
feedback comes back; a latched one waits for :meth:`CanJointDriver.clear_faults`
(or :meth:`~CanJointDriver.enable`). An ACTIVE actuator that reports itself
disabled is re-enabled. Faults never raise out of the loop: they are in
:meth:`CanJointDriver.status` and the log.

Joint positions, velocities and torques are joint side (rad, rad/s, Nm), in
joint-map order (:attr:`CanJointDriver.joint_names`).
"""

from __future__ import annotations

import enum
import logging
import math
import queue
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import can
import numpy as np

from seiko.adapters.can.codec import JointCodec, MotorCommand, MotorFeedback
from seiko.adapters.can.joint_map import ChannelConfig, JointMap, JointSpec
from seiko.adapters.can.link import BusLink, BusStatus
from seiko.adapters.can.mit import MitCodec
from seiko.adapters.can.odrive import ODriveCodec

log = logging.getLogger(__name__)

_ENABLE_RESEND = 0.05  # s between enable frames while a joint is enabling
_OFF_TICKS = 3  # disable / estop frames are repeated on this many ticks (a lost frame must not leave a motor on)


def codec_for(spec: JointSpec) -> JointCodec:
    """The protocol codec of one joint."""
    if spec.protocol == "mit":
        assert spec.ranges is not None and spec.firmware is not None
        return MitCodec(spec.can_id, spec.ranges, spec.firmware, spec.master_id)
    return ODriveCodec(spec.can_id)


class DriverMode(str, enum.Enum):
    DISABLED = "disabled"
    ENABLED = "enabled"
    DAMPING = "damping"


class JointMode(str, enum.Enum):
    DISABLED = "disabled"
    ENABLING = "enabling"
    ACTIVE = "active"
    FAULT = "fault"


@dataclass(frozen=True)
class JointFeedback:
    """The drives' latest feedback, per joint, joint side (the adapter publishes it as the wire's
    ``JointState``). ``stamps`` are the frames' python-can timestamps (s, ``time.time()`` base on
    most interfaces), NaN until a joint has reported."""

    names: tuple[str, ...]
    positions: np.ndarray
    velocities: np.ndarray
    torques: np.ndarray
    stamps: np.ndarray


@dataclass(frozen=True)
class JointStatus:
    """Health of one joint. ``fault`` is the reason of the current (or, once
    recovered, the last) fault; ``latched`` faults need :meth:`CanJointDriver.clear_faults`."""

    name: str
    mode: JointMode
    fault: str | None
    latched: bool
    error_code: int
    temperature: float | None
    motor_temperature: float | None
    feedback_age: float | None
    recoveries: int


@dataclass(frozen=True)
class LoopTiming:
    """Achieved loop timing over the last few thousand ticks."""

    ticks: int
    overruns: int
    rate_hz: float | None
    period_median: float | None
    period_p99: float | None


@dataclass(frozen=True)
class DriverStatus:
    """Everything the adapter process publishes about the driver."""

    mode: DriverMode
    reason: str
    command_age: float | None
    joints: tuple[JointStatus, ...]
    buses: tuple[BusStatus, ...]
    timing: LoopTiming

    @property
    def faults(self) -> dict[str, str]:
        """Joint name -> fault reason, for joints currently in FAULT."""
        return {j.name: j.fault or "" for j in self.joints if j.mode == JointMode.FAULT}

    def as_dict(self) -> dict[str, Any]:
        """Plain dict (enums as strings), ready for JSON."""
        return asdict(self, dict_factory=lambda kv: {k: v.value if isinstance(v, enum.Enum) else v for k, v in kv})


@dataclass(frozen=True)
class _Command:
    # Plain lists: the loop reads them element-wise, where Python floats are faster than numpy scalars.
    positions: list[float]
    velocities: list[float]
    torques: list[float]
    kp: list[float]
    kd: list[float]
    stamp: float  # monotonic s of the command() call


class _Joint:
    """Runtime state of one joint (touched by the loop thread only)."""

    def __init__(self, index: int, spec: JointSpec, link: BusLink) -> None:
        self.index = index
        self.spec = spec
        self.codec = codec_for(spec)
        self.link = link
        self.mode = JointMode.DISABLED
        self.fault: str | None = None
        self.latched = False
        self.error_code = 0
        self.motor_enabled: bool | None = None
        self.temperature: float | None = None
        self.motor_temperature: float | None = None
        self.q = self.qd = self.tau = math.nan  # measured, joint side
        self.last_rx = -math.inf  # monotonic s of the last position feedback
        self.stamp = math.nan
        self.enable_started = 0.0
        self.enable_sent = 0.0
        self.q_sent = 0.0
        self.tau_sent = 0.0
        self.recoveries = 0


class CanJointDriver:
    """Drive the joints of ``joint_map`` over CAN (see the module docstring).

    ``bus_factory`` opens a channel's bus; the default is
    ``can.Bus(interface=..., channel=..., **options)`` from the map's channel table.
    """

    def __init__(
        self,
        joint_map: JointMap,
        *,
        bus_factory: Callable[[ChannelConfig], can.BusABC] = ChannelConfig.open,
    ) -> None:
        self.joint_map = joint_map
        self.config = joint_map.driver
        self.joint_names = joint_map.names
        self._period = 1.0 / self.config.rate_hz
        self._links = {name: BusLink(cfg, bus_factory) for name, cfg in joint_map.channels.items()}
        self._joints = [_Joint(i, s, self._links[s.channel]) for i, s in enumerate(joint_map.joints)]
        self._n = len(self._joints)
        self._default_kp = np.array([s.kp for s in joint_map.joints])
        self._default_kd = np.array([s.kd for s in joint_map.joints])
        self._needs_kd = np.array([s.protocol == "odrive" for s in joint_map.joints])
        # arbitration id -> joints whose replies may use it, per link
        self._routes: dict[str, dict[int, list[_Joint]]] = {name: {} for name in self._links}
        for j in self._joints:
            for arb_id in j.codec.feedback_ids:
                self._routes[j.spec.channel].setdefault(arb_id, []).append(j)

        self._lock = threading.Lock()  # loop state vs. state()/status()
        self._cmd_lock = threading.Lock()
        self._cmd: _Command | None = None
        self._requests: queue.SimpleQueue[Callable[[float], None]] = queue.SimpleQueue()
        self._mode = DriverMode.DISABLED
        self._reason = "not enabled yet"
        self._mode_since = 0.0
        self._enabling = False  # an enable() request is still waiting for its joints
        self._off_frames: list[tuple[BusLink, list[can.Message]]] = []
        self._off_ticks = 0
        self._ticks = self._overruns = 0
        self._tick_starts: deque[float] = deque(maxlen=5000)
        self._thread: threading.Thread | None = None
        self._running = threading.Event()

    # --- lifecycle -------------------------------------------------------------------------

    def start(self) -> None:
        """Open every bus (exceptions propagate) and start the loop thread, motors disabled."""
        if self._thread is not None:
            raise RuntimeError("driver already started")
        opened = []
        try:
            for link in self._links.values():
                link.open()
                opened.append(link)
        except BaseException:
            for link in opened:
                link.close()
            raise
        self._running.set()
        self._thread = threading.Thread(target=self._run, name="can-joint-driver", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Disable every motor, stop the loop and close the buses."""
        if self._thread is None:
            return
        if self._mode != DriverMode.DISABLED:
            self.disable()
            self._wait(lambda: self._off_ticks == 0, 1.0)
        self._running.clear()
        self._thread.join(timeout=2.0)
        self._thread = None
        for link in self._links.values():
            link.close()

    def __enter__(self) -> CanJointDriver:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # --- API (any thread) ------------------------------------------------------------------

    def enable(self, timeout: float | None = None) -> bool:
        """Clear actuator errors, enable every joint and hold the measured pose.

        Waits up to ``timeout`` s (default: the map's enable_timeout plus 0.5 s) for
        every joint to leave ENABLING; True when all are ACTIVE.
        """
        self._request(self._do_enable)
        if timeout is None:
            timeout = self.config.enable_timeout + 0.5
        self._wait(
            lambda: self._mode != DriverMode.DISABLED and all(j.mode != JointMode.ENABLING for j in self._joints),
            timeout,
        )
        return all(j.mode == JointMode.ACTIVE for j in self._joints)

    def disable(self) -> None:
        """Put every actuator in its idle state (returns once requested)."""
        self._request(lambda now: self._do_off(now, "disabled by request", estop=False))

    def estop(self) -> None:
        """Emergency stop: the protocol's estop frame (ODrive Estop, MIT disable) to every joint."""
        self._request(lambda now: self._do_off(now, "emergency stop", estop=True))

    def set_zero(self, names: Sequence[str] | None = None) -> None:
        """Make the current shaft positions the actuators' zeros (all joints, or ``names``).

        Only while DISABLED: re-zeroing a powered actuator would make it jump.
        """
        if self._mode != DriverMode.DISABLED:
            raise RuntimeError("set_zero needs the driver DISABLED")
        chosen = set(self.joint_names if names is None else names)
        unknown = chosen - set(self.joint_names)
        if unknown:
            raise ValueError(f"unknown joints: {sorted(unknown)}")

        def zero(now: float) -> None:
            for j in self._joints:
                if j.spec.name in chosen:
                    j.link.send(j.codec.set_zero())

        self._request(zero)
        self._wait(lambda: self._requests.empty(), 1.0)

    def clear_faults(self) -> None:
        """Clear latched actuator errors and re-enable the faulted joints (if enabled)."""

        def clear(now: float) -> None:
            for j in self._joints:
                if j.mode == JointMode.FAULT or j.error_code:
                    j.error_code, j.latched = 0, False
                    if self._mode == DriverMode.DISABLED:
                        j.link.send(j.codec.clear_errors())
                    else:
                        self._start_enabling(j, now, clear=True)

        self._request(clear)

    def command(
        self,
        positions: Sequence[float],
        velocities: Sequence[float] | None = None,
        torques: Sequence[float] | None = None,
        kp: Sequence[float] | None = None,
        kd: Sequence[float] | None = None,
    ) -> None:
        """Set the joint targets for the next ticks (joint-map order; units rad, rad/s,
        Nm, Nm/rad, Nm·s/rad). Omitted velocities/torques are zero, omitted gains the
        map's. Feeds the watchdog. Raises ValueError on wrong lengths, non-finite
        values, negative gains, or kp > 0 with kd = 0 on an ODrive joint."""
        zeros = np.zeros(self._n)
        kp_v = self._vector("kp", kp, self._default_kp)
        kd_v = self._vector("kd", kd, self._default_kd)
        if (kp_v < 0).any() or (kd_v < 0).any():
            raise ValueError("gains must be >= 0")
        bad = self._needs_kd & (kp_v > 0) & (kd_v <= 0)
        if bad.any():
            names = [n for n, b in zip(self.joint_names, bad) if b]
            raise ValueError(f"ODrive joints need kd > 0 when kp > 0: {names}")
        cmd = _Command(
            positions=self._vector("positions", positions, None).tolist(),
            velocities=self._vector("velocities", velocities, zeros).tolist(),
            torques=self._vector("torques", torques, zeros).tolist(),
            kp=kp_v.tolist(),
            kd=kd_v.tolist(),
            stamp=time.monotonic(),
        )
        with self._cmd_lock:
            self._cmd = cmd

    def state(self) -> JointFeedback:
        """A copy of the latest measured joint state."""
        with self._lock:
            return JointFeedback(
                names=self.joint_names,
                positions=np.array([j.q for j in self._joints]),
                velocities=np.array([j.qd for j in self._joints]),
                torques=np.array([j.tau for j in self._joints]),
                stamps=np.array([j.stamp for j in self._joints]),
            )

    @property
    def mode(self) -> DriverMode:
        """The driver's mode (cheap: for per-tick checks)."""
        return self._mode

    def status(self) -> DriverStatus:
        """Modes, faults, bus health and loop timing."""
        now = time.monotonic()
        with self._cmd_lock:
            cmd = self._cmd
        with self._lock:
            joints = tuple(
                JointStatus(
                    name=j.spec.name,
                    mode=j.mode,
                    fault=j.fault,
                    latched=j.latched,
                    error_code=j.error_code,
                    temperature=j.temperature,
                    motor_temperature=j.motor_temperature,
                    feedback_age=None if j.last_rx == -math.inf else now - j.last_rx,
                    recoveries=j.recoveries,
                )
                for j in self._joints
            )
            buses = tuple(link.status() for link in self._links.values())
            starts = np.array(self._tick_starts)
            mode, reason, ticks, overruns = self._mode, self._reason, self._ticks, self._overruns
        periods = np.diff(starts)
        timing = LoopTiming(
            ticks=ticks,
            overruns=overruns,
            rate_hz=float(1.0 / periods.mean()) if periods.size else None,
            period_median=float(np.median(periods)) if periods.size else None,
            period_p99=float(np.percentile(periods, 99)) if periods.size else None,
        )
        return DriverStatus(mode, reason, None if cmd is None else now - cmd.stamp, joints, buses, timing)

    # --- helpers (API side) ----------------------------------------------------------------

    def _vector(self, what: str, values: Sequence[float] | None, default: np.ndarray | None) -> np.ndarray:
        if values is None:
            if default is None:
                raise ValueError(f"{what} are required")
            return default
        v = np.array(values, dtype=float)
        if v.shape != (self._n,):
            raise ValueError(f"{what}: expected {self._n} values (one per joint), got shape {v.shape}")
        if not np.isfinite(v).all():
            raise ValueError(f"{what}: non-finite value")
        return v

    def _request(self, fn: Callable[[float], None]) -> None:
        if self._thread is None:
            raise RuntimeError("driver not started")
        self._requests.put(fn)

    def _wait(self, predicate: Callable[[], bool], timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                if self._requests.empty() and predicate():
                    return True
            time.sleep(0.002)
        return False

    # --- the loop (driver thread) ----------------------------------------------------------

    def _run(self) -> None:
        next_tick = time.monotonic()
        while self._running.is_set():
            start = time.monotonic()
            with self._lock:
                self._tick_starts.append(start)
                self._ticks += 1
                try:
                    self._tick(start)
                except Exception:  # a bug must not stop the motors' supervision silently
                    log.exception("driver tick failed")
            next_tick += self._period
            after = time.monotonic()
            if after > next_tick:
                self._overruns += 1
                next_tick = after  # skip, don't burst to catch up
            else:
                time.sleep(next_tick - after)

    def _tick(self, now: float) -> None:
        for name, link in self._links.items():
            routes = self._routes[name]
            for msg in link.receive(now):
                for j in routes.get(msg.arbitration_id, ()):
                    fb = j.codec.decode(msg)
                    if fb is not None:
                        self._apply(j, fb, msg.timestamp, now)
                        break
            if link.service(now):
                self._on_link_recovered(link, now)
        while not self._requests.empty():
            self._requests.get()(now)
        with self._cmd_lock:
            cmd = self._cmd
        self._watchdog(cmd, now)
        if self._off_ticks:
            self._off_ticks -= 1
            for link, frames in self._off_frames:
                link.send(frames)
        if self._mode == DriverMode.DISABLED:
            return
        if cmd is not None and cmd.stamp < self._mode_since:
            cmd = None  # issued before this enable: never act on it
        frames: dict[str, list[can.Message]] = {name: [] for name in self._links}
        for j in self._joints:
            frames[j.spec.channel] += self._supervise_and_frame(j, cmd, now)
        for name, batch in frames.items():
            if batch:
                self._links[name].send(batch)

    def _apply(self, j: _Joint, fb: MotorFeedback, stamp: float, now: float) -> None:
        tr = j.spec.transmission
        if fb.position is not None:
            j.q = tr.position_to_joint(fb.position)
            j.last_rx = now
            j.stamp = stamp
        if fb.velocity is not None:
            j.qd = tr.velocity_to_joint(fb.velocity)
        if fb.torque is not None:
            j.tau = tr.torque_to_joint(fb.torque)
        if fb.temperature is not None:
            j.temperature = fb.temperature
        if fb.motor_temperature is not None:
            j.motor_temperature = fb.motor_temperature
        if fb.error_code is not None:
            j.error_code = fb.error_code
        if fb.enabled is not None:
            j.motor_enabled = fb.enabled

    def _watchdog(self, cmd: _Command | None, now: float) -> None:
        cfg = self.config
        if self._enabling and not any(j.mode == JointMode.ENABLING for j in self._joints):
            # The commander is blocked in enable() until here: its watchdog starts now.
            self._enabling, self._mode_since = False, now
        fresh_since = max(cmd.stamp if cmd else -math.inf, self._mode_since)
        if self._mode == DriverMode.ENABLED and not self._enabling and now - fresh_since > cfg.command_timeout:
            self._set_mode(DriverMode.DAMPING, now, f"watchdog: no command for {cfg.command_timeout:g} s")
        elif self._mode == DriverMode.DAMPING:
            if cmd is not None and cmd.stamp > self._mode_since:
                self._set_mode(DriverMode.ENABLED, cmd.stamp, "commands resumed")
                for j in self._joints:
                    self._activate(j)  # bumpless: slew from where the joints are now
            elif now - self._mode_since > cfg.damping_timeout:
                self._do_off(now, f"watchdog: damping for {cfg.damping_timeout:g} s without commands", estop=False)

    def _set_mode(self, mode: DriverMode, now: float, reason: str) -> None:
        if mode != self._mode:
            log.warning("driver %s -> %s: %s", self._mode.value, mode.value, reason)
        self._mode, self._mode_since, self._reason = mode, now, reason

    def _do_enable(self, now: float) -> None:
        self._off_ticks = 0
        self._set_mode(DriverMode.ENABLED, now, "enabled by request")
        self._enabling = True
        for j in self._joints:
            j.error_code, j.latched, j.fault = 0, False, None
            self._start_enabling(j, now, clear=True)

    def _do_off(self, now: float, reason: str, estop: bool) -> None:
        self._set_mode(DriverMode.DISABLED, now, reason)
        by_link: dict[str, list[can.Message]] = {name: [] for name in self._links}
        for j in self._joints:
            by_link[j.spec.channel] += j.codec.estop() if estop else j.codec.disable()
            j.mode = JointMode.DISABLED
        self._off_frames = [(self._links[name], frames) for name, frames in by_link.items()]
        self._off_ticks = _OFF_TICKS

    def _start_enabling(self, j: _Joint, now: float, clear: bool) -> None:
        j.mode = JointMode.ENABLING
        j.motor_enabled = None  # wait for a fresh report
        j.enable_started = j.enable_sent = now
        j.link.send((j.codec.clear_errors() if clear else []) + j.codec.enable())

    def _activate(self, j: _Joint) -> None:
        if j.mode == JointMode.ACTIVE:
            j.q_sent, j.tau_sent = j.q, 0.0

    def _fault(self, j: _Joint, reason: str, latched: bool) -> None:
        if j.mode != JointMode.FAULT or j.fault != reason:
            log.warning("joint %s FAULT: %s", j.spec.name, reason)
        j.mode, j.fault, j.latched = JointMode.FAULT, reason, latched

    def _on_link_recovered(self, link: BusLink, now: float) -> None:
        if self._mode == DriverMode.DISABLED:
            return
        for j in self._joints:
            if j.link is link and not j.latched:
                j.recoveries += 1
                self._start_enabling(j, now, clear=True)

    def _supervise_and_frame(self, j: _Joint, cmd: _Command | None, now: float) -> list[can.Message]:
        """Update joint ``j``'s mode and return its frames for this tick."""
        cfg = self.config
        age = now - j.last_rx
        if not j.link.usable:
            if not j.latched:
                self._fault(j, f"bus {j.link.state.value}", latched=False)
            return []
        # While enabling, an error code may come from a reply that was already on its way
        # before the clear-error frame; it only counts if it is still there at the enable timeout.
        if j.error_code and not j.latched and j.mode != JointMode.ENABLING:
            self._fault(j, f"actuator error {j.error_code:#x}", latched=True)
        frames: list[can.Message] = []
        if j.mode == JointMode.ENABLING:
            confirmed = (
                j.last_rx > j.enable_started
                and not j.error_code
                and (j.motor_enabled or not j.codec.reports_enabled)
            )
            if confirmed:
                j.mode, j.fault = JointMode.ACTIVE, None
                j.q_sent, j.tau_sent = j.q, 0.0
            elif now - j.enable_started > cfg.enable_timeout:
                if j.error_code:
                    self._fault(j, f"actuator error {j.error_code:#x}", latched=True)
                else:
                    self._fault(j, f"enable not confirmed within {cfg.enable_timeout:g} s", latched=False)
            elif now - j.enable_sent > _ENABLE_RESEND:
                j.enable_sent = now
                frames += j.codec.enable()
        elif j.mode == JointMode.ACTIVE:
            if age > cfg.reply_timeout:
                self._fault(j, f"no feedback for {age * 1e3:.0f} ms", latched=False)
            elif j.motor_enabled is False:
                log.warning("joint %s: actuator reports disabled; re-enabling", j.spec.name)
                j.recoveries += 1
                self._start_enabling(j, now, clear=False)
        elif j.mode == JointMode.FAULT and not j.latched and age < cfg.reply_timeout:
            log.info("joint %s: feedback is back; re-enabling", j.spec.name)
            j.recoveries += 1
            self._start_enabling(j, now, clear=True)

        if j.mode == JointMode.ACTIVE and self._mode == DriverMode.ENABLED:
            return frames + j.codec.command(self._setpoint(j, cmd))
        return frames + j.codec.command(self._damping(j))

    def _setpoint(self, j: _Joint, cmd: _Command | None) -> MotorCommand:
        i, s = j.index, j.spec
        dt = self._period
        kp, kd = s.kp, s.kd
        q_target, qd, tau_target = j.q_sent, 0.0, 0.0
        if cmd is not None:
            lo, hi = s.position_limits
            q_target = min(max(cmd.positions[i], lo), hi)
            qd = min(max(cmd.velocities[i], -s.velocity_limit), s.velocity_limit)
            tau_target = min(max(cmd.torques[i], -s.torque_limit), s.torque_limit)
            kp, kd = cmd.kp[i], cmd.kd[i]
        step = s.velocity_limit * dt
        dq = q_target - j.q_sent
        if abs(dq) > step:  # slewing: feed the slew's own velocity forward
            dq = math.copysign(step, dq)
            qd = dq / dt
        j.q_sent += dq
        tau_step = s.max_torque_rate * dt
        j.tau_sent += min(max(tau_target - j.tau_sent, -tau_step), tau_step)
        return s.transmission.command_to_motor(j.q_sent, qd, kp, kd, j.tau_sent)

    def _damping(self, j: _Joint) -> MotorCommand:
        tr = j.spec.transmission
        # kp = 0 makes the position field irrelevant; the measured one is sent for readability on a bus trace.
        position = tr.position_to_motor(j.q) if math.isfinite(j.q) else 0.0
        return MotorCommand(position, 0.0, 0.0, tr.gain_to_motor(j.spec.damping_kd), 0.0)
