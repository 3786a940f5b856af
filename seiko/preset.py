"""Robot presets: everything SEIKO needs to know about a robot, as TOML data.

A preset names the model (URDF/SRDF, base type, locked joints, extra frames, default posture),
the limit factors, the QP weights and the effectors. Effectors have robot-independent names
(``left_foot``, ``right_hand``, ``lf_foot``...) mapped to model frames, with their contact
model (``plane`` or ``point``), friction, sizes, force bounds and task weights.

Presets shipped with the package live in ``seiko/presets/<name>.toml``; ``load_preset`` also
accepts a path to a user file. Paths in a preset (URDF, SRDF, composed parts, package folders)
are relative to the preset file. Unknown keys are errors: a typo must never be silently ignored.
Every field, with its unit and default: ``docs/presets.md``.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any, Literal

from seiko.admittance import AdmittanceParams
from seiko.environment import Prop, PropError, parse_props
from seiko.robot import FrameSpec, JointLimitOverride, LimitSpec, ModelError, Robot, package_dirs, resolve_uri
from seiko.shipped import shipped_names
from seiko.urdf_composition import UrdfPart, compose_urdf

ContactKind = Literal["plane", "point"]

PRESET_DIR = "presets"


class PresetError(ValueError):
    """A preset file is malformed; the message names the file and the field."""


@dataclass(frozen=True)
class EffectorSpec:
    """One effector: a frame that can be tracked as a pose or used as a contact.

    Plane contacts carry a 6D wrench ``[f; tau]`` in the local frame (normal = local +z,
    centre of pressure measured from the frame origin). Point contacts carry a 3D force in a
    world-fixed contact frame whose z axis is the surface normal: ``normal`` (world) when
    given, else the frame's own z axis at the moment the contact is enabled.

    Friction: ``friction`` is the surface's Coulomb coefficient μ as known, ``friction_safety``
    (in (0, 1]) the share of it the robot may use — μ is rarely known better than ±10 %. The
    robot keeps every contact force in the cone ``‖f_t‖ <= friction_safety · μ · f_n``.
    """

    name: str
    frame: str
    contact: ContactKind
    enabled: bool = False
    friction: float = 0.6
    friction_safety: float = 1.0
    cop_half_size: tuple[float, float] = (0.04, 0.03)  # m, x and y (planes)
    normal_force: tuple[float, float] = (10.0, 150.0)  # N, desired [min, max]
    force_rate: float = 10.0  # N/s, per component
    torque_rate: float = 2.4  # Nm/s, per component (planes)
    weight_position: float = 5e3
    weight_orientation: float = 1e2
    clamp_position: float = 0.04  # m, norm clamp of the pose error per step
    clamp_orientation: float = math.radians(10.0)  # rad
    weight_wrench: float = 0.005  # enabled, times the normalization vector
    weight_wrench_disabling: float = 1e4
    weight_push: float = 1e4
    normal: tuple[float, float, float] | None = None  # world contact normal (points)
    admittance: AdmittanceParams | None = None  # None: the defaults of the contact kind
    touchdown_force: float | None = None  # N (seiko.touchdown); None: the kind's default; 0: off

    @property
    def admittance_params(self) -> AdmittanceParams:
        return self.admittance if self.admittance is not None else AdmittanceParams.for_contact(self.contact)

    @property
    def touchdown_threshold(self) -> float:
        """Force (N) along the contact normal that counts as touching a surface; 0: never."""
        if self.touchdown_force is not None:
            return self.touchdown_force
        return 30.0 if self.is_plane else 5.0

    @property
    def is_plane(self) -> bool:
        return self.contact == "plane"

    @property
    def coulomb_friction(self) -> float:
        """The radius of the friction cone the robot may use: ``friction_safety · μ``."""
        return self.friction_safety * self.friction

    @property
    def wrench_size(self) -> int:
        return 6 if self.is_plane else 3


@dataclass(frozen=True)
class Weights:
    """QP cost weights shared by all joints (seiko_algorithm.md §3.2, §5.1)."""

    posture: float = 10.0
    velocity: float = 1000.0
    torque: float = 2e-5
    torque_per_joint: dict[str, float] = field(default_factory=dict)
    posture_clamp: float = math.radians(10.0)  # rad, per joint
    momentum_linear: float = 1e-6
    momentum_angular: float = 1e-6


@dataclass(frozen=True)
class SupportSpec:
    """Balance margins of a floating-base robot on flat ground (``seiko.support``).

    ``com_margin``: the least distance (m) the centre of mass keeps from the edges of the support
    polygon — the QP keeps it, the feasibility check verifies it, and a contact whose release
    would leave less room is not released. ``com_pull_weight``, ``com_pull_speed`` (m/s): weight
    and speed of the CoM task that, while a contact unloads, moves the CoM over the support that
    will remain (slowly: a quasi-static model, a robot with inertia).
    """

    com_margin: float = 0.01
    com_pull_weight: float = 1e5
    com_pull_speed: float = 0.02


@dataclass(frozen=True)
class ExternalWrenchSpec:
    """External wrenches the robot takes: measured ones on effectors (admittance) and the known
    one on its base (a payload, a tether; ``seiko.retargeter.Retargeter.set_base_wrench``).

    ``max_force`` (N), ``max_torque`` (Nm): larger ones are refused as absurd (a sensor fault
    or a units error). ``force_rate`` (N/s), ``torque_rate`` (Nm/s): how fast SEIKO takes a new
    base wrench into its equilibrium — no faster than the contacts can redistribute the load.
    """

    max_force: float = 1000.0
    max_torque: float = 200.0
    force_rate: float = 20.0
    torque_rate: float = 5.0


@dataclass(frozen=True)
class BimanualSpec:
    """A fixed-base robot carrying one object with two effectors (``seiko.bimanual``)."""

    left: str
    right: str
    object_mass: float = 0.0  # kg


@dataclass(frozen=True)
class Preset:
    """A robot preset. ``robot()`` builds the Pinocchio model it describes."""

    name: str
    description: str
    urdf: str | None  # None when the model is composed of ``parts``
    srdf: str | None
    floating_base: bool
    posture: str | dict[str, float] | None
    locked_joints: tuple[str, ...]
    frames: tuple[FrameSpec, ...]
    limits: LimitSpec
    weights: Weights
    effectors: tuple[EffectorSpec, ...]
    pose_filter: dict[str, Any]
    force_filter: dict[str, Any]
    props: tuple[Prop, ...] = ()
    support: SupportSpec = SupportSpec()
    external_wrench: ExternalWrenchSpec = ExternalWrenchSpec()
    parts: tuple[UrdfPart, ...] = ()
    bimanual: BimanualSpec | None = None
    source: Path | None = None
    package_dirs: tuple[Path, ...] = ()  # searched first for package:// URIs

    def robot(self, with_visuals: bool = False) -> Robot:
        """The robot model; a ``PresetError`` naming the preset when it cannot be built."""
        try:
            robot = Robot(
                self.urdf,
                urdf_xml=compose_urdf(list(self.parts), self.name) if self.parts else None,
                srdf=self.srdf,
                floating_base=self.floating_base,
                locked_joints=self.locked_joints,
                frames=self.frames,
                posture=self.posture,
                limit_spec=self.limits,
                with_visuals=with_visuals,
                package_dirs=self.package_dirs,
            )
        except (ModelError, KeyError, FileNotFoundError) as error:
            raise PresetError(f"{self.location}: model: {_message(error)}") from None
        for effector in self.effectors:
            try:
                robot.frame_id(effector.frame)
            except KeyError as error:
                raise PresetError(f"{self.location}: effectors.{effector.name}.frame: {_message(error)}") from None
        for joint in self.weights.torque_per_joint:
            try:
                robot.joint_index(joint)
            except KeyError as error:
                raise PresetError(f"{self.location}: weights.torque_per_joint: {_message(error)}") from None
        return robot

    def effector(self, name: str) -> EffectorSpec:
        for effector in self.effectors:
            if effector.name == name:
                return effector
        raise KeyError(f"unknown effector {name!r}; {self.name} has {self.effector_names}")

    @property
    def effector_names(self) -> list[str]:
        return [e.name for e in self.effectors]

    @property
    def location(self) -> str:
        """The preset's file, for messages (its name when it was parsed from text)."""
        return str(self.source) if self.source else f"preset {self.name!r}"


def _message(error: Exception) -> str:
    """An error's text; a ``KeyError``'s without the quotes ``str`` adds."""
    return str(error.args[0]) if isinstance(error, KeyError) and error.args else str(error)


def available_presets() -> list[str]:
    """Names of the presets shipped with the package."""
    return shipped_names("seiko", PRESET_DIR)


def load_preset(name_or_path: str | Path) -> Preset:
    """Load a shipped preset by name, or a preset file by path."""
    path = Path(name_or_path)
    if path.suffix == ".toml" or path.exists():
        if not path.exists():
            raise FileNotFoundError(f"no such preset file: {path}")
        return parse_preset(path.read_text(), source=path)
    resource = resources.files("seiko") / PRESET_DIR / f"{name_or_path}.toml"
    if not resource.is_file():
        raise KeyError(f"unknown preset {str(name_or_path)!r}; available: {available_presets()}")
    return parse_preset(resource.read_text(), source=Path(str(resource)))


def parse_preset(text: str, source: Path | None = None) -> Preset:
    where = str(source) if source else "<preset>"
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise PresetError(f"{where}: {error}") from None
    reader = _Reader(data, where)
    name = reader.take("name", str)
    description = reader.take("description", str, "")
    model = reader.table("model")
    folder = source.resolve().parent if source else None
    user_dirs = tuple(_path(d, folder) for d in model.take("package_dirs", list, []))
    parts = tuple(
        UrdfPart(
            _resolve(p.take("urdf", str), folder, user_dirs, where),
            p.take("prefix", str),
            tuple(float(x) for x in p.take("translation", list, [0.0, 0.0, 0.0])),
            tuple(float(x) for x in p.take("rpy", list, [0.0, 0.0, 0.0])),
        )
        for p in model.tables("compose")
    )
    urdf = model.take("urdf", str, None)
    if (urdf is None) == (not parts):
        raise PresetError(f"{where}: [model] needs either 'urdf' or [[model.compose]] parts")
    srdf = model.take("srdf", str, None)
    base = model.take("base", str, "floating")
    if base not in ("floating", "fixed"):
        raise PresetError(f"{where}: model.base must be 'floating' or 'fixed', not {base!r}")
    posture_value = model.raw("posture")
    if posture_value is not None and not isinstance(posture_value, (str, dict)):
        raise PresetError(f"{where}: model.posture must be an SRDF state name or a table")
    posture = dict(posture_value) if isinstance(posture_value, dict) else posture_value
    locked = tuple(model.take("locked_joints", list, []))
    frames = tuple(
        FrameSpec(
            name=f.take("name", str),
            parent=f.take("parent", str),
            translation=tuple(f.take("translation", list, [0.0, 0.0, 0.0])),
            **({"rotation": tuple(map(tuple, f.take("rotation", list)))} if f.has("rotation") else {}),
        )
        for f in model.tables("frames")
    )
    model.done()
    limits = _limits(reader.table("limits", optional=True), where)
    weights_table = reader.table("weights", optional=True)
    weights = Weights(**weights_table.dataclass_kwargs(Weights)) if weights_table else Weights()
    defaults = reader.raw("effector_defaults") or {}
    effectors_data = reader.raw("effectors")
    if not isinstance(effectors_data, dict) or not effectors_data:
        raise PresetError(f"{where}: at least one [effectors.<name>] table is required")
    effectors = []
    for effector_name, table in effectors_data.items():
        merged = {**defaults, **table}
        sub = _Reader(merged, where, prefix=f"effectors.{effector_name}.")
        kwargs = sub.dataclass_kwargs(EffectorSpec, exclude=("name",))
        if kwargs.get("contact") not in ("plane", "point"):
            raise PresetError(f"{where}: effectors.{effector_name}.contact must be 'plane' or 'point'")
        for key in ("cop_half_size", "normal_force", "normal"):
            if key in kwargs and kwargs[key] is not None:
                kwargs[key] = tuple(float(x) for x in kwargs[key])
        if "admittance" in kwargs:
            table = _Reader(kwargs["admittance"], where, prefix=f"effectors.{effector_name}.admittance.")
            base = AdmittanceParams.for_contact(kwargs["contact"])
            kwargs["admittance"] = AdmittanceParams(**{**base.__dict__, **table.dataclass_kwargs(AdmittanceParams)})
        spec = EffectorSpec(name=effector_name, **kwargs)
        if not spec.friction > 0.0:
            raise PresetError(f"{where}: effectors.{effector_name}.friction must be positive")
        if not 0.0 < spec.friction_safety <= 1.0:
            raise PresetError(f"{where}: effectors.{effector_name}.friction_safety must be in (0, 1]")
        effectors.append(spec)
    pose_filter = reader.raw("pose_filter") or {}
    force_filter = reader.raw("force_filter") or {}
    try:
        props = parse_props(reader.raw("props"), where)
    except PropError as error:
        raise PresetError(str(error)) from None
    support_table = reader.table("support", optional=True)
    support = SupportSpec(**support_table.dataclass_kwargs(SupportSpec)) if support_table else SupportSpec()
    if not support.com_margin >= 0.0:
        raise PresetError(f"{where}: support.com_margin must be >= 0 m")
    wrench_table = reader.table("external_wrench", optional=True)
    external_wrench = (
        ExternalWrenchSpec(**wrench_table.dataclass_kwargs(ExternalWrenchSpec)) if wrench_table else ExternalWrenchSpec()
    )
    if min(external_wrench.__dict__.values()) <= 0.0:
        raise PresetError(f"{where}: every external_wrench field must be positive")
    bimanual_table = reader.table("bimanual", optional=True)
    bimanual = BimanualSpec(**bimanual_table.dataclass_kwargs(BimanualSpec)) if bimanual_table else None
    names = [e.name for e in effectors]
    if bimanual is not None and not {bimanual.left, bimanual.right} <= set(names):
        raise PresetError(f"{where}: bimanual.left/right must name effectors of {names}")
    reader.done(extra=("effector_defaults", "effectors", "pose_filter", "force_filter", "props"))
    return Preset(
        name=name,
        description=description,
        urdf=urdf if (urdf is None or urdf.startswith("package://")) else str(_resolve(urdf, folder, user_dirs, where)),
        srdf=srdf if (srdf is None or srdf.startswith("package://")) else str(_resolve(srdf, folder, user_dirs, where)),
        floating_base=base == "floating",
        posture=posture,
        locked_joints=locked,
        frames=frames,
        limits=limits,
        weights=weights,
        effectors=tuple(effectors),
        pose_filter=dict(pose_filter),
        force_filter=dict(force_filter),
        props=props,
        support=support,
        external_wrench=external_wrench,
        parts=parts,
        bimanual=bimanual,
        source=source,
        package_dirs=user_dirs,
    )


def _path(text: Any, folder: Path | None) -> Path:
    """A folder named in a preset: relative to the preset file (else the working directory)."""
    path = Path(str(text)).expanduser()
    return (folder / path).resolve() if folder is not None and not path.is_absolute() else path


def _resolve(uri: str, folder: Path | None, user_dirs: tuple[Path, ...], where: str) -> Path:
    try:
        return resolve_uri(uri, folder, package_dirs(user_dirs)).resolve()
    except FileNotFoundError as error:
        raise PresetError(f"{where}: {error}") from None


def _limits(table: _Reader | None, where: str) -> LimitSpec:
    """``[limits]``, its ``[limits.joints.<name or pattern>]`` tables checked field by field."""
    if table is None:
        return LimitSpec()
    kwargs = table.dataclass_kwargs(LimitSpec)
    joints = {}
    for pattern, value in (kwargs.pop("joints", None) or {}).items():
        prefix = f"limits.joints.{pattern}."
        if not isinstance(value, dict):
            raise PresetError(f"{where}: limits.joints.{pattern} must be a table (position, velocity, torque)")
        given = _Reader(value, where, prefix).dataclass_kwargs(JointLimitOverride)
        position = given.get("position")
        if position is not None and not (
            isinstance(position, list) and len(position) == 2 and all(map(_number, position)) and position[0] < position[1]
        ):
            raise PresetError(f"{where}: {prefix}position must be [lower, upper] with lower < upper (rad or m)")
        for name in ("velocity", "torque"):
            if name in given and not (_number(given[name]) and given[name] > 0.0):
                raise PresetError(f"{where}: {prefix}{name} must be a positive number")
        joints[pattern] = JointLimitOverride(
            position=None if position is None else (float(position[0]), float(position[1])),
            velocity=None if "velocity" not in given else float(given["velocity"]),
            torque=None if "torque" not in given else float(given["torque"]),
        )
    return LimitSpec(**kwargs, joints=joints)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


class _Reader:
    """Strict access to a TOML table: every key must be consumed, types are checked."""

    def __init__(self, data: dict[str, Any], where: str, prefix: str = "") -> None:
        self._data = data
        self._used: set[str] = set()
        self._where = where
        self._prefix = prefix

    def has(self, key: str) -> bool:
        return key in self._data

    def raw(self, key: str) -> Any:
        self._used.add(key)
        return self._data.get(key)

    def take(self, key: str, kind: type, default: Any = ...) -> Any:
        self._used.add(key)
        if key not in self._data:
            if default is ...:
                raise PresetError(f"{self._where}: missing required field {self._prefix}{key}")
            return default
        value = self._data[key]
        if kind is float and isinstance(value, int):
            value = float(value)
        if not isinstance(value, kind):
            raise PresetError(
                f"{self._where}: {self._prefix}{key} must be {kind.__name__}, got {value!r}"
            )
        return value

    def table(self, key: str, optional: bool = False) -> _Reader | None:
        value = self.raw(key)
        if value is None and optional:
            return None
        if not isinstance(value, dict):
            raise PresetError(f"{self._where}: missing table [{self._prefix}{key}]")
        return _Reader(value, self._where, prefix=f"{self._prefix}{key}.")

    def tables(self, key: str) -> list[_Reader]:
        value = self.raw(key) or []
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise PresetError(f"{self._where}: {self._prefix}{key} must be an array of tables")
        return [_Reader(v, self._where, prefix=f"{self._prefix}{key}[{i}].") for i, v in enumerate(value)]

    def dataclass_kwargs(self, cls: type, exclude: tuple[str, ...] = ()) -> dict[str, Any]:
        """All keys of this table, checked against the fields of ``cls``."""
        names = {f.name for f in fields(cls)} - set(exclude)
        unknown = sorted(set(self._data) - names)
        if unknown:
            raise PresetError(
                f"{self._where}: unknown field {self._prefix}{unknown[0]}; allowed: {sorted(names)}"
            )
        kwargs = {}
        for f in fields(cls):
            if f.name in self._data:
                value = self._data[f.name]
                if f.type in ("float",) and isinstance(value, int) and not isinstance(value, bool):
                    value = float(value)
                kwargs[f.name] = value
                self._used.add(f.name)
        return kwargs

    def done(self, extra: tuple[str, ...] = ()) -> None:
        unknown = sorted(set(self._data) - self._used - set(extra))
        if unknown:
            raise PresetError(f"{self._where}: unknown field {self._prefix}{unknown[0]}")
