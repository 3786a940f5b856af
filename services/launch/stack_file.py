"""Stack files: one TOML file describes the ``seiko`` processes of a run on this machine.

Like a launch file: which robot, which adapter, which operator input, which dashboard, on which
loopback port. ``seiko up STACK.toml`` starts them (``seiko.services.launch.up``). Every path in
the file is relative to the file; a preset or a scenario may also be a shipped one, by name.
Shipped stacks (``seiko up demo``) live beside this module, in ``stacks/``::

    [robot]
    preset = "talos"            # a shipped preset, or a preset file
    id = "robot"                # key prefix seiko/<id>/ (default: robot)
    rate = 500                  # control rate, Hz (default: 500)

    [network]                   # optional
    port = "free"               # the robot service listens on tcp/127.0.0.1:<port>, the others
                                # connect to it; "free" (the default): any free port

    [adapter]
    kind = "sim"                # sim | can
    backend = "mujoco"          # sim: mujoco (physics) | kinematic (ideal tracking); required
    rate = 500                  # adapter loop, Hz (default: seiko adapter's)
    # can: map = "joint_map.toml", interface, channel_prefix, driver_rate, reply_timeout, and
    # emulator = true to run the CAN motor emulator behind a CAN-over-Zenoh gateway

    [operator]
    input = "scenario:talos_reach_contact_lift"   # scenario:FILE | keyboard | gamepad | none
    name = "demo-operator"      # lease identity (default: operator)
    rate = 100                  # command rate, Hz (default: 100)

    [monitor]                   # optional: no table, no dashboard
    save = "demo.rrd"           # record the dashboard to this file
    serve = true                # serve the web viewer on 127.0.0.1 (URL printed)

With a scenario operator the stack ends when the script does; the MuJoCo backend then also
builds the scenario's props (walls, tables) and the monitor draws them. Only 127.0.0.1: a stack
is one machine; across machines, start each process on its own (docs/deploy.md).

Any mistake (an unknown table or key, a bad value, a missing file) is a ``StackFileError`` whose
message names the file and the key: ``demo.toml: adapter.backend: expected one of ...``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NoReturn

from seiko.adapters.can.joint_map import JointMapError, load_joint_map
from seiko.preset import available_presets
from seiko.protocol import Keys
from seiko.scenario import Scenario, ScenarioError, load_scenario, scenario_path
from seiko.shipped import path_or_shipped, shipped_names

BACKENDS = ("mujoco", "kinematic")
INPUTS = ("scenario:FILE", "keyboard", "gamepad", "none")


class StackFileError(ValueError):
    """A stack file that cannot be run; the message is ``FILE: what`` (one line)."""


@dataclass(frozen=True)
class RobotSection:
    """``[robot]``: the robot service. ``preset``: a shipped preset's name or a file's path."""

    preset: str
    id: str = "robot"
    rate: float = 500.0


@dataclass(frozen=True)
class SimAdapterSection:
    """``[adapter]`` with ``kind = "sim"``: a simulated robot. ``rate``: None is ``seiko adapter``'s."""

    backend: str
    rate: float | None = None


@dataclass(frozen=True)
class CanAdapterSection:
    """``[adapter]`` with ``kind = "can"``: CAN joint drives through a joint map; with
    ``emulator`` the CAN motor emulator answers instead of drives, over a CAN-over-Zenoh gateway."""

    map: Path
    interface: str | None = None
    channel_prefix: str = ""
    emulator: bool = False
    rate: float | None = None
    driver_rate: float | None = None
    reply_timeout: float | None = None


@dataclass(frozen=True)
class OperatorSection:
    """``[operator]``: ``input`` is "scenario" (``scenario`` the script, played to its end),
    "keyboard", "gamepad" or "none" (no operator: connect one yourself)."""

    input: str
    name: str = "operator"
    rate: float = 100.0
    scenario_path: Path | None = None
    scenario: Scenario | None = None


@dataclass(frozen=True)
class MonitorSection:
    """``[monitor]``: the dashboard's sinks; neither is no monitor."""

    save: Path | None = None
    serve: bool = False

    @property
    def enabled(self) -> bool:
        return self.save is not None or self.serve


@dataclass(frozen=True)
class Stack:
    """A parsed stack file. ``port``: the robot service's on 127.0.0.1, None for a free one."""

    source: Path
    robot: RobotSection
    adapter: SimAdapterSection | CanAdapterSection
    operator: OperatorSection
    monitor: MonitorSection = MonitorSection()
    port: int | None = None


def available_stacks() -> list[str]:
    """Names of the stack files shipped with the package."""
    return shipped_names("seiko.services.launch", "stacks")


def stack_path(name_or_path: str | Path) -> Path:
    """A stack file by path, or a shipped stack by name (``demo``)."""
    path = path_or_shipped(name_or_path, "seiko.services.launch", "stacks")
    if path is None:
        raise StackFileError(f"{name_or_path}: no such stack file or shipped stack (shipped: {', '.join(available_stacks())})")
    return path


def load_stack(name_or_path: str | Path) -> Stack:
    """Read and validate a stack file, or a shipped stack by name."""
    path = stack_path(name_or_path)
    try:
        text = path.read_text()
    except OSError as error:
        raise StackFileError(f"{path}: {error.strerror.lower() if error.strerror else error}") from None
    return parse_stack(text, path)


def parse_stack(text: str, source: Path) -> Stack:
    """Parse and validate a stack file's text; ``source`` is its path (relative paths start there)."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise StackFileError(f"{source}: {error}") from None
    base = source.parent
    top = _Table(data, "", source)
    top.only("robot", "network", "adapter", "operator", "monitor")
    robot = _robot(top.table("robot", required=True), base)
    network = top.table("network")
    if network:
        network.only("port")
    port = network.port("port") if network else None
    adapter = _adapter(top.table("adapter", required=True), base)
    operator = _operator(top.table("operator", required=True), base, robot)
    monitor = _monitor(top.table("monitor"), base)
    return Stack(source, robot, adapter, operator, monitor, port)


def _robot(table: _Table, base: Path) -> RobotSection:
    table.only("preset", "id", "rate")
    preset = table.string("preset", required=True)
    if preset not in available_presets():
        path = base / preset
        if not path.is_file():
            table.fail("preset", f"no shipped preset or preset file {preset!r} (shipped: {', '.join(available_presets())})")
        preset = str(path)
    robot_id = table.string("id", "robot")
    try:
        Keys(robot_id)
    except ValueError as error:
        table.fail("id", str(error))
    return RobotSection(preset, robot_id, table.number("rate", 500.0))


def _adapter(table: _Table, base: Path) -> SimAdapterSection | CanAdapterSection:
    kind = table.choice("kind", ("sim", "can"), required=True)
    if kind == "sim":
        table.only("kind", "backend", "rate")
        return SimAdapterSection(table.choice("backend", BACKENDS, required=True), table.number("rate", None))
    table.only("kind", "map", "interface", "channel_prefix", "emulator", "rate", "driver_rate", "reply_timeout")
    map_path = base / table.string("map", required=True)
    try:
        load_joint_map(map_path)
    except JointMapError as error:
        table.fail("map", str(error))
    emulator = table.boolean("emulator", False)
    interface = table.string("interface", None)
    if emulator and interface not in (None, "zenoh"):
        table.fail("interface", f"the emulator is reached over CAN-over-Zenoh: interface must be \"zenoh\", not {interface!r}")
    return CanAdapterSection(
        map_path, "zenoh" if emulator else interface, table.string("channel_prefix", ""), emulator,
        table.number("rate", None), table.number("driver_rate", None), table.number("reply_timeout", None),
    )


def _operator(table: _Table, base: Path, robot: RobotSection) -> OperatorSection:
    table.only("input", "name", "rate")
    given = table.string("input", required=True)
    name = table.string("name", "operator")
    if not name or any(c in name for c in "/*$?# "):
        table.fail("name", f"{name!r} is not a valid identity (no '/', '*', '$', '?', '#' or space)")
    rate = table.number("rate", 100.0)
    if given.startswith("scenario:"):
        path, scenario = _scenario(table, given.split(":", 1)[1], base)
        if robot.preset in available_presets() and scenario.robot != robot.preset:
            table.fail("input", f"the scenario is for {scenario.robot!r}, the robot is {robot.preset!r}")
        return OperatorSection("scenario", name, rate, path, scenario)
    if given not in ("keyboard", "gamepad", "none"):
        table.fail("input", f"expected one of {', '.join(INPUTS)}, got {given!r}")
    return OperatorSection(given, name, rate)


def _scenario(table: _Table, given: str, base: Path) -> tuple[Path, Scenario]:
    """A scenario file relative to the stack file, or a shipped scenario by name."""
    local = base / given
    named = not Path(given).suffix and Path(given).parent == Path(".") and not local.exists()
    try:
        path = scenario_path(given) if named else local
        return path, load_scenario(path)
    except OSError as error:  # a shipped name's error says which exist; a file's, what is wrong
        table.fail("input", f"{local}: {error.strerror.lower()}" if error.strerror else str(error))
    except ScenarioError as error:
        table.fail("input", str(error))


def _monitor(table: _Table | None, base: Path) -> MonitorSection:
    if table is None:
        return MonitorSection()
    table.only("save", "serve")
    save = table.string("save", None)
    return MonitorSection(base / save if save is not None else None, table.boolean("serve", False))



class _Table:
    """One TOML table, read key by key, each value checked as it is read."""

    def __init__(self, data: dict[str, Any], name: str, source: Path) -> None:
        self.data, self.name, self.source = data, name, source

    def only(self, *allowed: str) -> None:
        """Reject any other key first: a misspelt key would otherwise read as a missing one."""
        unknown = sorted(set(self.data) - set(allowed))
        if unknown:
            self.fail(unknown[0], f"unknown {'key' if self.name else 'table'} (allowed: {', '.join(allowed)})")

    def fail(self, key: str, what: str) -> NoReturn:
        where = f"{self.name}.{key}" if self.name else key
        raise StackFileError(f"{self.source}: {where}: {what}")

    def _get(self, key: str, default: Any, required: bool) -> Any:
        if key not in self.data:
            if required:
                self.fail(key, "missing" if self.name else "missing table")
            return default
        return self.data[key]

    def table(self, key: str, required: bool = False) -> _Table | None:
        value = self._get(key, None, required)
        if value is None:
            return None
        if not isinstance(value, dict):
            self.fail(key, f"expected a table [{key}], got {value!r}")
        return _Table(value, key, self.source)

    def string(self, key: str, default: str | None = None, required: bool = False) -> str | None:
        value = self._get(key, default, required)
        if value is not None and not isinstance(value, str):
            self.fail(key, f"expected a string, got {value!r}")
        return value

    def choice(self, key: str, choices: tuple[str, ...], default: str | None = None, required: bool = False) -> str:
        value = self.string(key, default, required)
        if value not in choices:
            self.fail(key, f"expected one of {', '.join(choices)}, got {value!r}")
        return value

    def number(self, key: str, default: float | None) -> float | None:
        value = self._get(key, default, False)
        if value is not None and (isinstance(value, bool) or not isinstance(value, int | float)
                                  or not 0 < value < math.inf):
            self.fail(key, f"expected a positive number, got {value!r}")
        return None if value is None else float(value)

    def boolean(self, key: str, default: bool) -> bool:
        value = self._get(key, default, False)
        if not isinstance(value, bool):
            self.fail(key, f"expected true or false, got {value!r}")
        return value

    def port(self, key: str) -> int | None:
        """A TCP port, or "free" (the default): None."""
        value = self._get(key, "free", False)
        if value == "free":
            return None
        if isinstance(value, bool) or not isinstance(value, int) or not 1 <= value <= 65535:
            self.fail(key, f"expected a port (1-65535) or \"free\", got {value!r}")
        return value
