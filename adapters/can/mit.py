"""MIT mini-cheetah "MIT mode" (Ben Katz firmware, CubeMars AK, Damiao DM).

Standard 11-bit frames. Every field is an unsigned integer mapped linearly
over a per-actuator range ``[lo, hi]`` and packed big-endian, bit by bit::

    float_to_uint(x) = int((clamp(x, lo, hi) - lo) * (2**bits - 1) / (hi - lo))   # truncates
    uint_to_float(u) = u * (hi - lo) / (2**bits - 1) + lo

Ranges are ``position ±p_max`` rad, ``velocity ±v_max`` rad/s, ``torque ±t_max``
Nm, ``kp 0..kp_max`` Nm/rad, ``kd 0..kd_max`` Nm·s/rad; they differ per model
and firmware (:data:`ACTUATORS`).

**Command** (host → motor, id = motor CAN id, DLC 8), p 16 | v 12 | kp 12 | kd 12 | t 12 bits::

    d0 = p[15:8]   d1 = p[7:0]
    d2 = v[11:4]   d3 = v[3:0]<<4 | kp[11:8]   d4 = kp[7:0]
    d5 = kd[11:4]  d6 = kd[3:0]<<4 | t[11:8]   d7 = t[7:0]

**Reply** (motor → host, id = master id: 0 on mini-cheetah/AK, MST_ID on Damiao)::

    d0 = motor id   (Damiao: id[3:0] | status<<4)
    d1 = p[15:8]    d2 = p[7:0]
    d3 = v[11:4]    d4 = v[3:0]<<4 | t[11:8]   d5 = t[7:0]
    d6 = temperature °C (Damiao: MOS)   d7 = error code (Damiao: rotor °C)

The original mini-cheetah firmware sends DLC 6 (no d6, d7).

**Special frames** ``FF FF FF FF FF FF FF xx``: ``FC`` enable (enter motor
mode), ``FD`` disable, ``FE`` set zero, ``FB`` clear error (Damiao only).

Truncation means 0 rad encodes to 0x7FFF and decodes to -p_max/65535 (-1.9e-4
rad for p_max 12.5): decoded values are at most one step *below* the input.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Final, Literal

import can

from seiko.adapters.can.codec import MotorCommand, MotorFeedback

Firmware = Literal["mini_cheetah", "cubemars", "damiao"]
FIRMWARES: Final[tuple[str, ...]] = ("mini_cheetah", "cubemars", "damiao")

ENABLE: Final = 0xFC
DISABLE: Final = 0xFD
SET_ZERO: Final = 0xFE
CLEAR_ERROR: Final = 0xFB

#: Damiao status nibble (reply d0[7:4]).
DAMIAO_DISABLED: Final = 0x0
DAMIAO_ENABLED: Final = 0x1
DAMIAO_STATUS: Final[dict[int, str]] = {
    0x0: "disabled",
    0x1: "enabled",
    0x8: "over-voltage",
    0x9: "under-voltage",
    0xA: "over-current",
    0xB: "MOS over-temperature",
    0xC: "coil over-temperature",
    0xD: "communication lost",
    0xE: "overload",
}

_P_BITS, _V_BITS, _KP_BITS, _KD_BITS, _T_BITS = 16, 12, 12, 12, 12
_SPECIAL_PREFIX: Final = b"\xff" * 7


@dataclass(frozen=True, slots=True)
class MitRanges:
    """Symmetric field ranges of one actuator firmware (motor space).

    position ±p_max rad, velocity ±v_max rad/s, torque ±t_max Nm,
    kp 0..kp_max Nm/rad, kd 0..kd_max Nm·s/rad.
    """

    p_max: float
    v_max: float
    t_max: float
    kp_max: float = 500.0
    kd_max: float = 5.0

    def resolution(self) -> MotorCommand:
        """One quantisation step of each command field."""
        return MotorCommand(
            position=2 * self.p_max / ((1 << _P_BITS) - 1),
            velocity=2 * self.v_max / ((1 << _V_BITS) - 1),
            kp=self.kp_max / ((1 << _KP_BITS) - 1),
            kd=self.kd_max / ((1 << _KD_BITS) - 1),
            torque=2 * self.t_max / ((1 << _T_BITS) - 1),
        )


@dataclass(frozen=True, slots=True)
class ActuatorModel:
    """A named actuator: its default MIT ranges and reply format."""

    ranges: MitRanges
    firmware: Firmware


#: Default ranges by model. Sources disagree by firmware version; a joint map
#: can override any range field (Damiao PMAX/VMAX/TMAX are registers 21/22/23).
ACTUATORS: Final[dict[str, ActuatorModel]] = {
    "mini_cheetah": ActuatorModel(MitRanges(12.5, 65.0, 18.0), "mini_cheetah"),
    "ak80_6_v1": ActuatorModel(MitRanges(95.5, 45.0, 18.0), "cubemars"),
    "ak80_6_v1_1": ActuatorModel(MitRanges(12.5, 22.5, 12.0), "cubemars"),
    # One open driver uses ±76 rad/s for V2; CubeMars' V2 table says ±38.2.
    "ak80_6_v2": ActuatorModel(MitRanges(12.5, 38.2, 12.0), "cubemars"),
    # AK80-9 V1.1: T ±18 documented; V ±50 from the CubeMars AK table.
    "ak80_9": ActuatorModel(MitRanges(12.5, 50.0, 18.0), "cubemars"),
    # AK10-9: firmware versions give V ±45..50, T ±54..65; the newer pair is used.
    "ak10_9": ActuatorModel(MitRanges(12.5, 50.0, 65.0), "cubemars"),
    "ak80_64": ActuatorModel(MitRanges(12.5, 8.0, 144.0), "cubemars"),
    "dm3507": ActuatorModel(MitRanges(12.5, 50.0, 5.0), "damiao"),
    "dm4310": ActuatorModel(MitRanges(12.5, 30.0, 10.0), "damiao"),
    "dm4310_48v": ActuatorModel(MitRanges(12.5, 50.0, 10.0), "damiao"),
    "dm4340": ActuatorModel(MitRanges(12.5, 10.0, 28.0), "damiao"),
    "dm6006": ActuatorModel(MitRanges(12.5, 45.0, 20.0), "damiao"),
    "dm8006": ActuatorModel(MitRanges(12.5, 45.0, 40.0), "damiao"),
    "dm8009": ActuatorModel(MitRanges(12.5, 45.0, 54.0), "damiao"),
    "dm10010": ActuatorModel(MitRanges(12.5, 20.0, 200.0), "damiao"),
}


def float_to_uint(x: float, lo: float, hi: float, bits: int) -> int:
    """Clamp ``x`` to ``[lo, hi]`` then quantise to ``bits`` bits, truncating like the firmware."""
    x = min(max(x, lo), hi)
    return int((x - lo) * ((1 << bits) - 1) / (hi - lo))


def uint_to_float(u: int, lo: float, hi: float, bits: int) -> float:
    """Inverse map of :func:`float_to_uint` (exact at the grid points)."""
    return u * (hi - lo) / ((1 << bits) - 1) + lo


def pack_command(cmd: MotorCommand, r: MitRanges) -> bytes:
    """The 8 data bytes of a command frame (host side).

    A command whose first seven bytes would all be 0xFF (every field at its
    maximum) would be taken for a special frame by the firmware; kd is then
    lowered by one step (``kd_max/4095``) so the frame stays a command.
    """
    p = float_to_uint(cmd.position, -r.p_max, r.p_max, _P_BITS)
    v = float_to_uint(cmd.velocity, -r.v_max, r.v_max, _V_BITS)
    kp = float_to_uint(cmd.kp, 0.0, r.kp_max, _KP_BITS)
    kd = float_to_uint(cmd.kd, 0.0, r.kd_max, _KD_BITS)
    t = float_to_uint(cmd.torque, -r.t_max, r.t_max, _T_BITS)
    data = _pack_fields(p, v, kp, kd, t)
    if data[:7] == _SPECIAL_PREFIX:
        data = _pack_fields(p, v, kp, kd - 1, t)
    return data


def _pack_fields(p: int, v: int, kp: int, kd: int, t: int) -> bytes:
    return bytes(
        (
            p >> 8,
            p & 0xFF,
            v >> 4,
            (v & 0xF) << 4 | kp >> 8,
            kp & 0xFF,
            kd >> 4,
            (kd & 0xF) << 4 | t >> 8,
            t & 0xFF,
        )
    )


def unpack_command(data: bytes, r: MitRanges) -> MotorCommand:
    """Decode a command frame's 8 data bytes (firmware side, used by the emulator)."""
    p = data[0] << 8 | data[1]
    v = data[2] << 4 | data[3] >> 4
    kp = (data[3] & 0xF) << 8 | data[4]
    kd = data[5] << 4 | data[6] >> 4
    t = (data[6] & 0xF) << 8 | data[7]
    return MotorCommand(
        position=uint_to_float(p, -r.p_max, r.p_max, _P_BITS),
        velocity=uint_to_float(v, -r.v_max, r.v_max, _V_BITS),
        kp=uint_to_float(kp, 0.0, r.kp_max, _KP_BITS),
        kd=uint_to_float(kd, 0.0, r.kd_max, _KD_BITS),
        torque=uint_to_float(t, -r.t_max, r.t_max, _T_BITS),
    )


def special_code(data: bytes) -> int | None:
    """The special-frame code (``FC``/``FD``/``FE``/``FB``...) if ``data`` is one, else ``None``."""
    if len(data) == 8 and data[:7] == _SPECIAL_PREFIX:
        return data[7]
    return None


def pack_reply(
    motor_id: int,
    position: float,
    velocity: float,
    torque: float,
    r: MitRanges,
    firmware: Firmware,
    *,
    temperature: int = 0,
    error: int = 0,
    motor_temperature: int = 0,
) -> bytes:
    """The data bytes of a reply frame (firmware side, used by the emulator).

    ``error`` is the AK error byte (d7) or, on Damiao, the status nibble
    (``DAMIAO_ENABLED``, ``DAMIAO_DISABLED`` or an error code 0x8..0xE).
    Temperatures are whole °C, clamped to a byte.
    """
    p = float_to_uint(position, -r.p_max, r.p_max, _P_BITS)
    v = float_to_uint(velocity, -r.v_max, r.v_max, _V_BITS)
    t = float_to_uint(torque, -r.t_max, r.t_max, _T_BITS)
    if firmware == "damiao":
        head = (motor_id & 0x0F) | (error & 0x0F) << 4
        tail = (_byte(temperature), _byte(motor_temperature))
    else:
        head = motor_id & 0xFF
        tail = (_byte(temperature), error & 0xFF)
    body = (head, p >> 8, p & 0xFF, v >> 4, (v & 0xF) << 4 | t >> 8, t & 0xFF)
    return bytes(body if firmware == "mini_cheetah" else body + tail)


def _byte(x: int) -> int:
    return min(max(int(x), 0), 0xFF)


def unpack_reply(data: bytes, r: MitRanges, firmware: Firmware) -> tuple[int, MotorFeedback] | None:
    """Decode a reply: ``(id key, feedback)``, or ``None`` if shorter than 6 bytes.

    The id key is d0 on mini-cheetah/AK and d0[3:0] on Damiao. On Damiao the
    status nibble gives ``enabled`` and, for codes other than enabled/disabled,
    ``error_code``.
    """
    if len(data) < 6:
        return None
    p = data[1] << 8 | data[2]
    v = data[3] << 4 | data[4] >> 4
    t = (data[4] & 0xF) << 8 | data[5]
    position = uint_to_float(p, -r.p_max, r.p_max, _P_BITS)
    velocity = uint_to_float(v, -r.v_max, r.v_max, _V_BITS)
    torque = uint_to_float(t, -r.t_max, r.t_max, _T_BITS)
    has_tail = len(data) >= 8
    if firmware == "damiao":
        status = data[0] >> 4
        fb = MotorFeedback(
            position,
            velocity,
            torque,
            temperature=float(data[6]) if has_tail else None,
            motor_temperature=float(data[7]) if has_tail else None,
            error_code=0 if status in (DAMIAO_DISABLED, DAMIAO_ENABLED) else status,
            enabled=status == DAMIAO_ENABLED,
        )
        return data[0] & 0x0F, fb
    fb = MotorFeedback(
        position,
        velocity,
        torque,
        temperature=float(data[6]) if has_tail else None,
        error_code=data[7] if has_tail else None,
    )
    return data[0], fb


def id_key(can_id: int, firmware: Firmware) -> int:
    """The part of a motor's CAN id that its replies carry in d0."""
    return can_id & (0x0F if firmware == "damiao" else 0xFF)


class MitCodec:
    """:class:`~seiko.adapters.can.codec.JointCodec` for one MIT-mode actuator."""

    def __init__(self, can_id: int, ranges: MitRanges, firmware: Firmware, master_id: int = 0) -> None:
        self.can_id = can_id
        self.ranges = ranges
        self.firmware = firmware
        self.master_id = master_id
        self.feedback_ids = frozenset({master_id})
        self.reports_enabled = firmware == "damiao"
        self._key = id_key(can_id, firmware)

    def _frame(self, data: bytes) -> can.Message:
        return can.Message(arbitration_id=self.can_id, data=data, is_extended_id=False, check=True)

    def _special(self, code: int) -> list[can.Message]:
        return [self._frame(_SPECIAL_PREFIX + bytes((code,)))]

    def command(self, cmd: MotorCommand) -> list[can.Message]:
        return [self._frame(pack_command(cmd, self.ranges))]

    def enable(self) -> list[can.Message]:
        return self._special(ENABLE)

    def disable(self) -> list[can.Message]:
        return self._special(DISABLE)

    def estop(self) -> list[can.Message]:
        # MIT mode has no separate emergency stop: leaving motor mode removes torque.
        return self._special(DISABLE)

    def set_zero(self) -> list[can.Message]:
        return self._special(SET_ZERO)

    def clear_errors(self) -> list[can.Message]:
        return self._special(CLEAR_ERROR) if self.firmware == "damiao" else []

    def decode(self, msg: can.Message) -> MotorFeedback | None:
        if (
            msg.arbitration_id != self.master_id
            or msg.is_extended_id
            or msg.is_error_frame
            or msg.is_remote_frame
        ):
            return None
        decoded = unpack_reply(bytes(msg.data), self.ranges, self.firmware)
        if decoded is None or decoded[0] != self._key:
            return None
        return decoded[1]
