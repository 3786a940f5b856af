"""The wire protocol: key expressions, messages, their encoding and their validation.

Every process (operator, robot service, adapters, monitor, clients in other languages) speaks
this. ``docs/protocol.md`` is the reference for people writing clients; this module is the
implementation. It has no networking: services and adapters hand the bytes to Zenoh.

Encoding: the **zenoh-ext serialization format** (what ``zenoh.ext.z_serialize`` writes and
``z_deserialize`` / zenoh-cpp ``ext::deserialize`` / Rust ``zenoh_ext::z_deserialize`` read):
little-endian fixed-size scalars, sequences, strings and maps as a LEB128 length then the
elements, tuples (messages) as their fields back to back. It is written here directly so that
numpy arrays go out without conversion (a ``list[float64]`` is a length and the raw buffer), and
so that this package stays free of transport imports. The tests check byte equality with zenoh.

Every message starts with the same header::

    version u8 | kind u8 | seq u64 | stamp f64 (s, UNIX time at send) | lease u64 | sender str

Receivers drop messages whose ``seq`` is not newer than the last one from the same sender
(out of order, duplicates) and measure latency from ``stamp``. ``lease`` is the token the robot
gave the operator holding the ``control`` lease: every operator command carries it, anything
else carries 0. A header is malformed when its stamp is not finite or its seq is 0.
"""

from __future__ import annotations

import json
import math
import struct
import time
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

SCHEMA_VERSION = 2
DEFAULT_ROBOT_ID = "robot"
MAX_NAME = 256  # bytes of a sender or effector name
DEFAULT_ROBOT_PORT = 7447


class ProtocolError(ValueError):
    """A payload that cannot be decoded, or a message that fails validation."""


# --- key expressions -------------------------------------------------------------------------


@dataclass(frozen=True)
class Keys:
    """Key expressions of one robot, all under ``seiko/<robot_id>/``."""

    robot_id: str = DEFAULT_ROBOT_ID

    def __post_init__(self) -> None:
        if not self.robot_id or any(c in self.robot_id for c in "/*$?#"):
            raise ValueError(f"robot id {self.robot_id!r} must be a plain key chunk (no / * $ ? #)")

    @property
    def prefix(self) -> str:
        return f"seiko/{self.robot_id}"

    @property
    def cmd_effectors(self) -> str:
        return f"{self.prefix}/cmd/effectors"

    @property
    def cmd_contacts(self) -> str:
        return f"{self.prefix}/cmd/contacts"

    @property
    def cmd_base_wrench(self) -> str:
        """The known external wrench on the base (a payload, a tether), from the operator."""
        return f"{self.prefix}/cmd/base_wrench"

    @property
    def reference(self) -> str:
        return f"{self.prefix}/reference"

    @property
    def status(self) -> str:
        return f"{self.prefix}/status"

    @property
    def joints_state(self) -> str:
        return f"{self.prefix}/joints/state"

    def wrench(self, effector: str) -> str:
        return f"{self.prefix}/wrench/{effector}"

    @property
    def wrench_all(self) -> str:
        return f"{self.prefix}/wrench/*"

    def sim_push(self, effector: str) -> str:
        """A simulator applies this wrench on the effector while it keeps arriving (tests, demos)."""
        return f"{self.prefix}/sim/push/{effector}"

    @property
    def info(self) -> str:
        return f"{self.prefix}/info"

    @property
    def control(self) -> str:
        return f"{self.prefix}/control"

    def alive(self, role: str, identity: str) -> str:
        return f"{self.prefix}/alive/{role}/{identity}"

    def alive_role(self, role: str) -> str:
        return f"{self.prefix}/alive/{role}/*"

    @property
    def everything(self) -> str:
        return f"{self.prefix}/**"


@dataclass(frozen=True)
class QoS:
    """How a key is published. Services map these names onto Zenoh's enums.

    ``congestion``: "block" (never dropped: the publisher waits) or "drop" (the oldest data is
    dropped under congestion). ``express``: sent at once, not batched.
    """

    reliable: bool
    congestion: str
    priority: str
    express: bool


QOS = {
    "cmd/effectors": QoS(reliable=True, congestion="drop", priority="interactive_high", express=True),
    "cmd/contacts": QoS(reliable=True, congestion="block", priority="interactive_high", express=True),
    "cmd/base_wrench": QoS(reliable=True, congestion="block", priority="interactive_high", express=True),
    "reference": QoS(reliable=True, congestion="drop", priority="real_time", express=True),
    "joints/state": QoS(reliable=True, congestion="drop", priority="real_time", express=True),
    "wrench": QoS(reliable=True, congestion="drop", priority="real_time", express=True),
    "status": QoS(reliable=True, congestion="drop", priority="data", express=False),
}


def zenoh_config(
    mode: str = "peer",
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",),
    connect: tuple[str, ...] = (),
    lease_ms: int = 1000,
    gossip: bool = True,
) -> dict:
    """A loopback-only Zenoh configuration (JSON5-compatible dict).

    Defaults: listen on an ephemeral loopback port, multicast scouting off, gossip on (so
    peers that connect to one well-known peer mesh with each other: Zenoh peers do not route
    for one another), and a 1 s lease so that a frozen peer is detected within ~1 s.
    """
    return {
        "mode": mode,
        "listen": {"endpoints": list(listen)},
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": gossip}},
        "transport": {"link": {"tx": {"lease": int(lease_ms)}}},
    }


# --- encoding primitives (zenoh-ext serialization) ----------------------------------------------

_U8 = struct.Struct("<B")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_F64 = struct.Struct("<d")
_HEADER = struct.Struct("<BBQdQ")


class Writer:
    def __init__(self) -> None:
        self.buffer = bytearray()

    def varint(self, value: int) -> None:
        while value >= 0x80:
            self.buffer.append((value & 0x7F) | 0x80)
            value >>= 7
        self.buffer.append(value)

    def u8(self, value: int) -> None:
        self.buffer += _U8.pack(value)

    def boolean(self, value: bool) -> None:
        self.buffer.append(1 if value else 0)

    def u32(self, value: int) -> None:
        self.buffer += _U32.pack(value)

    def u64(self, value: int) -> None:
        self.buffer += _U64.pack(value)

    def f64(self, value: float) -> None:
        self.buffer += _F64.pack(value)

    def string(self, value: str) -> None:
        data = value.encode()
        self.varint(len(data))
        self.buffer += data

    def array(self, values) -> None:
        """A ``list[float64]``: length, then the raw little-endian doubles."""
        array = np.asarray(values, dtype="<f8").ravel()
        self.varint(array.shape[0])
        self.buffer += array.tobytes()

    def strings(self, values: list[str]) -> None:
        self.varint(len(values))
        for value in values:
            self.string(value)

    def bytes(self) -> bytes:
        return bytes(self.buffer)


class Reader:
    def __init__(self, data: bytes) -> None:
        self.data = memoryview(data)
        self.offset = 0

    def _take(self, size: int) -> memoryview:
        end = self.offset + size
        if size < 0 or end > len(self.data):
            raise ProtocolError(f"truncated payload: needed {size} bytes at offset {self.offset}, have {len(self.data) - self.offset}")
        chunk = self.data[self.offset : end]
        self.offset = end
        return chunk

    def varint(self) -> int:
        value, shift = 0, 0
        while True:
            byte = self._take(1)[0]
            value |= (byte & 0x7F) << shift
            if byte < 0x80:
                return value
            shift += 7
            if shift > 63:
                raise ProtocolError("malformed length (varint longer than 64 bits)")

    def u8(self) -> int:
        return self._take(1)[0]

    def boolean(self) -> bool:
        value = self._take(1)[0]
        if value > 1:
            raise ProtocolError(f"malformed bool {value}")
        return value == 1

    def u32(self) -> int:
        return _U32.unpack(self._take(4))[0]

    def u64(self) -> int:
        return _U64.unpack(self._take(8))[0]

    def f64(self) -> float:
        return _F64.unpack(self._take(8))[0]

    def string(self, limit: int = 4096) -> str:
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"string of {size} bytes exceeds {limit}")
        try:
            return bytes(self._take(size)).decode()
        except UnicodeDecodeError:
            raise ProtocolError("string is not UTF-8") from None

    def array(self, limit: int = 4096) -> np.ndarray:
        """A ``list[float64]`` as a read-only view of the payload (no copy)."""
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"array of {size} values exceeds {limit}")
        return np.frombuffer(self._take(8 * size), dtype="<f8")

    def strings(self, limit: int = 1024) -> list[str]:
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"list of {size} strings exceeds {limit}")
        return [self.string() for _ in range(size)]

    def count(self, limit: int) -> int:
        size = self.varint()
        if size > limit:
            raise ProtocolError(f"list of {size} entries exceeds {limit}")
        return size

    def done(self) -> None:
        if self.offset != len(self.data):
            raise ProtocolError(f"{len(self.data) - self.offset} unexpected trailing bytes")


# --- messages ---------------------------------------------------------------------------------


class Kind(IntEnum):
    EFFECTOR_COMMANDS = 1
    CONTACT_COMMAND = 2
    REFERENCE = 3
    STATUS = 4
    JOINT_STATE = 5
    WRENCH = 6
    CONTROL_REQUEST = 7
    CONTROL_REPLY = 8


class PoseMode(IntEnum):
    NONE = 0  # no pose in this entry (velocity / force-rate only)
    ABSOLUTE = 1  # the pose is the target (world)
    RELATIVE = 2  # the pose is a tracker pose; its displacement while the clutch is held moves the target


class ContactActionCode(IntEnum):
    ENABLE = 0
    DISABLE = 1
    PUSH_ON = 2
    PUSH_OFF = 3


class PhaseCode(IntEnum):
    DISABLED = 0
    ENABLING = 1
    ENABLED = 2
    DISABLING = 3


class ControlAction(IntEnum):
    ACQUIRE = 0
    RELEASE = 1


@dataclass
class Header:
    kind: Kind
    seq: int
    stamp: float
    sender: str
    lease: int = 0  # the control lease token (operator commands), else 0
    version: int = SCHEMA_VERSION

    def write(self, w: Writer) -> None:
        w.buffer += _HEADER.pack(self.version, int(self.kind), self.seq, self.stamp, self.lease)
        w.string(self.sender)

    @staticmethod
    def read(r: Reader) -> Header:
        version, kind, seq, stamp, lease = _HEADER.unpack(r._take(_HEADER.size))
        if version != SCHEMA_VERSION:
            raise ProtocolError(f"schema version {version}, this build speaks {SCHEMA_VERSION}")
        try:
            kind = Kind(kind)
        except ValueError:
            raise ProtocolError(f"unknown message kind {kind}") from None
        if not math.isfinite(stamp):
            raise ProtocolError(f"stamp {stamp} is not a time")
        if seq == 0:
            raise ProtocolError("seq 0: sequence numbers start at 1")
        return Header(kind, seq, stamp, r.string(limit=MAX_NAME), lease, version)


def peek_header(payload: bytes) -> Header:
    """The header alone (cheap): lets a receiver drop a message before decoding its body."""
    return Header.read(Reader(payload))


def _expect(header: Header, kind: Kind) -> None:
    if header.kind is not kind:
        raise ProtocolError(f"expected a {kind.name} message, got {header.kind.name}")


class Sequencer:
    """Sender side: stamps messages with increasing sequence numbers, the send time and, once
    the robot granted one, the control lease token."""

    def __init__(self, sender: str) -> None:
        self.sender = sender
        self.seq = 0
        self.lease = 0

    def header(self, kind: Kind) -> Header:
        self.seq += 1
        return Header(kind, self.seq, time.time(), self.sender, self.lease)


@dataclass
class EffectorCommand:
    """One effector's command: a pose target and/or velocity command, in the world frame.

    ``position`` (m), ``orientation`` quaternion ``[x, y, z, w]`` (unit); ``linear_velocity``
    (m/s) and ``angular_velocity`` (rad/s) move the target while they are streamed;
    ``normal_force_rate`` (N/s) changes the normal force of a contact in push mode.
    """

    name: str
    mode: PoseMode = PoseMode.NONE
    clutch: bool = False
    position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))
    linear_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    normal_force_rate: float = 0.0


# Bounds beyond which a command is "absurd" (a units error or garbage), not a bold request.
MAX_POSITION = 100.0  # m from the world origin
MAX_LINEAR_VELOCITY = 10.0  # m/s
MAX_ANGULAR_VELOCITY = 20.0  # rad/s
MAX_FORCE_RATE = 1000.0  # N/s
MAX_WRENCH = 1e5  # N or Nm per component (the robot's preset sets its own, tighter, bounds)
QUATERNION_TOLERANCE = 1e-3


@dataclass
class EffectorCommands:
    header: Header
    commands: list[EffectorCommand]

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.varint(len(self.commands))
        for c in self.commands:
            w.string(c.name)
            w.u8(int(c.mode))
            w.boolean(c.clutch)
            w.array(c.position)
            w.array(c.orientation)
            w.array(c.linear_velocity)
            w.array(c.angular_velocity)
            w.f64(c.normal_force_rate)
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> EffectorCommands:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.EFFECTOR_COMMANDS)
        commands = []
        for _ in range(r.count(64)):
            name = r.string(256)
            mode_code = r.u8()
            try:
                mode = PoseMode(mode_code)
            except ValueError:
                raise ProtocolError(f"{name}: unknown pose mode {mode_code}") from None
            commands.append(
                EffectorCommand(name, mode, r.boolean(), r.array(8), r.array(8), r.array(8), r.array(8), r.f64())
            )
        r.done()
        message = EffectorCommands(header, commands)
        message.validate()
        return message

    def validate(self) -> None:
        """Reject NaN/Inf, wrong sizes, non-unit quaternions and absurd magnitudes."""
        for c in self.commands:
            sizes = {"position": 3, "orientation": 4, "linear_velocity": 3, "angular_velocity": 3}
            for key, size in sizes.items():
                value = getattr(c, key)
                if value.shape != (size,):
                    raise ProtocolError(f"{c.name}: {key} must have {size} values, got {value.shape[0]}")
                if not np.all(np.isfinite(value)):
                    raise ProtocolError(f"{c.name}: {key} is not finite")
            if not math.isfinite(c.normal_force_rate):
                raise ProtocolError(f"{c.name}: normal_force_rate is not finite")
            if c.mode is not PoseMode.NONE and np.linalg.norm(c.position) > MAX_POSITION:
                raise ProtocolError(f"{c.name}: position {np.linalg.norm(c.position):.1f} m from the origin is absurd")
            # Every mode: a quaternion that is not one is garbage, whether or not it is used.
            norm = float(np.linalg.norm(c.orientation))
            if abs(norm - 1.0) > QUATERNION_TOLERANCE:
                raise ProtocolError(f"{c.name}: orientation quaternion has norm {norm:.4f}, not 1")
            if np.linalg.norm(c.linear_velocity) > MAX_LINEAR_VELOCITY:
                raise ProtocolError(f"{c.name}: linear velocity above {MAX_LINEAR_VELOCITY} m/s")
            if np.linalg.norm(c.angular_velocity) > MAX_ANGULAR_VELOCITY:
                raise ProtocolError(f"{c.name}: angular velocity above {MAX_ANGULAR_VELOCITY} rad/s")
            if abs(c.normal_force_rate) > MAX_FORCE_RATE:
                raise ProtocolError(f"{c.name}: normal force rate above {MAX_FORCE_RATE} N/s")
        names = [c.name for c in self.commands]
        if len(set(names)) != len(names):
            raise ProtocolError("an effector appears twice in one command")


@dataclass
class ContactCommand:
    header: Header
    effector: str
    action: ContactActionCode

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.string(self.effector)
        w.u8(int(self.action))
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> ContactCommand:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.CONTACT_COMMAND)
        effector = r.string(256)
        code = r.u8()
        r.done()
        try:
            action = ContactActionCode(code)
        except ValueError:
            raise ProtocolError(f"unknown contact action {code}") from None
        return ContactCommand(header, effector, action)


@dataclass
class EffectorReference:
    """An effector in a reference: contact phase, wrench (planes: local [f; τ]; points: world
    force; zeros when disabled), the filtered target pose (world, quaternion xyzw) — for an
    enabled contact, the pose where the contact was made — and the contact frame (world,
    quaternion xyzw; its z axis is the surface normal: for points the frame ``C``)."""

    name: str
    phase: PhaseCode
    wrench: np.ndarray
    target_position: np.ndarray
    target_orientation: np.ndarray
    contact_orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))


@dataclass
class Reference:
    """The whole-body reference published every control tick.

    ``q`` (nq, Pinocchio order: base position, base quaternion xyzw, joints), ``v`` (nv),
    ``tau`` (nj, Nm), ``joint_positions_ahead`` (nj, rad: ``q_j + dt_ahead·v_j``, what position
    servos should track). ``command_seq``/``command_stamp`` identify the newest operator command
    applied, for end-to-end latency. ``base_wrench`` (6): the known external wrench on the base
    that the equilibrium holds (world ``[f; τ]``, torque about the base origin; zeros if none).
    """

    header: Header
    command_seq: int
    command_stamp: float
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    joint_positions_ahead: np.ndarray
    effectors: list[EffectorReference]
    base_wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.u64(self.command_seq)
        w.f64(self.command_stamp)
        w.array(self.q)
        w.array(self.v)
        w.array(self.tau)
        w.array(self.joint_positions_ahead)
        w.array(self.base_wrench)
        w.varint(len(self.effectors))
        for e in self.effectors:
            w.string(e.name)
            w.u8(int(e.phase))
            w.array(e.wrench)
            w.array(e.target_position)
            w.array(e.target_orientation)
            w.array(e.contact_orientation)
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> Reference:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.REFERENCE)
        command_seq, command_stamp = r.u64(), r.f64()
        q, v, tau, ahead, base_wrench = r.array(), r.array(), r.array(), r.array(), r.array(6)
        effectors = []
        for _ in range(r.count(64)):
            name = r.string(256)
            code = r.u8()
            if code > max(PhaseCode):
                raise ProtocolError(f"{name}: unknown contact phase {code}")
            effectors.append(EffectorReference(name, PhaseCode(code), r.array(6), r.array(3), r.array(4), r.array(4)))
        r.done()
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(tau)) and np.all(np.isfinite(ahead))):
            raise ProtocolError("reference is not finite")
        if tau.shape != ahead.shape:
            raise ProtocolError("reference torques and positions differ in size")
        if base_wrench.shape != (6,) or not np.all(np.isfinite(base_wrench)):
            raise ProtocolError("reference base wrench must be 6 finite values")
        return Reference(header, command_seq, command_stamp, q, v, tau, ahead, effectors, base_wrench)


@dataclass
class EffectorStatus:
    name: str
    phase: PhaseCode
    normal_force: float
    position: np.ndarray  # current effector pose of the reference (world)
    orientation: np.ndarray  # quaternion xyzw


@dataclass
class Status:
    """The robot service's state, at ~20 Hz.

    ``state``: "initializing", "running", "holding" (a fault: the last feasible reference is
    held) or "frozen" (no live operator command: targets held where the robot is).
    ``rejections``: ``(reason, count)`` of the commands refused since the previous status.
    ``ratios``: the most saturated constraints ``(name, value in [0, 1])``.
    """

    header: Header
    state: str
    lease_holder: str
    ticks: int
    overruns: int
    period_p99_us: float
    step_time_us: float
    solve_time_us: float
    base_residual: float
    max_torque_ratio: float
    effectors: list[EffectorStatus]
    ratios: list[tuple[str, float]]
    active: list[str]
    faults: list[str]
    rejections: list[tuple[str, int]]
    events: list[str]

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.string(self.state)
        w.string(self.lease_holder)
        w.u64(self.ticks)
        w.u64(self.overruns)
        for value in (self.period_p99_us, self.step_time_us, self.solve_time_us, self.base_residual, self.max_torque_ratio):
            w.f64(value)
        w.varint(len(self.effectors))
        for e in self.effectors:
            w.string(e.name)
            w.u8(int(e.phase))
            w.f64(e.normal_force)
            w.array(e.position)
            w.array(e.orientation)
        w.varint(len(self.ratios))
        for name, value in self.ratios:
            w.string(name)
            w.f64(value)
        w.strings(self.active)
        w.strings(self.faults)
        w.varint(len(self.rejections))
        for reason, count in self.rejections:
            w.string(reason)
            w.u32(count)
        w.strings(self.events)
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> Status:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.STATUS)
        state, holder = r.string(), r.string()
        ticks, overruns = r.u64(), r.u64()
        floats = [r.f64() for _ in range(5)]
        effectors = []
        for _ in range(r.count(64)):
            name = r.string()
            code = r.u8()
            if code > max(PhaseCode):
                raise ProtocolError(f"{name}: unknown contact phase {code}")
            effectors.append(EffectorStatus(name, PhaseCode(code), r.f64(), r.array(3), r.array(4)))
        ratios = [(r.string(), r.f64()) for _ in range(r.count(256))]
        active, faults = r.strings(), r.strings()
        rejections = [(r.string(), r.u32()) for _ in range(r.count(256))]
        events = r.strings()
        r.done()
        return Status(header, state, holder, ticks, overruns, *floats, effectors, ratios, active, faults, rejections, events)

    def effector(self, name: str) -> EffectorStatus:
        for e in self.effectors:
            if e.name == name:
                return e
        raise KeyError(name)


@dataclass
class JointState:
    """Measured joints in the robot's joint order (see ``info``): rad, rad/s, Nm.

    ``base_pose``: measured base ``[x, y, z, qx, qy, qz, qw]`` (world) when known, else empty.
    """

    header: Header
    positions: np.ndarray
    velocities: np.ndarray
    torques: np.ndarray
    base_pose: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.array(self.positions)
        w.array(self.velocities)
        w.array(self.torques)
        w.array(self.base_pose)
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> JointState:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.JOINT_STATE)
        message = JointState(header, r.array(), r.array(), r.array(), r.array(7))
        r.done()
        n = message.positions.shape[0]
        if message.velocities.shape[0] not in (0, n) or message.torques.shape[0] not in (0, n):
            raise ProtocolError("joint state arrays differ in size")
        if message.base_pose.shape[0] not in (0, 7):
            raise ProtocolError("base pose must have 7 values or none")
        for name in ("positions", "velocities", "torques", "base_pose"):
            if not np.all(np.isfinite(getattr(message, name))):
                raise ProtocolError(f"joint state {name} is not finite")
        return message


class WrenchFrame(IntEnum):
    WORLD = 0  # world axes, at the effector frame origin
    LOCAL = 1  # the effector frame's axes


@dataclass
class Wrench:
    """A measured external wrench ``[fx, fy, fz, τx, τy, τz]`` (N, Nm) at an effector, applied
    by the environment (or a person) on the robot."""

    header: Header
    frame: WrenchFrame
    wrench: np.ndarray

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.u8(int(self.frame))
        w.array(self.wrench)
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> Wrench:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.WRENCH)
        code = r.u8()
        wrench = r.array(6)
        r.done()
        try:
            frame = WrenchFrame(code)
        except ValueError:
            raise ProtocolError(f"unknown wrench frame {code}") from None
        if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
            raise ProtocolError("a wrench is 6 finite values")
        if np.abs(wrench).max() > MAX_WRENCH:
            raise ProtocolError(f"a wrench component above {MAX_WRENCH:.0e} N or Nm is absurd")
        return Wrench(header, frame, wrench)


@dataclass
class ControlRequest:
    header: Header
    action: ControlAction

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.u8(int(self.action))
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> ControlRequest:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.CONTROL_REQUEST)
        code = r.u8()
        r.done()
        try:
            return ControlRequest(header, ControlAction(code))
        except ValueError:
            raise ProtocolError(f"unknown control action {code}") from None


@dataclass
class ControlReply:
    """``granted``: the requester holds the lease (acquire) or no longer does (release).
    ``lease``: on a granted acquire, the token every command of the holder must carry in its
    header (0 otherwise). ``holder``: who holds the lease now ("" for nobody)."""

    header: Header
    granted: bool
    holder: str
    reason: str
    lease: int = 0

    def encode(self) -> bytes:
        w = Writer()
        self.header.write(w)
        w.boolean(self.granted)
        w.string(self.holder)
        w.string(self.reason)
        w.u64(self.lease)
        return w.bytes()

    @staticmethod
    def decode(payload: bytes) -> ControlReply:
        r = Reader(payload)
        header = Header.read(r)
        _expect(header, Kind.CONTROL_REPLY)
        reply = ControlReply(header, r.boolean(), r.string(), r.string(), r.u64())
        r.done()
        return reply


def encode_info(info: dict) -> bytes:
    """``info`` replies are one JSON document (UTF-8): a self-description, read rarely."""
    return json.dumps({"schema_version": SCHEMA_VERSION, **info}).encode()


def decode_info(payload: bytes) -> dict:
    try:
        info = json.loads(bytes(payload).decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as error:
        raise ProtocolError(f"info is not JSON: {error}") from None
    if info.get("schema_version") != SCHEMA_VERSION:
        raise ProtocolError(f"info schema version {info.get('schema_version')}, expected {SCHEMA_VERSION}")
    return info
