"""ODrive CANSimple (firmware 0.5/0.6): frame layouts and a joint codec.

11-bit ids ``arb_id = node_id << 5 | cmd_id`` (node 0..63, cmd 0..31);
payloads little-endian; **positions in turns, velocities in turns/s**,
torques in Nm. The codec converts turns ↔ radians; gear ratios belong to the
joint layer.

=====  =====================  ====================================================
 cmd   name                   payload
=====  =====================  ====================================================
 0x01  Heartbeat              axis_error u32, axis_state u8, procedure_result u8,
                              trajectory_done u8, pad (DLC 8, cyclic)
 0x02  Estop                  (none)
 0x07  Set_Axis_State         axis_state u32 (1 IDLE, 8 CLOSED_LOOP_CONTROL)
 0x09  Get_Encoder_Estimates  pos f32 [turn], vel f32 [turn/s] (cyclic)
 0x0B  Set_Controller_Mode    control_mode u32, input_mode u32
 0x0C  Set_Input_Pos          pos f32 [turn], vel_ff i16 ×0.001 [turn/s],
                              torque_ff i16 ×0.001 [Nm]
 0x0D  Set_Input_Vel          vel f32 [turn/s], torque_ff f32 [Nm]
 0x0E  Set_Input_Torque       torque f32 [Nm]
 0x15  Get_Temperature        fet f32 [°C], motor f32 [°C] (cyclic)
 0x18  Clear_Errors           identify u8
 0x19  Set_Absolute_Position  pos f32 [turn]
 0x1A  Set_Pos_Gain           pos_gain f32 [(turn/s)/turn]
 0x1B  Set_Vel_Gains          vel_gain f32 [Nm/(turn/s)], vel_integrator_gain f32
 0x1C  Get_Torques            torque_target f32, torque_estimate f32 [Nm] (cyclic)
=====  =====================  ====================================================

**Impedance command on ODrive.** The firmware's position controller is a
cascade (``input_mode`` PASSTHROUGH, integrator gain 0)::

    vel_sp = pos_gain * (input_pos - pos) + vel_ff               # turns
    tau    = vel_gain * (vel_sp - vel) + torque_ff

which equals the MIT law ``tau = kp*(p - theta) + kd*(v - omega) + t`` with
``vel_gain = 2*pi*kd`` and ``pos_gain = kp / kd``. So a command is sent as
Set_Input_Pos, followed by Set_Pos_Gain/Set_Vel_Gains **only when the gains
change** (three frames every tick would load the bus three times over). The
set-point goes first so that new gains never act on a stale set-point (e.g.
stiffness coming back after damping mode, whose input_pos was a dummy).
Stiffness without damping (kp > 0, kd = 0) has no cascade equivalent and is
rejected. *Damping mode* (kp = 0, kd > 0) is the same cascade with
pos_gain = 0: pure viscous braking, no mode switch needed.

The feedback is cyclic (``encoder_msg_rate_ms``, ``torques_msg_rate_ms``,
``heartbeat_msg_rate_ms`` set in the ODrive's config); the heartbeat's
axis_state tells whether the axis is in closed loop.
"""

from __future__ import annotations

import math
import struct
from typing import Final

import can

from seiko.adapters.can.codec import MotorCommand, MotorFeedback

HEARTBEAT: Final = 0x01
ESTOP: Final = 0x02
SET_AXIS_STATE: Final = 0x07
GET_ENCODER_ESTIMATES: Final = 0x09
SET_CONTROLLER_MODE: Final = 0x0B
SET_INPUT_POS: Final = 0x0C
SET_INPUT_VEL: Final = 0x0D
SET_INPUT_TORQUE: Final = 0x0E
GET_TEMPERATURE: Final = 0x15
CLEAR_ERRORS: Final = 0x18
SET_ABSOLUTE_POSITION: Final = 0x19
SET_POS_GAIN: Final = 0x1A
SET_VEL_GAINS: Final = 0x1B
GET_TORQUES: Final = 0x1C

AXIS_STATE_IDLE: Final = 1
AXIS_STATE_CLOSED_LOOP_CONTROL: Final = 8

CONTROL_MODE_TORQUE: Final = 1
CONTROL_MODE_VELOCITY: Final = 2
CONTROL_MODE_POSITION: Final = 3
INPUT_MODE_PASSTHROUGH: Final = 1

#: ODriveError bit set by Estop (firmware 0.6).
ERROR_ESTOP_REQUESTED: Final = 0x0200_0000

#: Scale of Set_Input_Pos's int16 feed-forward fields (turn/s and Nm per count).
FF_SCALE: Final = 0.001
#: Largest feed-forward magnitude Set_Input_Pos can carry (turn/s or Nm).
FF_MAX: Final = 32767 * FF_SCALE

TURN: Final = 2.0 * math.pi  # rad per turn

_FORMATS: Final[dict[int, struct.Struct]] = {
    cmd: struct.Struct(fmt)
    for cmd, fmt in {
        HEARTBEAT: "<IBBBx",
        ESTOP: "<",
        SET_AXIS_STATE: "<I",
        GET_ENCODER_ESTIMATES: "<ff",
        SET_CONTROLLER_MODE: "<II",
        SET_INPUT_POS: "<fhh",
        SET_INPUT_VEL: "<ff",
        SET_INPUT_TORQUE: "<f",
        GET_TEMPERATURE: "<ff",
        CLEAR_ERRORS: "<B",
        SET_ABSOLUTE_POSITION: "<f",
        SET_POS_GAIN: "<f",
        SET_VEL_GAINS: "<ff",
        GET_TORQUES: "<ff",
    }.items()
}


def arbitration_id(node_id: int, cmd_id: int) -> int:
    """``node_id << 5 | cmd_id``."""
    return node_id << 5 | cmd_id


def encode(node_id: int, cmd_id: int, *values: float | int) -> can.Message:
    """A CANSimple frame with ``values`` packed in ``cmd_id``'s layout."""
    return can.Message(
        arbitration_id=arbitration_id(node_id, cmd_id),
        data=_FORMATS[cmd_id].pack(*values),
        is_extended_id=False,
        check=True,
    )


def decode(msg: can.Message) -> tuple[int, int, tuple[float | int, ...]] | None:
    """``(node_id, cmd_id, values)`` of a known, long-enough data frame, else ``None``."""
    if msg.is_extended_id or msg.is_error_frame or msg.is_remote_frame:
        return None
    cmd_id = msg.arbitration_id & 0x1F
    fmt = _FORMATS.get(cmd_id)
    if fmt is None or len(msg.data) < fmt.size:
        return None
    return msg.arbitration_id >> 5, cmd_id, fmt.unpack_from(bytes(msg.data))


def _ff_counts(x: float) -> int:
    """Round a feed-forward value to int16 counts of ``FF_SCALE``, saturating."""
    return max(-32767, min(32767, round(x / FF_SCALE)))


def set_input_pos(node_id: int, pos: float, vel_ff: float, torque_ff: float) -> can.Message:
    """Set_Input_Pos; ``pos`` turns, ``vel_ff`` turn/s, ``torque_ff`` Nm (both ff saturate at ±32.767)."""
    return encode(node_id, SET_INPUT_POS, pos, _ff_counts(vel_ff), _ff_counts(torque_ff))


def set_input_vel(node_id: int, vel: float, torque_ff: float) -> can.Message:
    """Set_Input_Vel; ``vel`` turn/s, ``torque_ff`` Nm."""
    return encode(node_id, SET_INPUT_VEL, vel, torque_ff)


def cascade_gains(kp: float, kd: float) -> tuple[float, float]:
    """``(pos_gain, vel_gain)`` realising MIT gains ``kp`` Nm/rad, ``kd`` Nm·s/rad.

    Raises ValueError for kp > 0 with kd <= 0 (no cascade equivalent).
    """
    if kp > 0.0 and kd <= 0.0:
        raise ValueError(f"ODrive needs kd > 0 when kp > 0 (kp={kp}, kd={kd})")
    return (kp / kd if kd > 0.0 else 0.0), TURN * kd


class ODriveCodec:
    """:class:`~seiko.adapters.can.codec.JointCodec` for one ODrive axis (CANSimple).

    Stateful in one respect: it remembers the gains last sent, so gain frames go
    out only when they change; :meth:`enable` forgets them so a re-enabled (maybe
    rebooted) axis gets them again.
    """

    def __init__(self, node_id: int) -> None:
        self.node_id = node_id
        self.feedback_ids = frozenset(
            arbitration_id(node_id, c) for c in (HEARTBEAT, GET_ENCODER_ESTIMATES, GET_TORQUES, GET_TEMPERATURE)
        )
        self.reports_enabled = True
        self._sent_gains: tuple[float, float] | None = None

    def command(self, cmd: MotorCommand) -> list[can.Message]:
        gains = cascade_gains(cmd.kp, cmd.kd)
        frames = [set_input_pos(self.node_id, cmd.position / TURN, cmd.velocity / TURN, cmd.torque)]
        if gains != self._sent_gains:
            frames += [
                encode(self.node_id, SET_POS_GAIN, gains[0]),
                encode(self.node_id, SET_VEL_GAINS, gains[1], 0.0),
            ]
            self._sent_gains = gains
        return frames

    def enable(self) -> list[can.Message]:
        self._sent_gains = None
        return [
            encode(self.node_id, SET_CONTROLLER_MODE, CONTROL_MODE_POSITION, INPUT_MODE_PASSTHROUGH),
            encode(self.node_id, SET_AXIS_STATE, AXIS_STATE_CLOSED_LOOP_CONTROL),
        ]

    def disable(self) -> list[can.Message]:
        return [encode(self.node_id, SET_AXIS_STATE, AXIS_STATE_IDLE)]

    def estop(self) -> list[can.Message]:
        return [encode(self.node_id, ESTOP)]

    def set_zero(self) -> list[can.Message]:
        return [encode(self.node_id, SET_ABSOLUTE_POSITION, 0.0)]

    def clear_errors(self) -> list[can.Message]:
        return [encode(self.node_id, CLEAR_ERRORS, 0)]

    def decode(self, msg: can.Message) -> MotorFeedback | None:
        decoded = decode(msg)
        if decoded is None or decoded[0] != self.node_id:
            return None
        _, cmd_id, values = decoded
        if cmd_id == GET_ENCODER_ESTIMATES:
            return MotorFeedback(position=values[0] * TURN, velocity=values[1] * TURN)
        if cmd_id == GET_TORQUES:
            return MotorFeedback(torque=values[1])
        if cmd_id == GET_TEMPERATURE:
            return MotorFeedback(temperature=values[0], motor_temperature=values[1])
        if cmd_id == HEARTBEAT:
            return MotorFeedback(error_code=values[0], enabled=values[1] == AXIS_STATE_CLOSED_LOOP_CONTROL)
        return None
