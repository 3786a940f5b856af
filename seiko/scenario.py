"""Scenarios: a robot preset and a timed list of operator events, as TOML.

::

    robot = "talos"            # preset name (or a path to a preset file)
    dt = 0.002                 # s
    duration = 12.0            # s

    [[events]]
    t = 0.5                    # s
    effector = "left_hand"
    offset = [0.3, 0.0, 0.2]   # m, world frame, from the effector pose when the event fires
    # or: position = [x, y, z] (world); optional orientation_wxyz = [w, x, y, z]

    [[events]]
    t = 4.0
    contact = "right_foot"
    action = "disable"         # enable | disable | push_on | push_off

Errors name the event, its line in the file and the field.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seiko.retargeter import ContactAction


class ScenarioError(ValueError):
    """A scenario is malformed; the message names the line and the field."""


@dataclass(frozen=True)
class PoseEvent:
    """Command an effector pose: ``position`` (world) or ``offset`` from its pose at ``t``."""

    t: float
    effector: str
    position: tuple[float, float, float] | None = None
    offset: tuple[float, float, float] | None = None
    orientation_wxyz: tuple[float, float, float, float] | None = None


@dataclass(frozen=True)
class ContactEvent:
    t: float
    contact: str
    action: ContactAction


Event = PoseEvent | ContactEvent


@dataclass(frozen=True)
class Scenario:
    robot: str
    dt: float
    duration: float
    events: tuple[Event, ...]
    source: Path | None = None

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


def load_scenario(path: str | Path) -> Scenario:
    path = Path(path)
    return parse_scenario(path.read_text(), source=path)


def parse_scenario(text: str, source: Path | None = None, effectors: list[str] | None = None) -> Scenario:
    """Parse and validate a scenario; ``effectors``, when given, are the allowed names."""
    where = str(source) if source else "<scenario>"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{where}: {error}") from None
    lines = [i + 1 for i, line in enumerate(text.splitlines()) if re.match(r"\s*\[\[\s*events\s*\]\]", line)]
    unknown = sorted(set(data) - {"robot", "dt", "duration", "events"})
    if unknown:
        raise ScenarioError(f"{where}: unknown field {unknown[0]!r} (allowed: robot, dt, duration, events)")
    robot = data.get("robot")
    if not isinstance(robot, str) or not robot:
        raise ScenarioError(f"{where}: field 'robot' must be a preset name")
    dt = _positive(data.get("dt", 0.002), f"{where}: field 'dt'")
    duration = _positive(data.get("duration"), f"{where}: field 'duration'")
    raw_events = data.get("events", [])
    if not isinstance(raw_events, list):
        raise ScenarioError(f"{where}: 'events' must be an array of tables ([[events]])")
    events: list[Event] = []
    for index, entry in enumerate(raw_events):
        line = f" (line {lines[index]})" if index < len(lines) else ""
        events.append(_event(entry, f"{where}: events[{index}]{line}", effectors))
    events.sort(key=lambda e: e.t)
    return Scenario(robot, dt, duration, tuple(events), source)


def _event(entry: dict, where: str, effectors: list[str] | None) -> Event:
    if not isinstance(entry, dict):
        raise ScenarioError(f"{where}: an event must be a table")
    t = entry.get("t")
    if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t) or t < 0:
        raise ScenarioError(f"{where}: field 't' must be a time >= 0 in seconds")
    if "effector" in entry:
        allowed = {"t", "effector", "position", "offset", "orientation_wxyz"}
        _no_unknown(entry, allowed, where)
        name = _name(entry["effector"], "effector", where, effectors)
        position = _vector(entry, "position", 3, where)
        offset = _vector(entry, "offset", 3, where)
        orientation = _vector(entry, "orientation_wxyz", 4, where)
        if (position is None) == (offset is None):
            raise ScenarioError(f"{where}: give exactly one of 'position' or 'offset'")
        if orientation is not None and not 0.5 < np.linalg.norm(orientation) < 1.5:
            raise ScenarioError(f"{where}: field 'orientation_wxyz' must be a unit quaternion")
        return PoseEvent(float(t), name, position, offset, orientation)
    if "contact" in entry:
        _no_unknown(entry, {"t", "contact", "action"}, where)
        name = _name(entry["contact"], "contact", where, effectors)
        try:
            action = ContactAction(entry.get("action"))
        except ValueError:
            choices = " | ".join(a.value for a in ContactAction)
            raise ScenarioError(f"{where}: field 'action' must be one of {choices}, got {entry.get('action')!r}") from None
        return ContactEvent(float(t), name, action)
    raise ScenarioError(f"{where}: an event needs an 'effector' (pose) or a 'contact' (action) field")


def _no_unknown(entry: dict, allowed: set[str], where: str) -> None:
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise ScenarioError(f"{where}: unknown field {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def _name(value, field: str, where: str, effectors: list[str] | None) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"{where}: field {field!r} must be an effector name")
    if effectors is not None and value not in effectors:
        raise ScenarioError(f"{where}: field {field!r}: unknown effector {value!r}; the robot has {effectors}")
    return value


def _vector(entry: dict, field: str, size: int, where: str) -> tuple[float, ...] | None:
    if field not in entry:
        return None
    value = entry[field]
    if (
        not isinstance(value, list)
        or len(value) != size
        or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x) for x in value)
    ):
        raise ScenarioError(f"{where}: field {field!r} must be {size} finite numbers, got {value!r}")
    return tuple(float(x) for x in value)


def _positive(value, where: str) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{where} must be a positive number of seconds, got {value!r}")
    return float(value)
