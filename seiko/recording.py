"""Recorded operator sessions: the command stream an operator sent, as JSON lines.

``seiko operator ... --record FILE.jsonl`` writes one; ``seiko retarget FILE.jsonl`` replays it
offline (``seiko.replay``) and ``seiko operator --input replay:FILE.jsonl`` over Zenoh. The
format, one JSON object per line::

    {"format": "seiko-session", "version": 2, "robot_id": "robot", "preset": "talos",
     "rate_hz": 500.0, "operator": "alice", "input": "keyboard", "clock": "wall",
     "started": 1767000000.25, "robot_ticks": 5120}
    {"t": 0.01, "seq": 7, "effectors": [{"name": "left_hand", "mode": "absolute",
                                         "position": [0.3, 0.2, 1.0], "orientation": [0.0, 0.0, 0.0, 1.0]}]}
    {"t": 0.05, "applied": [[7, 5126]]}
    {"t": 1.52, "seq": 160, "contact": "left_hand", "action": "enable"}
    {"t": 2.00, "seq": 210, "base_wrench": [0.0, 0.0, -50.0, 0.0, 0.0, 0.0], "frame": "world"}
    {"t": 3.10, "push": "right_hand", "wrench": [20.0, 0.0, 0.0, 0.0, 0.0, 0.0]}

- The first line is the header: the robot (id, preset name, control rate — what a replay runs
  at), the operator's identity and input, the ``clock`` its times are on (``robot``: the
  robot's ticks over its rate, the scenario input's default; ``wall``: the operator's monotonic
  clock), ``started`` (UNIX time of t = 0) and ``robot_ticks`` (the robot's tick count at
  t = 0 — exact on the robot's clock, to a status period on the wall's — when known: it lines
  a recording up with the robot's references, whose ``seq`` counts its ticks).
- Every other line is one message the operator sent while it held the lease, ``t`` seconds
  after the start, in sending order (``t`` never decreases). Its other key says what it was:
  ``effectors`` (``cmd/effectors``: each entry the wire's ``EffectorCommand``; ``mode`` is
  ``none | absolute | relative``; ``clutch``, ``linear_velocity``, ``angular_velocity`` and
  ``normal_force_rate`` may be left out when false or zero), ``contact`` with ``action``
  (``enable | disable | push_on | push_off``), ``base_wrench`` with ``frame``
  (``world | base``) or ``push`` with ``wrench`` (``sim/push/<effector>``, world). ``seq`` is
  the message's wire sequence number (pushes, which the robot service never sees, have none).
- ``applied`` lines say when the robot acted on those messages: ``[seq, tick]`` pairs from its
  status (``Status.applied``), the tick whose reference first reflected each (the robot's
  ``ticks`` count; ``robot_ticks`` is the same count at t = 0). A replay applies a message at
  its tick where one is known — at the robot's timing, so that it reproduces the references
  while the robot moves, not only once it rests — and at ``t`` where none is (a status lost on
  the way, a version 1 file).

Why JSON lines rather than the wire bytes: the wire header's lease token, sequence number and
send stamp are void on a replay anyway (a replay gets its own lease and stamps); a line a
person can read, grep, cut and edit, and any language parse without zenoh-ext; a crash loses
at most the line being written; and Python writes a float as the shortest text that reads back
to the same float, so the replay gets the operator's numbers bit for bit.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seiko.contact import ContactAction
from seiko.protocol import EffectorCommand, PoseMode, WrenchFrame

FORMAT = "seiko-session"
VERSION = 2
READS = (1, 2)  # version 1: no seq, no applied lines
CLOCKS = ("robot", "wall")
_FRAMES = {"world": WrenchFrame.WORLD, "base": WrenchFrame.LOCAL}


class RecordingError(ValueError):
    """A recording is malformed; the message names the file, the line and the field."""


@dataclass(frozen=True)
class SessionHeader:
    """Who recorded what, on which clock (the first line)."""

    robot_id: str
    preset: str
    rate_hz: float
    operator: str
    input: str
    clock: str  # "robot" | "wall"
    started: float  # UNIX time of t = 0
    robot_ticks: int | None = None  # the robot's ticks at t = 0, when known


@dataclass(frozen=True)
class EffectorsMessage:
    """``cmd/effectors``: the effector commands of one period."""

    t: float
    commands: tuple[EffectorCommand, ...]
    seq: int | None = None  # the wire message's
    tick: int | None = None  # the robot tick that applied it, when known (``applied``)


@dataclass(frozen=True)
class ContactMessage:
    """``cmd/contacts``: make or break a contact, push mode on or off."""

    t: float
    effector: str
    action: ContactAction
    seq: int | None = None
    tick: int | None = None


@dataclass(frozen=True)
class BaseWrenchMessage:
    """``cmd/base_wrench``: the known external wrench on the base ``[f; τ]``."""

    t: float
    wrench: tuple[float, ...]
    frame: WrenchFrame = WrenchFrame.WORLD
    seq: int | None = None
    tick: int | None = None


@dataclass(frozen=True)
class PushMessage:
    """``sim/push/<effector>``: a push on a simulated robot (world ``[f; τ]``), acting while
    it keeps arriving."""

    t: float
    effector: str
    wrench: tuple[float, ...]


Message = EffectorsMessage | ContactMessage | BaseWrenchMessage | PushMessage


@dataclass(frozen=True)
class Recording:
    header: SessionHeader
    messages: tuple[Message, ...]
    source: Path | None = None

    @property
    def duration(self) -> float:
        """The time of the last message (0 for an empty recording)."""
        return self.messages[-1].t if self.messages else 0.0


# --- writing -------------------------------------------------------------------------------------


def header_line(header: SessionHeader) -> str:
    fields = {"format": FORMAT, "version": VERSION, **header.__dict__}
    return json.dumps(fields)


def _vector(values) -> list[float]:
    return [float(x) for x in values]


def _command(command: EffectorCommand) -> dict:
    entry = {
        "name": command.name,
        "mode": PoseMode(command.mode).name.lower(),
        "position": _vector(command.position),
        "orientation": _vector(command.orientation),
    }
    # Rates and the clutch are left out when unused: most lines are pose targets.
    if command.clutch:
        entry["clutch"] = True
    if np.any(command.linear_velocity):
        entry["linear_velocity"] = _vector(command.linear_velocity)
    if np.any(command.angular_velocity):
        entry["angular_velocity"] = _vector(command.angular_velocity)
    if command.normal_force_rate:
        entry["normal_force_rate"] = float(command.normal_force_rate)
    return entry


def message_line(message: Message) -> str:
    """One message as its line (no newline)."""
    if isinstance(message, EffectorsMessage):
        body = {"effectors": [_command(c) for c in message.commands]}
    elif isinstance(message, ContactMessage):
        body = {"contact": message.effector, "action": message.action.value}
    elif isinstance(message, BaseWrenchMessage):
        frame = next(name for name, code in _FRAMES.items() if code is message.frame)
        body = {"base_wrench": _vector(message.wrench), "frame": frame}
    else:
        body = {"push": message.effector, "wrench": _vector(message.wrench)}
    seq = {"seq": message.seq} if getattr(message, "seq", None) is not None else {}
    return json.dumps({"t": float(message.t), **seq, **body})


def applied_line(t: float, entries: list[tuple[int, int]]) -> str:
    """The robot's ``[seq, tick]`` of messages it acted on, as a line (no newline)."""
    return json.dumps({"t": float(t), "applied": [[int(seq), int(tick)] for seq, tick in entries]})


# --- reading -------------------------------------------------------------------------------------


def load_recording(path: str | Path) -> Recording:
    path = Path(path)
    return parse_recording(path.read_text(), source=path)


def parse_recording(text: str, source: Path | None = None) -> Recording:
    """Parse and validate a recording; errors name the line and the field."""
    where = str(source) if source else "<recording>"
    lines = [(number, line) for number, line in enumerate(text.splitlines(), start=1) if line.strip()]
    if not lines:
        raise RecordingError(f"{where}: empty: no header line")
    header = _header(_object(lines[0][1], f"{where}:{lines[0][0]}"), f"{where}:{lines[0][0]}")
    messages: list[Message] = []
    ticks: dict[int, int] = {}
    last = 0.0
    for number, line in lines[1:]:
        at = f"{where}:{number}"
        data = _object(line, at)
        t = _time(data, at)
        if t < last:
            raise RecordingError(f"{at}: t = {t} goes back in time (after {last})")
        last = t
        if "applied" in data:
            ticks.update(_applied(data["applied"], at))
        else:
            messages.append(_message(data, t, at))
    return Recording(header, tuple(_with_tick(m, ticks) for m in messages), source)


def _with_tick(message: Message, ticks: dict[int, int]) -> Message:
    seq = getattr(message, "seq", None)
    return dataclasses.replace(message, tick=ticks[seq]) if seq in ticks else message


def _applied(value, at: str) -> list[tuple[int, int]]:
    if not isinstance(value, list) or not all(
        isinstance(pair, list) and len(pair) == 2 and all(_count(x) for x in pair) for pair in value
    ):
        raise RecordingError(f"{at}: field 'applied' must be a list of [seq, tick] pairs of counts")
    return [(pair[0], pair[1]) for pair in value]


def _count(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def _object(line: str, at: str) -> dict:
    try:
        value = json.loads(line)
    except json.JSONDecodeError as error:
        raise RecordingError(f"{at}: not JSON: {error.msg}") from None
    if not isinstance(value, dict):
        raise RecordingError(f"{at}: a line is a JSON object")
    return value


def _header(data: dict, at: str) -> SessionHeader:
    if data.get("format") != FORMAT:
        raise RecordingError(f"{at}: not a seiko session (the first line needs \"format\": \"{FORMAT}\")")
    if data.get("version") not in READS:
        raise RecordingError(f"{at}: session format version {data.get('version')!r}, this build reads "
                             f"{' and '.join(map(str, READS))}")
    for name in ("robot_id", "preset", "operator", "input"):
        if not isinstance(data.get(name), str):
            raise RecordingError(f"{at}: field {name!r} must be a string")
    if data.get("clock") not in CLOCKS:
        raise RecordingError(f"{at}: field 'clock' must be one of {', '.join(CLOCKS)}")
    rate = data.get("rate_hz")
    if not _number(rate) or rate <= 0:
        raise RecordingError(f"{at}: field 'rate_hz' must be a positive number")
    if not _number(data.get("started")):
        raise RecordingError(f"{at}: field 'started' must be a UNIX time")
    ticks = data.get("robot_ticks")
    if ticks is not None and not _count(ticks):
        raise RecordingError(f"{at}: field 'robot_ticks' must be a tick count or null")
    return SessionHeader(data["robot_id"], data["preset"], float(rate), data["operator"], data["input"],
                         data["clock"], float(data["started"]), ticks)


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _floats(data: dict, field: str, size: int, at: str, default=None) -> tuple[float, ...]:
    value = data.get(field, default)
    if not isinstance(value, (list, tuple)) or len(value) != size or not all(_number(x) for x in value):
        raise RecordingError(f"{at}: field {field!r} must be {size} finite numbers")
    return tuple(float(x) for x in value)


def _name(data: dict, field: str, at: str) -> str:
    value = data.get(field)
    if not isinstance(value, str) or not value:
        raise RecordingError(f"{at}: field {field!r} must be an effector name")
    return value


def _time(data: dict, at: str) -> float:
    t = data.get("t")
    if not _number(t) or t < 0:
        raise RecordingError(f"{at}: field 't' must be a time >= 0 in seconds")
    return float(t)


def _message(data: dict, t: float, at: str) -> Message:
    seq = data.get("seq")
    if seq is not None and not _count(seq):
        raise RecordingError(f"{at}: field 'seq' must be a sequence number")
    if "effectors" in data:
        entries = data["effectors"]
        if not isinstance(entries, list):
            raise RecordingError(f"{at}: field 'effectors' must be a list")
        return EffectorsMessage(t, tuple(_effector(entry, f"{at}: effectors[{i}]") for i, entry in enumerate(entries)), seq)
    if "contact" in data:
        try:
            action = ContactAction(data.get("action"))
        except ValueError:
            choices = " | ".join(a.value for a in ContactAction)
            raise RecordingError(f"{at}: field 'action' must be one of {choices}") from None
        return ContactMessage(t, _name(data, "contact", at), action, seq)
    if "base_wrench" in data:
        frame = data.get("frame", "world")
        if frame not in _FRAMES:
            raise RecordingError(f"{at}: field 'frame' must be world or base")
        return BaseWrenchMessage(t, _floats(data, "base_wrench", 6, at), _FRAMES[frame], seq)
    if "push" in data:
        return PushMessage(t, _name(data, "push", at), _floats(data, "wrench", 6, at))
    raise RecordingError(f"{at}: a message needs an 'effectors', 'contact', 'base_wrench', 'push' or 'applied' field")


def _effector(entry, at: str) -> EffectorCommand:
    if not isinstance(entry, dict):
        raise RecordingError(f"{at}: an effector command is an object")
    modes = {mode.name.lower(): mode for mode in PoseMode}
    if entry.get("mode") not in modes:
        raise RecordingError(f"{at}: field 'mode' must be one of {' | '.join(modes)}")
    clutch = entry.get("clutch", False)
    force_rate = entry.get("normal_force_rate", 0.0)
    if not isinstance(clutch, bool):
        raise RecordingError(f"{at}: field 'clutch' must be true or false")
    if not _number(force_rate):
        raise RecordingError(f"{at}: field 'normal_force_rate' must be a finite number")
    return EffectorCommand(
        _name(entry, "name", at),
        modes[entry["mode"]],
        clutch,
        np.array(_floats(entry, "position", 3, at)),
        np.array(_floats(entry, "orientation", 4, at)),
        np.array(_floats(entry, "linear_velocity", 3, at, (0.0, 0.0, 0.0))),
        np.array(_floats(entry, "angular_velocity", 3, at, (0.0, 0.0, 0.0))),
        float(force_rate),
    )
