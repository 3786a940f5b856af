"""The joint map: which robot joint is which actuator on which CAN bus.

A TOML file (examples in ``deploy/can/``)::

    robot = "go2"                     # optional, informative

    [driver]                          # optional; defaults shown
    rate_hz = 1000.0                  # control loop rate
    command_timeout = 0.1             # s without a fresh command -> damping
    damping_timeout = 1.0             # s in damping -> disable
    reply_timeout = 0.05              # s without feedback from a joint -> that joint FAULT
    enable_timeout = 0.5              # s for a joint to confirm enable

    [channels.can0]                   # one python-can bus per channel
    interface = "socketcan"           # any python-can interface, or "zenoh"
    channel = "can0"                  # python-can channel (default: the table name)
    options = { bitrate = 1000000 }   # extra can.Bus keyword arguments

    [defaults]                        # optional: any joint field except name and can_id
    kp = 30.0

    [[joints]]
    name = "FL_hip_joint"             # robot (URDF) joint name
    channel = "can0"
    protocol = "mit"                  # "mit" | "odrive"
    can_id = 0x01                     # MIT motor id (1..0x7FF) or ODrive node id (0..63)
    master_id = 0x00                  # MIT only: id the replies arrive on (default 0)
    actuator = "ak80_9"               # MIT only: a model of seiko.adapters.can.mit.ACTUATORS ...
    ranges = { t_max = 18.0 }         # ... whose ranges may be overridden (p_max, v_max,
                                      # t_max, kp_max, kd_max); without an actuator all of
    firmware = "cubemars"             # p_max/v_max/t_max and the firmware are required
    gear_ratio = 1.0                  # motor rad per joint rad, > 0
    direction = 1                     # +1 | -1
    offset = 0.0                      # joint position at motor zero, rad
    kp = 30.0                         # default stiffness, Nm/rad (joint side)
    kd = 1.0                          # default damping, Nm·s/rad (joint side)
    damping_kd = 1.0                  # watchdog damping, > 0 (default: kd)
    position_limits = [-1.0, 1.0]     # rad
    velocity_limit = 20.0             # rad/s, > 0
    torque_limit = 18.0               # Nm, > 0 (feed-forward torque clamp)
    max_torque_rate = 360.0           # Nm/s feed-forward slew (default 20 * torque_limit)

Validation reports every problem at once, each naming the joint and field;
unknown keys are errors. Limits are checked against what the protocol can
carry in motor space (MIT ranges, ODrive's int16 feed-forward fields), and
arbitration ids against collisions on each channel.
"""

from __future__ import annotations

import math
import tomllib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import can

from seiko.adapters.can import mit, odrive
from seiko.adapters.can.transmission import Transmission

Protocol = Literal["mit", "odrive"]


class JointMapError(ValueError):
    """An invalid joint map; the message lists every problem, one per line."""


@dataclass(frozen=True)
class ChannelConfig:
    """One CAN bus: ``can.Bus(interface=interface, channel=channel, **options)``."""

    name: str
    interface: str
    channel: str
    options: Mapping[str, Any] = field(default_factory=dict)

    def open(self) -> can.BusABC:
        return can.Bus(interface=self.interface, channel=self.channel, **self.options)


@dataclass(frozen=True)
class DriverConfig:
    """Loop rate (Hz) and timeouts (s) of :class:`~seiko.adapters.can.driver.CanJointDriver`."""

    rate_hz: float = 1000.0
    command_timeout: float = 0.1
    damping_timeout: float = 1.0
    reply_timeout: float = 0.05
    enable_timeout: float = 0.5


@dataclass(frozen=True)
class JointSpec:
    """One joint and its actuator, validated. Gains and limits are joint side."""

    name: str
    channel: str
    protocol: Protocol
    can_id: int
    transmission: Transmission
    position_limits: tuple[float, float]
    velocity_limit: float
    torque_limit: float
    kp: float
    kd: float
    damping_kd: float
    max_torque_rate: float
    master_id: int = 0
    actuator: str | None = None
    firmware: mit.Firmware | None = None
    ranges: mit.MitRanges | None = None


@dataclass(frozen=True)
class JointMap:
    """All joints (in map order), the buses they are on, and the driver settings."""

    joints: tuple[JointSpec, ...]
    channels: Mapping[str, ChannelConfig]
    driver: DriverConfig = DriverConfig()
    robot: str | None = None

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints)

    def with_buses(self, interface: str, channel_prefix: str = "", **options: Any) -> JointMap:
        """The same map with every channel on ``interface`` (python-can channel
        ``channel_prefix + name``), e.g. ``with_buses("virtual", "test42-")``."""
        channels = {
            name: ChannelConfig(name, interface, channel_prefix + name, dict(options)) for name in self.channels
        }
        return replace(self, channels=MappingProxyType(channels))

    def with_driver(self, **settings: float) -> JointMap:
        """The same map with some :class:`DriverConfig` fields replaced."""
        return replace(self, driver=replace(self.driver, **settings))


def load_joint_map(path: str | Path) -> JointMap:
    """Read and validate a joint-map TOML file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise JointMapError(f"{path}: {exc}") from exc
    return parse_joint_map(data, source=str(path))


def loads_joint_map(text: str, source: str = "<string>") -> JointMap:
    """Parse and validate joint-map TOML text."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise JointMapError(f"{source}: {exc}") from exc
    return parse_joint_map(data, source=source)


# --- field converters: value -> checked value, or raise _Bad(reason) -------------------------


class _Bad(Exception):
    pass


def _real(v: Any) -> float:
    if isinstance(v, bool) or not isinstance(v, int | float):
        raise _Bad(f"must be a number, got {v!r}")
    if not math.isfinite(v):
        raise _Bad(f"must be finite, got {v!r}")
    return float(v)


def _positive(v: Any) -> float:
    x = _real(v)
    if x <= 0.0:
        raise _Bad(f"must be > 0, got {v!r}")
    return x


def _non_negative(v: Any) -> float:
    x = _real(v)
    if x < 0.0:
        raise _Bad(f"must be >= 0, got {v!r}")
    return x


def _integer(lo: int, hi: int) -> Callable[[Any], int]:
    def conv(v: Any) -> int:
        if isinstance(v, bool) or not isinstance(v, int):
            raise _Bad(f"must be an integer, got {v!r}")
        if not lo <= v <= hi:
            raise _Bad(f"must be in {lo:#x}..{hi:#x}, got {v:#x}")
        return v

    return conv


def _text(v: Any) -> str:
    if not isinstance(v, str) or not v:
        raise _Bad(f"must be a non-empty string, got {v!r}")
    return v


def _choice(options: tuple[str, ...] | Mapping[str, Any]) -> Callable[[Any], str]:
    def conv(v: Any) -> str:
        if v not in options:
            raise _Bad(f"must be one of {', '.join(sorted(options))}; got {v!r}")
        return v

    return conv


def _direction(v: Any) -> int:
    if isinstance(v, bool) or v not in (1, -1):
        raise _Bad(f"must be +1 or -1, got {v!r}")
    return int(v)


def _limits(v: Any) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise _Bad(f"must be [lower, upper], got {v!r}")
    lo, hi = _real(v[0]), _real(v[1])
    if lo >= hi:
        raise _Bad(f"lower must be < upper, got {v!r}")
    return lo, hi


_RANGE_FIELDS = ("p_max", "v_max", "t_max", "kp_max", "kd_max")


def _ranges(v: Any) -> dict[str, float]:
    if not isinstance(v, dict):
        raise _Bad(f"must be a table of {', '.join(_RANGE_FIELDS)}, got {v!r}")
    unknown = sorted(set(v) - set(_RANGE_FIELDS))
    if unknown:
        raise _Bad(f"unknown key(s) {', '.join(unknown)}; allowed: {', '.join(_RANGE_FIELDS)}")
    return {k: _positive(x) for k, x in v.items()}


_JOINT_FIELDS: dict[str, Callable[[Any], Any]] = {
    "name": _text,
    "channel": _text,
    "protocol": _choice(("mit", "odrive")),
    "can_id": _integer(0, 0x7FF),
    "master_id": _integer(0, 0x7FF),
    "actuator": _choice(mit.ACTUATORS),
    "firmware": _choice(mit.FIRMWARES),
    "ranges": _ranges,
    "gear_ratio": _positive,
    "direction": _direction,
    "offset": _real,
    "kp": _non_negative,
    "kd": _non_negative,
    "damping_kd": _positive,
    "position_limits": _limits,
    "velocity_limit": _positive,
    "torque_limit": _positive,
    "max_torque_rate": _positive,
}
_REQUIRED = ("name", "channel", "protocol", "can_id", "position_limits", "velocity_limit", "torque_limit", "kp", "kd")
_MIT_ONLY = ("master_id", "actuator", "firmware", "ranges")
_DRIVER_FIELDS: dict[str, Callable[[Any], Any]] = {f: _positive for f in DriverConfig.__dataclass_fields__}
_TOP_KEYS = ("robot", "driver", "channels", "defaults", "joints")
_CHANNEL_KEYS = ("interface", "channel", "options")


class _Errors:
    def __init__(self, source: str) -> None:
        self.source = source
        self.lines: list[str] = []

    def add(self, where: str, msg: str) -> None:
        self.lines.append(f"{self.source}: {where}: {msg}")

    def unknown(self, where: str, table: Mapping[str, Any], allowed: tuple[str, ...] | Mapping[str, Any]) -> None:
        for key in sorted(set(table) - set(allowed)):
            self.add(where, f"unknown key {key!r} (allowed: {', '.join(allowed)})")

    def raise_if_any(self) -> None:
        if self.lines:
            raise JointMapError("\n".join(self.lines))


def parse_joint_map(data: Mapping[str, Any], source: str = "<dict>") -> JointMap:
    """Validate a decoded TOML document into a :class:`JointMap`.

    Raises :class:`JointMapError` listing every problem found.
    """
    err = _Errors(source)
    err.unknown("top level", data, _TOP_KEYS)
    robot = data.get("robot")
    if robot is not None and not isinstance(robot, str):
        err.add("top level", f"field 'robot': must be a string, got {robot!r}")

    driver = _parse_driver(data.get("driver", {}), err)
    channels = _parse_channels(data.get("channels"), err)

    defaults = data.get("defaults", {})
    if not isinstance(defaults, dict):
        err.add("defaults", "must be a table")
        defaults = {}
    err.unknown("defaults", defaults, tuple(k for k in _JOINT_FIELDS if k not in ("name", "can_id")))

    raw_joints = data.get("joints")
    joints: list[JointSpec] = []
    if not isinstance(raw_joints, list) or not raw_joints:
        err.add("joints", "must be a non-empty array of tables ([[joints]])")
        raw_joints = []
    for i, raw in enumerate(raw_joints):
        if not isinstance(raw, dict):
            err.add(f"joints[{i}]", "must be a table")
            continue
        spec = _parse_joint({**defaults, **raw}, i, channels, err)
        if spec is not None:
            joints.append(spec)

    seen: dict[str, int] = {}
    for i, j in enumerate(joints):
        if j.name in seen:
            err.add(f"joint {j.name!r}", f"field 'name': duplicate (also joints[{seen[j.name]}])")
        seen.setdefault(j.name, i)
    _check_ids(joints, err)
    err.raise_if_any()
    return JointMap(tuple(joints), MappingProxyType(channels), driver, robot)


def _parse_driver(raw: Any, err: _Errors) -> DriverConfig:
    if not isinstance(raw, dict):
        err.add("driver", "must be a table")
        return DriverConfig()
    err.unknown("driver", raw, _DRIVER_FIELDS)
    values = {}
    for key, conv in _DRIVER_FIELDS.items():
        if key in raw:
            try:
                values[key] = conv(raw[key])
            except _Bad as exc:
                err.add("driver", f"field {key!r}: {exc}")
    cfg = DriverConfig(**values)
    if cfg.reply_timeout < 2.0 / cfg.rate_hz:
        err.add("driver", f"field 'reply_timeout': must be at least two loop periods ({2.0 / cfg.rate_hz:g} s)")
    return cfg


def _parse_channels(raw: Any, err: _Errors) -> dict[str, ChannelConfig]:
    if not isinstance(raw, dict) or not raw:
        err.add("channels", "must be a non-empty table of [channels.<name>] tables")
        return {}
    channels = {}
    for name, table in raw.items():
        where = f"channel {name!r}"
        if not isinstance(table, dict):
            err.add(where, "must be a table")
            continue
        err.unknown(where, table, _CHANNEL_KEYS)
        interface = table.get("interface")
        bus_channel = table.get("channel", name)
        options = table.get("options", {})
        if not isinstance(interface, str) or not interface:
            err.add(where, f"field 'interface': must be a python-can interface name, got {interface!r}")
            continue
        if not isinstance(bus_channel, str | int) or isinstance(bus_channel, bool):
            err.add(where, f"field 'channel': must be a string or integer, got {bus_channel!r}")
            continue
        if not isinstance(options, dict):
            err.add(where, f"field 'options': must be a table of can.Bus keyword arguments, got {options!r}")
            continue
        channels[name] = ChannelConfig(name, interface, str(bus_channel), dict(options))
    return channels


def _parse_joint(
    raw: dict[str, Any], index: int, channels: Mapping[str, ChannelConfig], err: _Errors
) -> JointSpec | None:
    name = raw.get("name")
    where = f"joint {name!r}" if isinstance(name, str) and name else f"joints[{index}]"
    n_errors = len(err.lines)
    err.unknown(where, raw, _JOINT_FIELDS)
    v: dict[str, Any] = {}
    for key, conv in _JOINT_FIELDS.items():
        if key in raw:
            try:
                v[key] = conv(raw[key])
            except _Bad as exc:
                err.add(where, f"field {key!r}: {exc}")
    for key in _REQUIRED:
        if key not in raw:
            err.add(where, f"field {key!r}: required")
    if len(err.lines) > n_errors:
        return None

    def bad(key: str, msg: str) -> None:
        err.add(where, f"field {key!r}: {msg}")

    if v["channel"] not in channels:
        bad("channel", f"no [channels.{v['channel']}] table (have: {', '.join(channels) or 'none'})")
    tr = Transmission(v.get("gear_ratio", 1.0), v.get("direction", 1), v.get("offset", 0.0))
    g = tr.gear_ratio
    kd = v["kd"]
    damping_kd = v.get("damping_kd", kd)
    if damping_kd <= 0.0:
        bad("damping_kd", "required (> 0) when kd is 0: the watchdog's damping mode needs it")
    motor_lo, motor_hi = sorted(tr.position_to_motor(q) for q in v["position_limits"])
    firmware = ranges = None
    if v["protocol"] == "mit":
        firmware, ranges = _mit_actuator(v, bad)
        if not 1 <= v["can_id"] <= 0x7FF:
            bad("can_id", "MIT motor ids are 1..0x7ff")
        if ranges is not None:
            if max(-motor_lo, motor_hi) > ranges.p_max:
                bad(
                    "position_limits",
                    f"{list(v['position_limits'])} rad is [{motor_lo:.4g}, {motor_hi:.4g}] rad at the motor, "
                    f"outside the actuator's ±{ranges.p_max:g} rad",
                )
            checks = (
                ("velocity_limit", v["velocity_limit"] * g, ranges.v_max, "rad/s"),
                ("torque_limit", v["torque_limit"] / g, ranges.t_max, "Nm"),
                ("kp", v["kp"] / g**2, ranges.kp_max, "Nm/rad"),
                ("kd", kd / g**2, ranges.kd_max, "Nm·s/rad"),
                ("damping_kd", damping_kd / g**2, ranges.kd_max, "Nm·s/rad"),
            )
            for key, motor_value, limit, unit in checks:
                if motor_value > limit:
                    bad(key, f"{motor_value:.4g} {unit} at the motor exceeds the actuator's {limit:g}")
    else:
        for key in _MIT_ONLY:
            if key in raw:
                bad(key, "only for protocol 'mit'")
        if v["can_id"] > 0x3F:
            bad("can_id", f"ODrive node ids are 0..0x3f, got {v['can_id']:#x}")
        if v["velocity_limit"] * g / odrive.TURN > odrive.FF_MAX:
            bad("velocity_limit", f"exceeds Set_Input_Pos's vel_ff range ±{odrive.FF_MAX} turn/s at the motor")
        if v["torque_limit"] / g > odrive.FF_MAX:
            bad("torque_limit", f"exceeds Set_Input_Pos's torque_ff range ±{odrive.FF_MAX} Nm at the motor")
        if v["kp"] > 0.0 and kd <= 0.0:
            bad("kd", "must be > 0 when kp > 0: ODrive's cascade has no stiffness without damping")
    if len(err.lines) > n_errors:
        return None
    return JointSpec(
        name=v["name"],
        channel=v["channel"],
        protocol=v["protocol"],
        can_id=v["can_id"],
        transmission=tr,
        position_limits=v["position_limits"],
        velocity_limit=v["velocity_limit"],
        torque_limit=v["torque_limit"],
        kp=v["kp"],
        kd=kd,
        damping_kd=damping_kd,
        max_torque_rate=v.get("max_torque_rate", 20.0 * v["torque_limit"]),
        master_id=v.get("master_id", 0),
        actuator=v.get("actuator"),
        firmware=firmware,
        ranges=ranges,
    )


def _mit_actuator(
    v: dict[str, Any], bad: Callable[[str, str], None]
) -> tuple[mit.Firmware | None, mit.MitRanges | None]:
    """Firmware and ranges from ``actuator`` plus ``ranges``/``firmware`` overrides."""
    overrides = v.get("ranges", {})
    model = mit.ACTUATORS.get(v.get("actuator", ""))
    if model is None:
        missing = [k for k in ("p_max", "v_max", "t_max") if k not in overrides]
        if missing:
            bad("ranges", f"needs {', '.join(missing)} when no 'actuator' is given")
        if "firmware" not in v:
            bad("firmware", "required when no 'actuator' is given")
        if missing or "firmware" not in v:
            return None, None
        return v["firmware"], mit.MitRanges(**overrides)
    return v.get("firmware", model.firmware), replace(model.ranges, **overrides)


def _check_ids(joints: list[JointSpec], err: _Errors) -> None:
    """Every arbitration id on a channel has one owner, except MIT reply ids, which
    MIT motors of one firmware may share when the id key in reply byte d0 differs."""
    users: dict[tuple[str, int], list[tuple[JointSpec, str]]] = {}
    for j in joints:
        if j.protocol == "mit":
            users.setdefault((j.channel, j.can_id), []).append((j, "command"))
            users.setdefault((j.channel, j.master_id), []).append((j, "reply"))
        else:
            for cmd in range(32):
                users.setdefault((j.channel, odrive.arbitration_id(j.can_id, cmd)), []).append((j, "ODrive node"))
    reported: set[frozenset[str]] = set()
    for (channel, arb_id), who in users.items():
        if len(who) < 2:
            continue
        desc = ", ".join(f"{j.name!r} ({role})" for j, role in who)
        where = f"channel {channel!r}"
        if all(role == "reply" for _, role in who):
            if len({j.firmware for j, _ in who}) > 1:
                err.add(where, f"id {arb_id:#05x}: replies of different firmwares cannot share an id: {desc}")
                continue
            keys: dict[int, str] = {}
            for j, _ in who:
                key = mit.id_key(j.can_id, j.firmware)
                if key in keys:
                    err.add(
                        where,
                        f"id {arb_id:#05x}: joints {keys[key]!r} and {j.name!r} reply with the same "
                        f"motor id key {key:#x} in d0",
                    )
                keys.setdefault(key, j.name)
            continue
        names = frozenset(j.name for j, _ in who)
        if names not in reported:  # an overlapping ODrive block is reported once, not per id
            reported.add(names)
            err.add(where, f"id {arb_id:#05x} is used by {desc}")
