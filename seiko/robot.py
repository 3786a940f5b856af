"""Robot model: a Pinocchio model with the joint limits SEIKO enforces.

Models come from any URDF (plus an optional SRDF for named postures) with a floating or a fixed
base. ``package://<name>/<path>`` URIs resolve to ``<dir>/<name>/<path>`` for the first of these
folders that has it: the caller's own (a preset's ``model.package_dirs``), ``ROS_PACKAGE_PATH``,
then the example-robot-data share directory (the PyPI package ships data only, no Python
loader). Relative mesh paths in a URDF resolve against the URDF's folder.

Conventions (Pinocchio's, used everywhere in this package):

- floating base: ``q = [p_base (3), quat_xyzw (4), q_joints (nj)]``,
  ``v = [v_base_lin (3), w_base (3), v_joints (nj)]`` with the base twist in the base frame;
- fixed base: ``q = q_joints``, ``v = v_joints``.

Actuated joints have one coordinate each (revolute, prismatic): SEIKO's joint position limits,
posture task and the wire protocol's joint vectors are scalars per joint. A *continuous* joint
(a wheel, an endless wrist) has two coordinates in Pinocchio (cos θ, sin θ) and no range, so it
cannot be one of them as it is: it is locked at its posture angle, with a warning — unless the
preset gives it a position range (``JointLimitOverride.position``), which makes it an ordinary
revolute joint within that range. Any other multi-coordinate joint must be locked in the preset.

The limits come from the URDF, except where ``LimitSpec.joints`` overrides them with the robot's
real ones (URDFs often carry placeholders such as ±10 rad, 1000 Nm); the preset's margins and
factors then apply to both alike.
"""

from __future__ import annotations

import difflib
import fnmatch
import logging
import math
import os
import sys
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

log = logging.getLogger(__name__)


class ModelError(ValueError):
    """The robot model cannot be built; the message names the file and the reason, on one line."""


def example_robot_data_share() -> Path:
    """The ``share`` directory holding ``example-robot-data/robots`` (cmeel prefix)."""
    for entry in sys.path:
        share = (Path(entry) / "cmeel.prefix" / "share").resolve()
        if (share / "example-robot-data").is_dir():
            return share
    raise FileNotFoundError(
        "example-robot-data is not installed: `pip install example-robot-data==6.0.0`"
    )


def package_dirs(extra: tuple[Path, ...] | list[Path] = ()) -> list[Path]:
    """Directories in which ``package://<name>/...`` URIs are looked up, in order: ``extra``
    (e.g. a preset's ``model.package_dirs``), ``ROS_PACKAGE_PATH``, example-robot-data."""
    dirs = [Path(p) for p in extra]
    dirs += [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    try:
        dirs.append(example_robot_data_share())
    except FileNotFoundError:
        pass
    return dirs


def resolve_uri(
    uri: str | os.PathLike, base_dir: Path | None = None, search: list[Path] | None = None
) -> Path:
    """Resolve a ``package://`` URI (in ``search``, by default ``package_dirs()``) or a path
    (relative ones against ``base_dir``, else the working directory) to an existing file."""
    text = str(uri)
    if text.startswith("package://"):
        relative = text[len("package://") :]
        search = package_dirs() if search is None else search
        for directory in search:
            candidate = directory / relative
            if candidate.exists():
                return candidate
        raise FileNotFoundError(f"cannot resolve {text!r} in {[str(d) for d in search]}")
    path = Path(text).expanduser()
    if not path.is_absolute() and base_dir is not None:
        path = base_dir / path
    if not path.exists():
        raise FileNotFoundError(f"no such file: {path}")
    return path


@dataclass(frozen=True)
class FrameSpec:
    """An extra operational frame rigidly attached to an existing frame.

    ``translation`` (m) and ``rotation`` (3x3) place the new frame in the parent frame.
    """

    name: str
    parent: str
    translation: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rotation: tuple[tuple[float, ...], ...] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@dataclass(frozen=True)
class JointLimitOverride:
    """The real limits of a joint, replacing its URDF ones; ``None`` keeps the URDF's.

    ``position``: (lower, upper) in rad (m for a prismatic joint); ``velocity`` in rad/s (m/s);
    ``torque`` in Nm (N). They become the model's limits — what adapters clamp to and the
    simulated joints have — and the preset's margins and factors apply to them.
    """

    position: tuple[float, float] | None = None
    velocity: float | None = None
    torque: float | None = None


@dataclass(frozen=True)
class LimitSpec:
    """How SEIKO's joint limits are derived from the URDF ones.

    ``joints`` first replaces URDF limits: joint name or ``fnmatch`` pattern (``"*_KFE"``) →
    override, applied in order (a later entry wins for the fields it sets). Then
    position: ``[lo + m_i, hi - m_i]`` with ``m_i = position_margin * factor_i``;
    velocity: ``velocity_factor * velocity_limit``; torque: ``torque_factor * effort_limit``.
    """

    position_margin: float = 0.0
    position_margin_factors: dict[str, float] = field(default_factory=dict)
    velocity_factor: float = 1.0
    torque_factor: float = 1.0
    joints: dict[str, JointLimitOverride] = field(default_factory=dict)


@dataclass(frozen=True)
class JointLimits:
    """Margin-reduced limits of the actuated joints, in joint order (arrays of length nj)."""

    position_lower: np.ndarray
    position_upper: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray

    def as_dict(self) -> dict[str, list[float]]:
        """JSON-ready (rad, rad/s, Nm)."""
        return {
            "position_lower": self.position_lower.tolist(),
            "position_upper": self.position_upper.tolist(),
            "velocity": self.velocity.tolist(),
            "torque": self.torque.tolist(),
        }


class Robot:
    """A Pinocchio model, its data, and the limits SEIKO enforces.

    The model comes from a URDF file (``urdf``, a path or ``package://`` URI) or a URDF document
    (``urdf_xml``, e.g. composed from several robots by ``seiko.urdf_composition``).
    ``package_dirs``: folders searched first for ``package://`` URIs (see ``package_dirs()``).

    Attributes:
        model, data: the Pinocchio model and a data buffer for it.
        visual_model: the visual geometry (``None`` unless loaded with visuals).
        floating_base: whether the root is a free flyer.
        joint_names: actuated joint names, in the order of ``q[nq_base:]`` and ``v[nv_base:]``.
        limits: the margin-reduced joint limits.
        q_default: the default posture (a full configuration).
        locked_positions: every locked joint → its position (rad or m), the preset's and the
            continuous joints locked automatically (``auto_locked``).
        overridden: actuated joint → the limit override it got (``LimitSpec.joints``, merged).
        search_dirs: where ``package://`` URIs and relative mesh paths are looked up.
    """

    def __init__(
        self,
        urdf: str | os.PathLike | None,
        *,
        urdf_xml: str | None = None,
        srdf: str | os.PathLike | None = None,
        floating_base: bool = True,
        locked_joints: tuple[str, ...] = (),
        frames: tuple[FrameSpec, ...] = (),
        posture: str | dict[str, float] | None = None,
        limit_spec: LimitSpec = LimitSpec(),
        with_visuals: bool = False,
        package_dirs: tuple[Path, ...] = (),
    ) -> None:
        search = _package_dirs(list(package_dirs))
        self.urdf_path = resolve_uri(urdf, search=search) if urdf_xml is None else None
        # Relative mesh paths are relative to the URDF (Pinocchio searches them in these folders).
        self.search_dirs = ([self.urdf_path.parent] if self.urdf_path else []) + search
        self.srdf_path = resolve_uri(srdf, search=self.search_dirs) if srdf else None
        self.floating_base = floating_base
        source = str(self.urdf_path) if self.urdf_path else "<URDF document>"
        original = urdf_xml if urdf_xml is not None else self.urdf_path.read_text()
        self.urdf_xml, overrides, continuous = _prepare_urdf(original, limit_spec.joints, source)
        dirs = [str(d) for d in self.search_dirs]
        root = pin.JointModelFreeFlyer() if floating_base else None
        with _urdfdom_errors(source):
            model = pin.buildModelFromXML(self.urdf_xml, root) if root is not None else pin.buildModelFromXML(self.urdf_xml)
        visual_model = None
        if with_visuals:
            try:
                visual_model = pin.buildGeomFromUrdfString(model, self.urdf_xml, pin.GeometryType.VISUAL, package_dirs=dirs)
            except (ValueError, RuntimeError) as error:  # a mesh that cannot be found
                raise ModelError(f"{source}: {_first_line(error)} (searched {dirs})") from None
        if self.srdf_path is not None:
            try:
                pin.loadReferenceConfigurations(model, str(self.srdf_path), False)
            except (ValueError, RuntimeError) as error:
                raise ModelError(f"{self.srdf_path}: {_first_line(error)}") from None
        q_full = self._posture(model, posture)
        self.auto_locked = tuple(name for name in continuous if name not in locked_joints)
        locked = tuple(locked_joints) + self.auto_locked
        positions = {name: _position(model, self._joint_id(model, name), q_full) for name in locked}
        self.locked_positions = {name: value for name, value in positions.items() if value is not None}
        for name in self.auto_locked:
            log.warning(
                "%s: joint %r is continuous (no position range): locked at %.3f rad; give it a position "
                "range in the preset's [limits.joints] to actuate it", Path(source).name, name, self.locked_positions[name],
            )
        if locked:
            ids = [self._joint_id(model, name) for name in locked]
            full = model
            if visual_model is not None:
                model, (visual_model,) = pin.buildReducedModel(full, [visual_model], ids, q_full)
            else:
                model = pin.buildReducedModel(full, ids, q_full)
            q_full = self._reduce_configuration(model, full, q_full)
        self.overridden = {n: o for n, o in overrides.items() if model.existJointName(n)}
        _apply_overrides(model, self.overridden)
        for spec in frames:
            parent_id = self._frame_id(model, spec.parent)
            parent = model.frames[parent_id]
            placement = parent.placement * pin.SE3(np.array(spec.rotation), np.array(spec.translation))
            model.addFrame(
                pin.Frame(spec.name, parent.parentJoint, parent_id, placement, pin.FrameType.OP_FRAME)
            )
        self.model = model
        self.data = model.createData()
        self.visual_model = visual_model
        self.nq_base = 7 if floating_base else 0
        self.nv_base = 6 if floating_base else 0
        first_joint = 2 if floating_base else 1
        self.joint_names: list[str] = []
        for jid in range(first_joint, model.njoints):
            joint = model.joints[jid]
            if joint.nq != 1 or joint.nv != 1:
                raise ModelError(
                    f"{source}: joint {model.names[jid]!r} has nq={joint.nq}, nv={joint.nv}: only 1-DoF "
                    "joints are supported as actuated joints; lock it in the preset (model.locked_joints)"
                )
            self.joint_names.append(model.names[jid])
        self.nj = len(self.joint_names)
        self.limits = self._limits(limit_spec)
        self.q_default = q_full

    # --- dimensions -------------------------------------------------------------------------

    @property
    def nq(self) -> int:
        return self.model.nq

    @property
    def nv(self) -> int:
        return self.model.nv

    @property
    def mass(self) -> float:
        return float(pin.computeTotalMass(self.model))

    def joints(self, q: np.ndarray) -> np.ndarray:
        """The actuated joint positions of a full configuration (a view)."""
        return q[self.nq_base :]

    # --- names ------------------------------------------------------------------------------

    def frame_id(self, name: str) -> int:
        """The id of frame ``name``; raises ``KeyError`` (Pinocchio returns nframes instead)."""
        return self._frame_id(self.model, name)

    def joint_index(self, name: str) -> int:
        """Index of actuated joint ``name`` in the joint vectors (0..nj-1)."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(_unknown("joint", name, self.joint_names)) from None

    # --- helpers ----------------------------------------------------------------------------

    @staticmethod
    def _frame_id(model: pin.Model, name: str) -> int:
        if not model.existFrame(name):
            raise KeyError(_unknown("frame", name, [f.name for f in model.frames]))
        return model.getFrameId(name)

    @staticmethod
    def _joint_id(model: pin.Model, name: str) -> int:
        if not model.existJointName(name):
            raise KeyError(_unknown("joint", name, list(model.names)))
        return model.getJointId(name)

    def _posture(self, model: pin.Model, posture: str | dict[str, float] | None) -> np.ndarray:
        if isinstance(posture, str):
            names = [entry.key() for entry in model.referenceConfigurations]
            if posture not in names:
                raise KeyError(_unknown("reference configuration", posture, names))
            return model.referenceConfigurations[posture].copy()
        q = pin.neutral(model)
        for name, value in (posture or {}).items():
            joint = model.joints[self._joint_id(model, name)]
            if _is_continuous(joint):  # (cos θ, sin θ) of the angle given
                q[joint.idx_q : joint.idx_q + 2] = math.cos(float(value)), math.sin(float(value))
            elif joint.nq == 1:
                q[joint.idx_q] = float(value)
            else:
                raise ModelError(f"posture entry {name!r}: only 1-DoF and continuous joints can be set by value")
        return q

    @staticmethod
    def _reduce_configuration(
        reduced: pin.Model, full: pin.Model, q_full: np.ndarray
    ) -> np.ndarray:
        """The coordinates of ``q_full`` (of ``full``) that the reduced model keeps, by name."""
        q = pin.neutral(reduced)
        for jid in range(1, reduced.njoints):
            joint = reduced.joints[jid]
            source = full.joints[full.getJointId(reduced.names[jid])]
            q[joint.idx_q : joint.idx_q + joint.nq] = q_full[source.idx_q : source.idx_q + source.nq]
        return q

    def _limits(self, spec: LimitSpec) -> JointLimits:
        m = self.model
        lower = m.lowerPositionLimit[self.nq_base :].copy()
        upper = m.upperPositionLimit[self.nq_base :].copy()
        unknown = set(spec.position_margin_factors) - set(self.joint_names)
        if unknown:
            raise KeyError(_unknown("joint", sorted(unknown)[0], self.joint_names))
        margin = np.array(
            [spec.position_margin * spec.position_margin_factors.get(n, 1.0) for n in self.joint_names]
        )
        lower, upper = lower + margin, upper - margin
        if np.any(lower > upper):
            bad = self.joint_names[int(np.argmax(lower > upper))]
            raise ModelError(f"position margin empties the range of joint {bad!r}")
        velocity = spec.velocity_factor * m.velocityLimit[self.nv_base :]
        torque = spec.torque_factor * m.effortLimit[self.nv_base :]
        return JointLimits(lower, upper, velocity.copy(), torque.copy())


def _package_dirs(extra: list[Path]) -> list[Path]:
    """``package_dirs``, for ``Robot.__init__`` where an argument of that name hides it."""
    return package_dirs(extra)


def _is_continuous(joint: pin.JointModel) -> bool:
    """A revolute joint without a range: Pinocchio's unbounded revolute, q = (cos θ, sin θ)."""
    return joint.nq == 2 and joint.nv == 1


def _position(model: pin.Model, joint_id: int, q: np.ndarray) -> float | None:
    """The position of a 1-DoF joint (rad or m), the angle of a continuous one (rad), else None."""
    joint = model.joints[joint_id]
    if _is_continuous(joint):
        return math.atan2(q[joint.idx_q + 1], q[joint.idx_q])
    return float(q[joint.idx_q]) if joint.nq == 1 else None


def _prepare_urdf(
    xml: str, overrides: dict[str, JointLimitOverride], source: str
) -> tuple[str, dict[str, JointLimitOverride], tuple[str, ...]]:
    """The URDF as SEIKO loads it, the overrides per joint name, and its continuous joints left.

    A continuous joint given a position range becomes a revolute joint with that range (one
    coordinate: SEIKO can actuate it). Patterns must each match a movable joint of the URDF.
    """
    try:
        root = ET.fromstring(xml)
    except ET.ParseError as error:
        raise ModelError(f"{source}: not an XML document: {error}") from None
    movable = {j.get("name"): j for j in root.iter("joint") if j.get("type") not in (None, "fixed")}
    merged: dict[str, JointLimitOverride] = {}
    for pattern, override in overrides.items():
        names = [n for n in movable if fnmatch.fnmatchcase(n, pattern)]
        if not names:
            raise KeyError(_unknown("joint", pattern, list(movable)) + " (in the limit overrides)")
        for name in names:
            previous = merged.get(name, JointLimitOverride())
            merged[name] = JointLimitOverride(
                position=override.position if override.position is not None else previous.position,
                velocity=override.velocity if override.velocity is not None else previous.velocity,
                torque=override.torque if override.torque is not None else previous.torque,
            )
    continuous, converted = [], False
    for name, joint in movable.items():
        if joint.get("type") != "continuous":
            continue
        override = merged.get(name)
        if override is None or override.position is None:
            continuous.append(name)
            continue
        joint.set("type", "revolute")
        limit = joint.find("limit")
        if limit is None:
            limit = ET.SubElement(joint, "limit", effort="0", velocity="0")
        limit.set("lower", repr(override.position[0]))
        limit.set("upper", repr(override.position[1]))
        converted = True
    return (ET.tostring(root, encoding="unicode") if converted else xml), merged, tuple(continuous)


def _apply_overrides(model: pin.Model, overrides: dict[str, JointLimitOverride]) -> None:
    """Write the overridden limits into the model (in place)."""
    for name, override in overrides.items():
        joint = model.joints[model.getJointId(name)]
        if override.position is not None:
            model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q] = override.position
        if override.velocity is not None:
            model.velocityLimit[joint.idx_v] = override.velocity
        if override.torque is not None:
            model.effortLimit[joint.idx_v] = override.torque


@contextmanager
def _urdfdom_errors(source: str) -> Iterator[None]:
    """Turn a URDF Pinocchio cannot read into a ``ModelError`` with urdfdom's reason.

    urdfdom prints why on the process's C-level stderr only (Pinocchio raises "not a valid URDF
    model"), so fd 2 is captured while the model is built; on success its output is passed on.
    """
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as sink:
        os.dup2(sink.fileno(), 2)
        try:
            try:
                yield
            finally:
                os.dup2(saved, 2)
                os.close(saved)
        except (ValueError, RuntimeError) as error:
            sink.seek(0)
            reasons = [line.strip()[len("Error:"):].strip() for line in sink.read().decode(errors="replace").splitlines()
                       if line.strip().startswith("Error:")]
            raise ModelError(f"{source}: {_first_line(error)}" + (f" ({reasons[0]})" if reasons else "")) from None
        sink.seek(0)
        output = sink.read().decode(errors="replace")
        if output:
            sys.stderr.write(output)


def _first_line(error: BaseException) -> str:
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__


def _unknown(kind: str, name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return f"unknown {kind} {name!r}{hint}"
