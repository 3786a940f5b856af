"""The wire protocol: key expressions, messages, their encoding and their validation.

Every process (operator, robot service, adapters, monitor, clients in other languages) speaks
this. ``docs/protocol.md`` is the reference for people writing clients (the tests check its field
tables against the schemas below); this module is the implementation. It has no networking:
services and adapters hand the bytes to Zenoh (the transport settings — QoS, Zenoh configuration —
are in ``services/session.py``).

Encoding: the **zenoh-ext serialization format** (what ``zenoh.ext.z_serialize`` writes and
``z_deserialize`` / zenoh-cpp ``ext::deserialize`` / Rust ``zenoh_ext::z_deserialize`` read):
little-endian fixed-size scalars, sequences, strings and maps as a LEB128 length then the
elements, tuples (messages, and the structs nested in them) as their fields back to back. It is
written here directly so that numpy arrays go out without conversion (a ``list[float64]`` is a
length and the raw buffer) and come in as views of the payload, and so that this package stays
free of transport imports. The tests check byte equality with zenoh.

Every message starts with the same header::

    version u8 | kind u8 | seq u64 | stamp f64 (s, UNIX time at send) | lease u64 | sender str

Receivers drop messages whose ``seq`` is not newer than the last one from the same sender
(out of order, duplicates) and measure latency from ``stamp``. ``lease`` is the token the robot
gave the operator holding the ``control`` lease: every operator command carries it, anything
else carries 0 (the lease is per effector: each holder has its own token, for the effectors it
holds). A header is malformed when its stamp is not finite or its seq is 0.

Each message (and each struct nested in one, and the header) is a plain dataclass with a
``SCHEMA``: its fields in wire order, each a ``Field`` with a wire type (``U8``, ``U32``, ``U64``,
``F64``, ``BOOL``, ``Code`` — an enum as a u8, e.g. ``seiko.contact.ContactPhase`` —, ``Str``,
``F64s``, ``List`` of any of them, ``Tuple``, or a nested struct's schema), the checks its value
must pass (an exact size, finite), then the rules (``Rule``) the whole must satisfy.
``wire_struct`` / ``wire_message`` compile it once, at import, into the class's ``encode``,
``decode`` and ``validate``. Decoding raises ``ProtocolError`` and nothing else, whatever the
bytes, checking in this order: the header, the bytes of the body (truncated, a length beyond its
limit, not UTF-8, an unknown enum code), trailing bytes, the field checks (in wire order, each
nested struct's own checks and rules at its place), then the rules.
"""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np

from seiko.contact import ContactAction, ContactPhase
from seiko.wire import (
    BOOL,
    F64,
    U32,
    U64,
    Code,
    F64s,
    Field,
    List,
    ProtocolError,
    Reader,
    Rule,
    Scalar,
    Schema,
    Str,
    Tuple,
    wire_struct,
)

SCHEMA_VERSION = 4
DEFAULT_ROBOT_ID = "robot"
MAX_NAME = 256  # bytes of a sender or effector name
MAX_APPLIED = 1024  # entries of a status's ``applied``: 25 ticks of 40 messages each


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


class ControlAction(IntEnum):
    ACQUIRE = 0
    RELEASE = 1


class WrenchFrame(IntEnum):
    WORLD = 0  # world axes, at the effector frame origin
    LOCAL = 1  # the effector frame's axes


def _version(version: int) -> int:
    if version != SCHEMA_VERSION:
        raise ProtocolError(f"schema version {version}, this build speaks {SCHEMA_VERSION}")
    return version


VERSION = Scalar("u8", "B", from_wire=_version)  # the header's first field: this build's or malformed


@wire_struct
@dataclass
class Header:
    """Every message's first fields; on the wire in ``SCHEMA`` order (version first, sender last)."""

    kind: Kind
    seq: int
    stamp: float
    sender: str
    lease: int = 0  # the control lease token (operator commands), else 0
    version: int = SCHEMA_VERSION

    SCHEMA = Schema(
        Field("version", VERSION),
        Field("kind", Code(Kind, "message kind")),
        Field("seq", U64),
        Field("stamp", F64, finite=True, error="stamp {value} is not a time"),
        Field("lease", U64),
        Field("sender", Str(MAX_NAME)),
        rules=(Rule(lambda h: h.seq != 0, "seq 0: sequence numbers start at 1"),),
    )


def _read_header(r: Reader) -> Header:
    header = Header.SCHEMA.read(r)
    Header.SCHEMA.validate(header)
    return header


def _named(effectors: list, name: str):
    """The entry of ``effectors`` (a message's per-effector list) called ``name``; KeyError if none."""
    for effector in effectors:
        if effector.name == name:
            return effector
    raise KeyError(name)


def wire_message(kind: Kind) -> Callable[[type], type]:
    """Compile a message's ``SCHEMA`` (its fields after the header) into its ``encode() -> bytes``,
    ``decode(payload)`` (a staticmethod: the header, checked first, the body, then validation)
    and ``validate()``."""

    def bind(cls: type) -> type:
        cls.SCHEMA.bind(cls, kind, (Header.SCHEMA.write, _read_header))
        return cls

    return bind


def peek_header(payload: bytes) -> Header:
    """The header alone (cheap): lets a receiver drop a message before decoding its body."""
    return _read_header(Reader(payload))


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


# Bounds beyond which a command is "absurd" (a units error or garbage), not a bold request.
MAX_POSITION = 100.0  # m from the world origin
MAX_LINEAR_VELOCITY = 10.0  # m/s
MAX_ANGULAR_VELOCITY = 20.0  # rad/s
MAX_FORCE_RATE = 1000.0  # N/s
MAX_WRENCH = 1e5  # N or Nm per component (the robot's preset sets its own, tighter, bounds)
QUATERNION_TOLERANCE = 1e-3



def _norm(vector: np.ndarray) -> float:
    """The Euclidean norm, without overflow: a corrupted 1e200 is absurd, not a RuntimeWarning.
    (Of floats: unpacking an array gives numpy scalars, four times slower here.)"""
    return math.hypot(*(vector.tolist() if type(vector) is np.ndarray else vector))


@wire_struct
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

    # Wrong sizes are read (up to 8 values) so that the error can say how many came.
    SCHEMA = Schema(
        Field("name", Str(MAX_NAME)),
        Field("mode", Code(PoseMode, "pose mode")),
        Field("clutch", BOOL),
        Field("position", F64s(3, limit=8), finite=True),
        Field("orientation", F64s(4, limit=8), finite=True),
        Field("linear_velocity", F64s(3, limit=8), finite=True),
        Field("angular_velocity", F64s(3, limit=8), finite=True),
        Field("normal_force_rate", F64, finite=True),
        label="{name}: ",
        rules=(
            Rule(lambda c: c.mode is PoseMode.NONE or _norm(c.position) <= MAX_POSITION,
                 lambda c: f"{c.name}: position {_norm(c.position):.1f} m from the origin is absurd"),
            # Every mode: a quaternion that is not one is garbage, whether or not it is used.
            Rule(lambda c: abs(_norm(c.orientation) - 1.0) <= QUATERNION_TOLERANCE,
                 lambda c: f"{c.name}: orientation quaternion has norm {_norm(c.orientation):.4f}, not 1"),
            Rule(lambda c: _norm(c.linear_velocity) <= MAX_LINEAR_VELOCITY,
                 lambda c: f"{c.name}: linear velocity above {MAX_LINEAR_VELOCITY} m/s"),
            Rule(lambda c: _norm(c.angular_velocity) <= MAX_ANGULAR_VELOCITY,
                 lambda c: f"{c.name}: angular velocity above {MAX_ANGULAR_VELOCITY} rad/s"),
            Rule(lambda c: abs(c.normal_force_rate) <= MAX_FORCE_RATE,
                 lambda c: f"{c.name}: normal force rate above {MAX_FORCE_RATE} N/s"),
        ),
    )


@wire_message(Kind.EFFECTOR_COMMANDS)
@dataclass
class EffectorCommands:
    """Commands for some effectors; rejected whole (NaN/Inf, wrong sizes, non-unit quaternions,
    absurd magnitudes, an effector twice)."""

    header: Header
    commands: list[EffectorCommand]

    SCHEMA = Schema(
        Field("commands", List(EffectorCommand.SCHEMA, 64)),
        rules=(Rule(lambda m: len({c.name for c in m.commands}) == len(m.commands),
                    "an effector appears twice in one command"),),
    )


@wire_message(Kind.CONTACT_COMMAND)
@dataclass
class ContactCommand:
    header: Header
    effector: str
    action: ContactAction

    SCHEMA = Schema(
        Field("effector", Str(MAX_NAME)),
        Field("action", Code(ContactAction, "contact action")),
    )


@wire_struct
@dataclass
class EffectorReference:
    """An effector in a reference: contact phase, wrench (planes: local [f; τ]; points: world
    force; zeros when disabled), the filtered target pose (world, quaternion xyzw) — for an
    enabled contact, the pose where the contact was made — and the contact frame (world,
    quaternion xyzw; its z axis is the surface normal: for points the frame ``C``)."""

    name: str
    phase: ContactPhase
    wrench: np.ndarray
    target_position: np.ndarray
    target_orientation: np.ndarray
    contact_orientation: np.ndarray = field(default_factory=lambda: np.array([0.0, 0.0, 0.0, 1.0]))

    SCHEMA = Schema(
        Field("name", Str(MAX_NAME)),
        Field("phase", Code(ContactPhase, "contact phase")),
        Field("wrench", F64s(limit=6)),
        Field("target_position", F64s(limit=3)),
        Field("target_orientation", F64s(limit=4)),
        Field("contact_orientation", F64s(limit=4)),
        label="{name}: ",
    )


@wire_message(Kind.REFERENCE)
@dataclass
class Reference:
    """The whole-body reference published every control tick.

    ``q`` (nq, Pinocchio order: base position, base quaternion xyzw, joints), ``v`` (nv),
    ``tau`` (nj, Nm), ``joint_positions_ahead`` (nj, rad: ``q_j + dt_ahead·v_j``, what position
    servos should track). ``command_seq``/``command_stamp`` identify the newest operator command
    applied, for end-to-end latency. ``base_wrench`` (6): the known external wrench on the base
    that the equilibrium holds (world ``[f; τ]``, torque about the base origin; zeros if none).
    On the wire ``base_wrench`` comes before ``effectors``.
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

    def effector(self, name: str) -> EffectorReference:
        return _named(self.effectors, name)

    SCHEMA = Schema(
        Field("command_seq", U64),
        Field("command_stamp", F64),
        Field("q", F64s(), finite=True, error="reference is not finite"),
        Field("v", F64s()),
        Field("tau", F64s(), finite=True, error="reference is not finite"),
        Field("joint_positions_ahead", F64s(), finite=True, error="reference is not finite"),
        Field("base_wrench", F64s(6), finite=True, error="reference base wrench must be 6 finite values"),
        Field("effectors", List(EffectorReference.SCHEMA, 64)),
        rules=(Rule(lambda m: len(m.tau) == len(m.joint_positions_ahead),
                    "reference torques and positions differ in size"),),
    )


@wire_struct
@dataclass
class EffectorStatus:
    name: str
    phase: ContactPhase
    normal_force: float
    position: np.ndarray  # current effector pose of the reference (world)
    orientation: np.ndarray  # quaternion xyzw
    holder: str = ""  # who holds this effector's lease ("" for nobody)

    SCHEMA = Schema(
        Field("name", Str()),
        Field("phase", Code(ContactPhase, "contact phase")),
        Field("normal_force", F64),
        Field("position", F64s(limit=3)),
        Field("orientation", F64s(limit=4)),
        Field("holder", Str(MAX_NAME)),
        label="{name}: ",
    )


@wire_message(Kind.STATUS)
@dataclass
class Status:
    """The robot service's state, at ~20 Hz.

    ``state``: "initializing", "running", "holding" (a fault: the last feasible reference is
    held) or "frozen" (no live operator command for any effector: targets held where the robot
    is). ``lease_holder``: the lease holders' names, for display (who holds which effector:
    ``effectors[].holder``).
    ``rejections``: ``(reason, count)`` of the commands refused since the previous status.
    ``ratios``: the most saturated constraints ``(name, value in [0, 1])``.
    ``applied``: ``(sender, seq, tick)`` of every operator message the loop acted on since the
    previous status (effector, contact and base wrench commands; the newest ``MAX_APPLIED``):
    the tick whose reference first reflects it, the ``ticks`` count of that tick. What a
    recorded session needs to be replayed at the robot's timing, not the operator's.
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
    applied: list[tuple[str, int, int]] = field(default_factory=list)

    SCHEMA = Schema(
        Field("state", Str()),
        Field("lease_holder", Str()),
        Field("ticks", U64),
        Field("overruns", U64),
        Field("period_p99_us", F64),
        Field("step_time_us", F64),
        Field("solve_time_us", F64),
        Field("base_residual", F64),
        Field("max_torque_ratio", F64),
        Field("effectors", List(EffectorStatus.SCHEMA, 64)),
        Field("ratios", List(Tuple(Str(), F64), 256)),
        Field("active", List(Str(), 1024)),
        Field("faults", List(Str(), 1024)),
        Field("rejections", List(Tuple(Str(), U32), 256)),
        Field("events", List(Str(), 1024)),
        Field("applied", List(Tuple(Str(MAX_NAME), U64, U64), MAX_APPLIED)),
    )

    def effector(self, name: str) -> EffectorStatus:
        return _named(self.effectors, name)


@wire_message(Kind.JOINT_STATE)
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

    SCHEMA = Schema(
        Field("positions", F64s(), finite=True),
        Field("velocities", F64s(), finite=True),
        Field("torques", F64s(), finite=True),
        Field("base_pose", F64s(limit=7), finite=True),
        label="joint state ",
        rules=(
            Rule(lambda m: len(m.velocities) in (0, len(m.positions)) and len(m.torques) in (0, len(m.positions)),
                 "joint state arrays differ in size"),
            Rule(lambda m: len(m.base_pose) in (0, 7), "base pose must have 7 values or none"),
        ),
    )


@wire_message(Kind.WRENCH)
@dataclass
class Wrench:
    """A measured external wrench ``[fx, fy, fz, τx, τy, τz]`` (N, Nm) at an effector, applied
    by the environment (or a person) on the robot."""

    header: Header
    frame: WrenchFrame
    wrench: np.ndarray

    SCHEMA = Schema(
        Field("frame", Code(WrenchFrame, "wrench frame")),
        Field("wrench", F64s(6), finite=True, error="a wrench is 6 finite values"),
        rules=(Rule(lambda m: max(map(abs, np.asarray(m.wrench, dtype=float).tolist())) <= MAX_WRENCH,
                    f"a wrench component above {MAX_WRENCH:.0e} N or Nm is absurd"),),
    )


@wire_message(Kind.CONTROL_REQUEST)
@dataclass
class ControlRequest:
    """Acquire or release the lease of ``effectors`` (empty: all of them). ``supervisor``: an
    acquire that takes the effectors from whoever holds them, authorised by ``supervisor_key``
    (the robot's, from its key file; see docs/protocol.md, *The lease*)."""

    header: Header
    action: ControlAction
    effectors: list[str] = field(default_factory=list)
    supervisor: bool = False
    supervisor_key: str = ""

    SCHEMA = Schema(
        Field("action", Code(ControlAction, "control action")),
        Field("effectors", List(Str(MAX_NAME), 64)),
        Field("supervisor", BOOL),
        Field("supervisor_key", Str(MAX_NAME)),
        rules=(Rule(lambda m: len(set(m.effectors)) == len(m.effectors), "an effector appears twice in one request"),),
    )


@wire_message(Kind.CONTROL_REPLY)
@dataclass
class ControlReply:
    """``granted``: the requester holds the effectors it asked for (acquire) or no longer does
    (release). ``lease``: on a granted acquire, the token every command of the holder must carry
    in its header (0 otherwise). ``holder``: the lease holders now, for display ("" for nobody).
    ``effectors``: the effectors the requester holds after the request."""

    header: Header
    granted: bool
    holder: str
    reason: str
    lease: int = 0
    effectors: list[str] = field(default_factory=list)

    SCHEMA = Schema(
        Field("granted", BOOL),
        Field("holder", Str()),
        Field("reason", Str()),
        Field("lease", U64),
        Field("effectors", List(Str(MAX_NAME), 64)),
    )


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
