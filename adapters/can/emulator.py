"""Motor emulator: actuators that answer MIT-mode and ODrive CANSimple frames.

Each joint of a joint map becomes an emulated actuator on its channel's bus,
behaving like the firmware does (motor space, quantised replies):

* **MIT** (mini-cheetah / CubeMars / Damiao): replies to every frame on the
  master id with the state packed in the actuator's ranges (DLC 6 for
  mini-cheetah, 8 otherwise; Damiao's status nibble). ``FC`` enables, ``FD``
  disables, ``FE`` makes the current position zero, ``FB`` clears a Damiao
  error. A disabled or faulted motor produces no torque but keeps replying.
  Emulator assumption: on AK and mini-cheetah, whose MIT mode has no
  clear-error frame, ``FC`` clears an injected error.
* **ODrive**: Set_Axis_State (closed loop refused while an error is active;
  entering it sets input_pos to the current position), Set_Controller_Mode
  (position / velocity / torque control), Set_Input_Pos/Vel/Torque,
  Set_Pos_Gain, Set_Vel_Gains, Clear_Errors, Estop, Set_Absolute_Position.
  Feedback is cyclic like a configured ODrive: Get_Encoder_Estimates and
  Get_Torques every ``odrive_feedback_period``, Heartbeat every
  ``odrive_heartbeat_period``.

**Plant.** A rigid load at the actuator output, ``J * omega_dot = tau - b * omega``
(motor space; ``J = J_joint / g**2`` and ``b = b_joint / g**2`` reflect the joint's
load through the gear ratio ``g``), driven by the firmware's impedance law (ODrive's cascade written in the same
form, see :mod:`seiko.adapters.can.odrive`)::

    tau = sat(kp * (p_des - theta) + kd * (v_des - omega) + tau_ff, ±t_max)

integrated by backward Euler in steps of at most 1 ms between frames (stable
for any gains); when ``tau`` saturates the step is redone with the torque
fixed at the limit.

**Fault injection** for tests: :meth:`MotorEmulator.mute` (stop replying),
:meth:`MotorEmulator.inject_error` (the actuator latches an error and drops its
power stage), :meth:`MotorEmulator.bus_off` (the channel goes silent and its
motors lose power, as after a bus-off; an error frame with ``CAN_ERR_BUSOFF``
is put on the bus first and one with ``CAN_ERR_RESTARTED`` after, the way the
Linux kernel reports a controller's bus-off and restart to every socket).

Run in-process (:class:`MotorEmulator`, one thread per channel) or as a
process (:class:`EmulatorProcess` starts and stops one)::

    python -m seiko.adapters.can.emulator --map deploy/can/quadruped_go2_mit.toml \\
        --interface zenoh --listen tcp/127.0.0.1:7447
"""

from __future__ import annotations

import abc
import argparse
import logging
import math
import os
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import can

from seiko.adapters.can import mit, odrive
from seiko.adapters.can.codec import MotorCommand
from seiko.adapters.can.joint_map import ChannelConfig, JointMap, JointSpec, load_joint_map
from seiko.adapters.can.link import CAN_ERR_BUSOFF, CAN_ERR_RESTARTED
from seiko.stop_signals import stop_on_signals

log = logging.getLogger(__name__)

_MAX_STEP = 0.001  # s, integration step
_MAX_GAP = 0.1  # s, longest interval integrated at once (a stalled thread must not fling the plant)


@dataclass(frozen=True)
class MotorPhysics:
    """Load on every emulated joint, joint side: inertia kg·m², viscous damping Nm·s/rad;
    and the temperature the actuators report, °C."""

    inertia: float = 0.01
    damping: float = 0.05
    temperature: float = 35.0


class EmulatedMotor(abc.ABC):
    """Shaft state and plant integration shared by both protocols (motor space)."""

    def __init__(self, spec: JointSpec, physics: MotorPhysics, t_max: float) -> None:
        self.spec = spec
        self.physics = physics
        self.t_max = t_max
        self.position = 0.0  # rad
        self.velocity = 0.0  # rad/s
        self.torque = 0.0  # Nm, applied
        self.enabled = False
        self.error = 0  # protocol error code latched by inject_error, 0 = none
        self.sticky = False  # the error survives clear-error frames (a fault that is still there)
        self.muted = False
        self.frames = 0  # frames handled
        self.enables = self.disables = 0  # enable / disable frames among them
        self._last = time.monotonic()

    @abc.abstractmethod
    def law(self) -> tuple[float, float, float, float, float]:
        """``(p_des, v_des, kp, kd, tau_ff)`` of the firmware's control law while powered."""

    def advance(self, now: float) -> None:
        """Integrate the plant from the previous call to ``now`` (monotonic s)."""
        dt = min(now - self._last, _MAX_GAP)
        self._last = now
        if dt <= 0.0:
            return
        law = self.law() if self.enabled and not self.error else None
        p_d, v_d, kp, kd, t_ff = law or (0.0, 0.0, 0.0, 0.0, 0.0)
        g2 = self.spec.transmission.gear_ratio**2
        J, b = self.physics.inertia / g2, self.physics.damping / g2
        n = math.ceil(dt / _MAX_STEP)
        h = dt / n
        theta, omega = self.position, self.velocity
        for _ in range(n):
            # Backward Euler: omega' (1 + h(kd+b)/J + h^2 kp/J) = omega + h/J (kp(p_d-theta) + kd v_d + t_ff)
            w = (omega + h / J * (kp * (p_d - theta) + kd * v_d + t_ff)) / (1 + h * (kd + b) / J + h * h * kp / J)
            tau = kp * (p_d - (theta + h * w)) + kd * (v_d - w) + t_ff
            if abs(tau) > self.t_max:
                tau = math.copysign(self.t_max, tau)
                w = (omega + h / J * tau) / (1 + h * b / J)
            theta, omega = theta + h * w, w
        self.position, self.velocity = theta, omega
        self.torque = tau if law else 0.0

    @abc.abstractmethod
    def handle(self, msg: can.Message, now: float) -> list[can.Message]:
        """React to a frame addressed to this actuator; returns the frames it sends back."""

    def describe(self) -> str:
        """Its state and what it was sent, for the log at shutdown."""
        return (f"{'enabled' if self.enabled else 'disabled'}, error {self.error:#x}, position "
                f"{self.position:.4f} rad (motor), {self.frames} frames of which {self.enables} enable "
                f"and {self.disables} disable")

    def cyclic(self, now: float) -> list[can.Message]:
        """Frames due by ``now`` from periodic transmission."""
        return []

    def next_cyclic(self) -> float:
        """Monotonic time of the next periodic frame (``inf`` when none)."""
        return math.inf

    def inject_error(self, code: int, sticky: bool = False) -> None:
        self.error = code
        self.sticky = sticky and code != 0
        if code:
            self.enabled = False

    def clear_error(self) -> None:
        if not self.sticky:
            self.error = 0


class MitMotor(EmulatedMotor):
    """An MIT-mode actuator (firmware per the joint spec)."""

    def __init__(self, spec: JointSpec, physics: MotorPhysics) -> None:
        assert spec.ranges is not None and spec.firmware is not None
        super().__init__(spec, physics, spec.ranges.t_max)
        self.ranges = spec.ranges
        self.firmware: mit.Firmware = spec.firmware
        self.command = MotorCommand(0.0, 0.0, 0.0, 0.0, 0.0)

    def law(self) -> tuple[float, float, float, float, float]:
        c = self.command
        return c.position, c.velocity, c.kp, c.kd, c.torque

    def handle(self, msg: can.Message, now: float) -> list[can.Message]:
        self.advance(now)
        data = bytes(msg.data)
        code = mit.special_code(data)
        self.frames += 1
        if code == mit.ENABLE:
            self.enables += 1
            if self.firmware != "damiao":
                self.clear_error()
            self.enabled = not self.error
        elif code == mit.DISABLE:
            self.disables += 1
            self.enabled = False
        elif code == mit.SET_ZERO:
            self.position = 0.0
        elif code == mit.CLEAR_ERROR and self.firmware == "damiao":
            self.clear_error()
        elif code is None and len(data) == 8:
            self.command = mit.unpack_command(data, self.ranges)
        return [] if self.muted else [self.reply()]

    def reply(self) -> can.Message:
        if self.firmware == "damiao":
            status = self.error or (mit.DAMIAO_ENABLED if self.enabled else mit.DAMIAO_DISABLED)
        else:
            status = self.error
        t = int(self.physics.temperature)
        data = mit.pack_reply(
            self.spec.can_id,
            self.position,
            self.velocity,
            self.torque,
            self.ranges,
            self.firmware,
            temperature=t,
            error=status,
            motor_temperature=t,
        )
        return can.Message(arbitration_id=self.spec.master_id, data=data, is_extended_id=False, check=True)


class ODriveMotor(EmulatedMotor):
    """One ODrive axis speaking CANSimple, with cyclic feedback."""

    def __init__(
        self, spec: JointSpec, physics: MotorPhysics, feedback_period: float, heartbeat_period: float
    ) -> None:
        # The axis's current limit, expressed as the motor torque the joint limit allows.
        super().__init__(spec, physics, spec.torque_limit / spec.transmission.gear_ratio)
        self.node = spec.can_id
        self.axis_state = odrive.AXIS_STATE_IDLE
        self.control_mode = odrive.CONTROL_MODE_POSITION
        self.pos_gain = 20.0  # ODrive defaults, (turn/s)/turn and Nm/(turn/s)
        self.vel_gain = 0.16
        self.input_pos = self.input_vel = self.input_torque = 0.0  # turn, turn/s, Nm
        self._feedback_period = feedback_period
        self._heartbeat_period = heartbeat_period
        now = time.monotonic()
        self._next_feedback = now
        self._next_heartbeat = now

    def law(self) -> tuple[float, float, float, float, float]:
        kd = self.vel_gain / odrive.TURN
        if self.control_mode == odrive.CONTROL_MODE_POSITION:
            kp = self.vel_gain * self.pos_gain / odrive.TURN
            return self.input_pos * odrive.TURN, self.input_vel * odrive.TURN, kp, kd, self.input_torque
        if self.control_mode == odrive.CONTROL_MODE_VELOCITY:
            return 0.0, self.input_vel * odrive.TURN, 0.0, kd, self.input_torque
        return 0.0, 0.0, 0.0, 0.0, self.input_torque

    def handle(self, msg: can.Message, now: float) -> list[can.Message]:
        decoded = odrive.decode(msg)
        if decoded is None:
            return []
        self.advance(now)
        _, cmd, values = decoded
        self.frames += 1
        if cmd == odrive.SET_AXIS_STATE:
            self.enables += values[0] == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL
            self.disables += values[0] == odrive.AXIS_STATE_IDLE
            if values[0] == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL and not self.error:
                self.input_pos = self.position / odrive.TURN
                self.input_vel = self.input_torque = 0.0
                self.axis_state, self.enabled = odrive.AXIS_STATE_CLOSED_LOOP_CONTROL, True
            elif values[0] == odrive.AXIS_STATE_IDLE:
                self.axis_state, self.enabled = odrive.AXIS_STATE_IDLE, False
        elif cmd == odrive.SET_CONTROLLER_MODE:
            self.control_mode = values[0]
        elif cmd == odrive.SET_INPUT_POS:
            self.input_pos = values[0]
            self.input_vel = values[1] * odrive.FF_SCALE
            self.input_torque = values[2] * odrive.FF_SCALE
        elif cmd == odrive.SET_INPUT_VEL:
            self.input_vel, self.input_torque = values
        elif cmd == odrive.SET_INPUT_TORQUE:
            self.input_torque = values[0]
        elif cmd == odrive.SET_POS_GAIN:
            self.pos_gain = values[0]
        elif cmd == odrive.SET_VEL_GAINS:
            self.vel_gain = values[0]
        elif cmd == odrive.CLEAR_ERRORS:
            self.clear_error()
        elif cmd == odrive.ESTOP:
            self.inject_error(self.error | odrive.ERROR_ESTOP_REQUESTED)
        elif cmd == odrive.SET_ABSOLUTE_POSITION:
            self.position = values[0] * odrive.TURN
        return []

    def inject_error(self, code: int, sticky: bool = False) -> None:
        super().inject_error(code, sticky)
        if code:
            self.axis_state = odrive.AXIS_STATE_IDLE

    def next_cyclic(self) -> float:
        return min(self._next_feedback, self._next_heartbeat)

    def cyclic(self, now: float) -> list[can.Message]:
        frames = []
        if now >= self._next_feedback:
            self._next_feedback = max(self._next_feedback + self._feedback_period, now)
            self.advance(now)
            frames += [
                odrive.encode(
                    self.node, odrive.GET_ENCODER_ESTIMATES, self.position / odrive.TURN, self.velocity / odrive.TURN
                ),
                odrive.encode(self.node, odrive.GET_TORQUES, self.torque, self.torque),
            ]
        if now >= self._next_heartbeat:
            self._next_heartbeat = max(self._next_heartbeat + self._heartbeat_period, now)
            frames.append(odrive.encode(self.node, odrive.HEARTBEAT, self.error, self.axis_state, 0, 0))
        return [] if self.muted else frames


def error_frame(error_class: int) -> can.Message:
    """A Linux-style CAN error frame (class bits in the id, DLC 8)."""
    return can.Message(arbitration_id=error_class, is_error_frame=True, data=bytes(8), check=True)


class _Channel:
    """One bus of the emulator and the motors on it."""

    def __init__(self, config: ChannelConfig, motors: list[EmulatedMotor]) -> None:
        self.config = config
        self.motors = motors
        self.by_id: dict[int, EmulatedMotor] = {}
        for m in motors:
            if isinstance(m, ODriveMotor):
                self.by_id.update({odrive.arbitration_id(m.node, c): m for c in range(32)})
            else:
                self.by_id[m.spec.can_id] = m
        self.bus: can.BusABC | None = None
        self.thread: threading.Thread | None = None
        self.silent_until = 0.0  # monotonic s; > now while bus-off
        self.restart_frame = False


class MotorEmulator:
    """Emulated actuators for every joint of ``joint_map`` (optionally only some channels).

    ``bus_factory`` opens a channel's bus (default :meth:`ChannelConfig.open`).
    """

    def __init__(
        self,
        joint_map: JointMap,
        *,
        physics: MotorPhysics = MotorPhysics(),
        bus_factory: Callable[[ChannelConfig], can.BusABC] = ChannelConfig.open,
        channels: Iterable[str] | None = None,
        odrive_feedback_period: float = 0.001,
        odrive_heartbeat_period: float = 0.1,
    ) -> None:
        wanted = set(joint_map.channels if channels is None else channels)
        self.motors: dict[str, EmulatedMotor] = {}
        for j in joint_map.joints:
            if j.channel in wanted:
                self.motors[j.name] = (
                    MitMotor(j, physics)
                    if j.protocol == "mit"
                    else ODriveMotor(j, physics, odrive_feedback_period, odrive_heartbeat_period)
                )
        self._channels = {
            name: _Channel(cfg, [self.motors[j.name] for j in joint_map.joints if j.channel == name])
            for name, cfg in joint_map.channels.items()
            if name in wanted
        }
        self._factory = bus_factory
        self._stop = threading.Event()

    def start(self) -> None:
        """Open the buses and start one serving thread per channel."""
        self._stop.clear()
        for ch in self._channels.values():
            ch.bus = self._factory(ch.config)
            ch.thread = threading.Thread(target=self._serve, args=(ch,), name=f"emulator-{ch.config.name}", daemon=True)
            ch.thread.start()

    def stop(self) -> None:
        """Stop the threads and shut the buses down."""
        self._stop.set()
        for ch in self._channels.values():
            if ch.thread is not None:
                ch.thread.join(timeout=2.0)
            if ch.bus is not None:
                ch.bus.shutdown()
            ch.thread = ch.bus = None

    def __enter__(self) -> MotorEmulator:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def set_joint_positions(self, positions: dict[str, float]) -> None:
        """Place the shafts so that these joints (joint side, rad) are where the robot stands."""
        for name, q in positions.items():
            motor = self.motors[name]
            motor.position = motor.spec.transmission.position_to_motor(float(q))
            motor.velocity = 0.0

    def mute(self, *names: str, muted: bool = True) -> None:
        """Stop (or resume) replies from the named motors (all when none named)."""
        for name in names or self.motors:
            self.motors[name].muted = muted

    def inject_error(self, name: str, code: int, sticky: bool = False) -> None:
        """Make motor ``name`` latch error ``code`` (Damiao status nibble, AK error byte, ODrive
        axis_error) and drop its power stage. A ``sticky`` error survives clear-error frames until
        ``inject_error(name, 0)``."""
        self.motors[name].inject_error(code, sticky)

    def bus_off(self, channel: str, duration: float, restarted: bool = True) -> None:
        """Take ``channel`` off the bus for ``duration`` s: an error frame ``CAN_ERR_BUSOFF`` is
        sent, frames are ignored and motors lose power; then, if ``restarted``, a
        ``CAN_ERR_RESTARTED`` error frame is sent and the motors answer again (disabled)."""
        ch = self._channels[channel]
        assert ch.bus is not None, "emulator not started"
        ch.bus.send(error_frame(CAN_ERR_BUSOFF))
        for m in ch.motors:
            m.enabled = False
            if isinstance(m, ODriveMotor):
                m.axis_state = odrive.AXIS_STATE_IDLE
        ch.restart_frame = restarted
        ch.silent_until = time.monotonic() + duration

    def _serve(self, ch: _Channel) -> None:
        bus = ch.bus
        assert bus is not None
        while not self._stop.is_set():
            now = time.monotonic()
            due = min((m.next_cyclic() for m in ch.motors), default=math.inf)
            try:
                msg = bus.recv(timeout=min(max(due - now, 0.0), 0.05))
            except can.CanError:
                if not self._stop.is_set():
                    log.exception("emulator: receive failed on %s", ch.config.name)
                return
            now = time.monotonic()
            if ch.silent_until:
                if now < ch.silent_until:
                    continue
                ch.silent_until = 0.0
                if ch.restart_frame:
                    bus.send(error_frame(CAN_ERR_RESTARTED))
            out: list[can.Message] = []
            if msg is not None and not msg.is_error_frame:
                motor = ch.by_id.get(msg.arbitration_id)
                if motor is not None and not msg.is_extended_id:
                    out += motor.handle(msg, now)
            for m in ch.motors:
                out += m.cyclic(now)
            for frame in out:
                try:
                    bus.send(frame)
                except can.CanError as exc:
                    log.warning("emulator: send failed on %s: %s", ch.config.name, exc)


_READY = "emulator ready"


class EmulatorProcess:
    """``python -m seiko.adapters.can.emulator`` as a child process (context manager).

    Entering starts it and waits until it reports ready (its buses are open);
    leaving sends SIGTERM and, if it has not exited within 5 s, SIGKILL. The
    child's output is kept in :attr:`output` for diagnostics.
    """

    def __init__(
        self,
        map_path: str | Path,
        *,
        interface: str = "zenoh",
        channel_prefix: str = "",
        listen: Sequence[str] = (),
        connect: Sequence[str] = (),
        extra_args: Sequence[str] = (),
        ready_timeout: float = 30.0,
    ) -> None:
        self.args = [sys.executable, "-m", "seiko.adapters.can.emulator", "--map", str(map_path)]
        self.args += ["--interface", interface, "--channel-prefix", channel_prefix]
        self.args += [a for ep in listen for a in ("--listen", ep)]
        self.args += [a for ep in connect for a in ("--connect", ep)]
        self.args += list(extra_args)
        self.ready_timeout = ready_timeout
        self.output: list[str] = []
        self.ready = False  # the child printed its ready line
        self._ready = threading.Event()  # ready, or the child's output ended
        self.process: subprocess.Popen[str] | None = None

    def __enter__(self) -> EmulatorProcess:
        root = str(Path(__file__).resolve().parents[2])  # the package may not be installed
        env = {**os.environ, "PYTHONPATH": os.pathsep.join(filter(None, [root, os.environ.get("PYTHONPATH")]))}
        self.process = subprocess.Popen(
            self.args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env
        )
        threading.Thread(target=self._read, daemon=True).start()
        self._ready.wait(self.ready_timeout)
        if not self.ready:
            self.__exit__()
            raise RuntimeError("emulator process did not become ready:\n" + "".join(self.output))
        return self

    def _read(self) -> None:
        assert self.process is not None and self.process.stdout is not None
        for line in self.process.stdout:  # drained to the end, so the child never blocks on a full pipe
            self.output.append(line)
            if line.startswith(_READY):
                self.ready = True
                self._ready.set()
        self._ready.set()  # exited: stop waiting

    def __exit__(self, *exc: object) -> None:
        if self.process is None:
            return
        if self.process.poll() is None:
            self.process.terminate()
            try:
                self.process.wait(timeout=5.0)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self.process = None


def main(argv: list[str] | None = None) -> int:
    """Command-line entry: serve the motors of a joint map until SIGINT/SIGTERM."""
    p = argparse.ArgumentParser(prog="python -m seiko.adapters.can.emulator", description=__doc__.splitlines()[0])
    p.add_argument("--map", required=True, help="joint map TOML")
    p.add_argument("--interface", help="python-can interface for every channel (default: the map's)")
    p.add_argument("--channel-prefix", default="", help="python-can channel = prefix + channel name")
    p.add_argument("--channels", nargs="*", help="serve only these channels (default: all)")
    p.add_argument("--listen", action="append", help="zenoh endpoint to listen on (repeatable)")
    p.add_argument("--connect", action="append", help="zenoh endpoint to connect to (repeatable)")
    p.add_argument("--inertia", type=float, default=MotorPhysics.inertia, help="kg m^2")
    p.add_argument("--damping", type=float, default=MotorPhysics.damping, help="Nm s/rad")
    p.add_argument("--posture", metavar="PRESET", help="start the joints at this robot preset's default posture")
    args = p.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s %(levelname)s %(message)s")

    jm = load_joint_map(args.map)
    if args.interface:
        options = {k: v for k, v in (("listen", args.listen), ("connect", args.connect)) if v}
        jm = jm.with_buses(args.interface, args.channel_prefix, **options)
    stop = threading.Event()
    stop_on_signals(stop)
    emulator = MotorEmulator(jm, physics=MotorPhysics(args.inertia, args.damping), channels=args.channels)
    if args.posture:
        from seiko.preset import load_preset

        robot = load_preset(args.posture).robot()
        joints = robot.q_default[robot.nq_base :]
        emulator.set_joint_positions({n: joints[i] for i, n in enumerate(robot.joint_names) if n in emulator.motors})
    emulator.start()
    try:
        print(f"{_READY}: {len(emulator.motors)} motors", flush=True)
        stop.wait()
    finally:
        emulator.stop()
        for name, motor in emulator.motors.items():
            log.info("motor %s: %s", name, motor.describe())
    return 0


if __name__ == "__main__":
    sys.exit(main())
