"""Scenarios: a robot preset and a timed list of operator events, as TOML.

::

    robot = "talos"            # preset name, or a preset file (relative to this file)
    dt = 0.002                 # s
    duration = 12.0            # s
    # optional [[props]]: boxes to make contacts on (seiko.environment)

    [[events]]
    t = 0.5                    # s
    effector = "left_hand"
    offset = [0.3, 0.0, 0.2]   # m, world frame, from the effector pose when the event fires
    # or: position = [x, y, z] (world); optional orientation_wxyz = [w, x, y, z]

    [[events]]
    t = 4.0
    contact = "right_foot"
    action = "disable"         # enable | disable | push_on | push_off

    [[events]]
    t = 6.0
    effector = "right_hand"
    wrench = [20.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # N, Nm, world: a push, for `duration` s
    duration = 3.0

    [[events]]
    t = 8.0
    base_wrench = [0.0, 0.0, -50.0, 0.0, 0.0, 0.0]   # N, Nm, world: a known load on the base

Errors name the event, its line in the file and the field.
"""

from __future__ import annotations

import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from seiko.contact import ContactAction
from seiko.environment import Prop, PropError, finite_numbers, parse_props
from seiko.shipped import path_or_shipped, shipped_names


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
class WrenchEvent:
    """An external wrench ``[fx, fy, fz, τx, τy, τz]`` (N, Nm, world) on an effector, applied on
    the robot from ``t`` for ``duration`` s: a person pushing it (the admittance input)."""

    t: float
    effector: str
    wrench: tuple[float, float, float, float, float, float]
    duration: float


@dataclass(frozen=True)
class BaseWrenchEvent:
    """The known external wrench on the base from ``t`` on (a payload picked up, a tether):
    ``[fx, fy, fz, τx, τy, τz]`` (N, Nm, world axes, torque about the base origin); zeros clear it."""

    t: float
    wrench: tuple[float, float, float, float, float, float]


@dataclass(frozen=True)
class ContactEvent:
    t: float
    contact: str
    action: ContactAction


Event = PoseEvent | ContactEvent | WrenchEvent | BaseWrenchEvent


@dataclass(frozen=True)
class Scenario:
    robot: str
    dt: float
    duration: float
    events: tuple[Event, ...]
    props: tuple[Prop, ...] = ()
    source: Path | None = None

    @property
    def steps(self) -> int:
        return int(round(self.duration / self.dt))


def available_scenarios() -> list[str]:
    """Names of the scenarios shipped with the package."""
    return shipped_names("seiko", "scenarios")


def scenario_path(name_or_path: str | Path) -> Path:
    """A scenario file by path, or a shipped scenario by name (``go2_step``)."""
    path = path_or_shipped(name_or_path, "seiko", "scenarios")
    if path is None:
        raise FileNotFoundError(f"no scenario file or shipped scenario {str(name_or_path)!r}; shipped: {available_scenarios()}")
    return path


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load a scenario file, or a shipped scenario by name."""
    path = scenario_path(name_or_path)
    return parse_scenario(path.read_text(), source=path)


def parse_scenario(text: str, source: Path | None = None, effectors: list[str] | None = None) -> Scenario:
    """Parse and validate a scenario; ``effectors``, when given, are the allowed names."""
    where = str(source) if source else "<scenario>"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise ScenarioError(f"{where}: {error}") from None
    text_lines = text.splitlines()
    headers = [i for i, line in enumerate(text_lines) if re.match(r"\s*\[\[\s*events\s*\]\]", line)]
    unknown = sorted(set(data) - {"robot", "dt", "duration", "events", "props"})
    if unknown:
        raise ScenarioError(f"{where}: unknown field {unknown[0]!r} (allowed: robot, dt, duration, events, props)")
    try:
        props = parse_props(data.get("props"), where)
    except PropError as error:
        raise ScenarioError(str(error)) from None
    robot = data.get("robot")
    if not isinstance(robot, str) or not robot:
        raise ScenarioError(f"{where}: field 'robot' must be a preset name")
    robot = _preset_reference(robot, source)
    dt = _positive(data.get("dt", 0.002), f"{where}: field 'dt'")
    duration = _positive(data.get("duration"), f"{where}: field 'duration'")
    raw_events = data.get("events", [])
    if not isinstance(raw_events, list):
        raise ScenarioError(f"{where}: 'events' must be an array of tables ([[events]])")
    events: list[Event] = []
    for index, entry in enumerate(raw_events):
        block = (headers[index], headers[index + 1] if index + 1 < len(headers) else len(text_lines)) if index < len(headers) else None
        events.append(_event(entry, _Locator(where, index, text_lines, block), effectors))
    events.sort(key=lambda e: e.t)
    return Scenario(robot, dt, duration, tuple(events), props, source)


def _preset_reference(robot: str, source: Path | None) -> str:
    """A shipped preset's name as it is; a preset file (``.toml``, or a path with a folder) made
    absolute against the scenario's folder, so that the scenario runs from any directory — and
    the processes it is handed to (``seiko demo``) find the same file."""
    path = Path(robot).expanduser()
    if path.suffix != ".toml" and path.parent == Path("."):
        return robot
    if not path.is_absolute() and source is not None:
        path = (source.resolve().parent / path).resolve()
    return str(path)


class _Locator:
    """Names an event and, for a field, the line it is on: ``events[2] (line 14)``."""

    def __init__(self, where: str, index: int, lines: list[str], block: tuple[int, int] | None) -> None:
        self.where, self.index, self.lines, self.block = where, index, lines, block

    def __call__(self, field: str | None = None) -> str:
        line = None
        if self.block is not None:
            start, stop = self.block
            line = start + 1
            if field is not None:
                for i in range(start, stop):
                    if re.match(rf"\s*{re.escape(field)}\s*=", self.lines[i]):
                        line = i + 1
                        break
        at = f" (line {line})" if line else ""
        return f"{self.where}: events[{self.index}]{at}"


def _event(entry: dict, locate: _Locator, effectors: list[str] | None) -> Event:
    where = locate()
    if not isinstance(entry, dict):
        raise ScenarioError(f"{where}: an event must be a table")
    t = entry.get("t")
    if not isinstance(t, (int, float)) or isinstance(t, bool) or not math.isfinite(t) or t < 0:
        raise ScenarioError(f"{locate('t')}: field 't' must be a time >= 0 in seconds")
    if "base_wrench" in entry:
        _no_unknown(entry, {"t", "base_wrench"}, locate)
        return BaseWrenchEvent(float(t), _vector(entry, "base_wrench", 6, locate))
    if "effector" in entry and "wrench" in entry:
        _no_unknown(entry, {"t", "effector", "wrench", "duration"}, locate)
        name = _name(entry["effector"], "effector", locate, effectors)
        wrench = _vector(entry, "wrench", 6, locate)
        duration = entry.get("duration")
        if not isinstance(duration, (int, float)) or isinstance(duration, bool) or not math.isfinite(duration) or duration <= 0:
            raise ScenarioError(f"{locate('duration')}: field 'duration' must be a positive number of seconds")
        return WrenchEvent(float(t), name, wrench, float(duration))
    if "effector" in entry:
        allowed = {"t", "effector", "position", "offset", "orientation_wxyz"}
        _no_unknown(entry, allowed, locate)
        name = _name(entry["effector"], "effector", locate, effectors)
        position = _vector(entry, "position", 3, locate)
        offset = _vector(entry, "offset", 3, locate)
        orientation = _vector(entry, "orientation_wxyz", 4, locate)
        if (position is None) == (offset is None):
            raise ScenarioError(f"{where}: give exactly one of 'position' or 'offset'")
        if orientation is not None and not 0.5 < np.linalg.norm(orientation) < 1.5:
            raise ScenarioError(f"{locate('orientation_wxyz')}: field 'orientation_wxyz' must be a unit quaternion")
        return PoseEvent(float(t), name, position, offset, orientation)
    if "contact" in entry:
        _no_unknown(entry, {"t", "contact", "action"}, locate)
        name = _name(entry["contact"], "contact", locate, effectors)
        try:
            action = ContactAction(entry.get("action"))
        except ValueError:
            choices = " | ".join(a.value for a in ContactAction)
            raise ScenarioError(f"{locate('action')}: field 'action' must be one of {choices}, got {entry.get('action')!r}") from None
        return ContactEvent(float(t), name, action)
    raise ScenarioError(f"{where}: an event needs an 'effector' (pose, push), a 'contact' (action) or a 'base_wrench' field")


def _no_unknown(entry: dict, allowed: set[str], locate: _Locator) -> None:
    unknown = sorted(set(entry) - allowed)
    if unknown:
        raise ScenarioError(f"{locate(unknown[0])}: unknown field {unknown[0]!r} (allowed: {', '.join(sorted(allowed))})")


def _name(value, field: str, locate: _Locator, effectors: list[str] | None) -> str:
    if not isinstance(value, str):
        raise ScenarioError(f"{locate(field)}: field {field!r} must be an effector name")
    if effectors is not None and value not in effectors:
        raise ScenarioError(f"{locate(field)}: field {field!r}: unknown effector {value!r}; the robot has {effectors}")
    return value


def _vector(entry: dict, field: str, size: int, locate: _Locator) -> tuple[float, ...] | None:
    if field not in entry:
        return None
    numbers = finite_numbers(entry[field], size)
    if numbers is None:
        raise ScenarioError(f"{locate(field)}: field {field!r} must be {size} finite numbers, got {entry[field]!r}")
    return numbers


def _positive(value, where: str) -> float:
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value) or value <= 0:
        raise ScenarioError(f"{where} must be a positive number of seconds, got {value!r}")
    return float(value)
