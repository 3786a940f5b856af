"""Robot model: a Pinocchio model with the joint limits SEIKO enforces.

Models come from any URDF (plus an optional SRDF for named postures) with a floating or a fixed
base. ``package://`` URIs resolve against the example-robot-data share directory (the PyPI
package ships data only, no Python loader) and ``ROS_PACKAGE_PATH``.

Conventions (Pinocchio's, used everywhere in this package):

- floating base: ``q = [p_base (3), quat_xyzw (4), q_joints (nj)]``,
  ``v = [v_base_lin (3), w_base (3), v_joints (nj)]`` with the base twist in the base frame;
- fixed base: ``q = q_joints``, ``v = v_joints``.

Only one-degree-of-freedom joints (revolute, prismatic) are supported as actuated joints; lock
any other joint in the preset.
"""

from __future__ import annotations

import difflib
import os
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin


def example_robot_data_share() -> Path:
    """The ``share`` directory holding ``example-robot-data/robots`` (cmeel prefix)."""
    for entry in sys.path:
        share = (Path(entry) / "cmeel.prefix" / "share").resolve()
        if (share / "example-robot-data").is_dir():
            return share
    raise FileNotFoundError(
        "example-robot-data is not installed: `pip install example-robot-data==6.0.0`"
    )


def package_dirs() -> list[Path]:
    """Directories in which ``package://<name>/...`` URIs are looked up."""
    dirs = [Path(p) for p in os.environ.get("ROS_PACKAGE_PATH", "").split(os.pathsep) if p]
    try:
        dirs.append(example_robot_data_share())
    except FileNotFoundError:
        pass
    return dirs


def resolve_uri(uri: str | os.PathLike, base_dir: Path | None = None) -> Path:
    """Resolve a ``package://`` URI or a (relative) path to an existing file."""
    text = str(uri)
    if text.startswith("package://"):
        relative = text[len("package://") :]
        for directory in package_dirs():
            candidate = directory / relative
            if candidate.exists():
                return candidate
        raise FileNotFoundError(f"cannot resolve {text!r} in {[str(d) for d in package_dirs()]}")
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
class LimitSpec:
    """How SEIKO's joint limits are derived from the URDF ones.

    Position: ``[lo + m_i, hi - m_i]`` with ``m_i = position_margin * factor_i``.
    Velocity: ``velocity_factor * urdf_velocity``. Torque: ``torque_factor * urdf_effort``.
    """

    position_margin: float = 0.0
    position_margin_factors: dict[str, float] = field(default_factory=dict)
    velocity_factor: float = 1.0
    torque_factor: float = 1.0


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

    Attributes:
        model, data: the Pinocchio model and a data buffer for it.
        visual_model: the visual geometry (``None`` unless loaded with visuals).
        floating_base: whether the root is a free flyer.
        joint_names: actuated joint names, in the order of ``q[nq_base:]`` and ``v[nv_base:]``.
        limits: the margin-reduced joint limits.
        q_default: the default posture (a full configuration).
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
    ) -> None:
        self.urdf_path = resolve_uri(urdf) if urdf_xml is None else None
        self.urdf_xml = urdf_xml if urdf_xml is not None else self.urdf_path.read_text()
        self.srdf_path = resolve_uri(srdf) if srdf else None
        self.floating_base = floating_base
        dirs = [str(d) for d in package_dirs()]
        root = pin.JointModelFreeFlyer() if floating_base else None
        model = pin.buildModelFromXML(self.urdf_xml, root) if root is not None else pin.buildModelFromXML(self.urdf_xml)
        visual_model = (
            pin.buildGeomFromUrdfString(model, self.urdf_xml, pin.GeometryType.VISUAL, package_dirs=dirs)
            if with_visuals
            else None
        )
        if self.srdf_path is not None:
            pin.loadReferenceConfigurations(model, str(self.srdf_path), False)
        q_full = self._posture(model, posture)
        if locked_joints:
            ids = [self._joint_id(model, name) for name in locked_joints]
            full = model
            if visual_model is not None:
                model, (visual_model,) = pin.buildReducedModel(full, [visual_model], ids, q_full)
            else:
                model = pin.buildReducedModel(full, ids, q_full)
            q_full = self._reduce_configuration(model, full, q_full)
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
                raise ValueError(
                    f"joint {model.names[jid]!r} has nq={joint.nq}, nv={joint.nv}: only 1-DoF "
                    "joints are supported as actuated joints; lock it in the preset"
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
            if joint.nq != 1:
                raise ValueError(f"posture entry {name!r}: only 1-DoF joints can be set by value")
            q[joint.idx_q] = float(value)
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
            raise ValueError(f"position margin empties the range of joint {bad!r}")
        velocity = spec.velocity_factor * m.velocityLimit[self.nv_base :]
        torque = spec.torque_factor * m.effortLimit[self.nv_base :]
        return JointLimits(lower, upper, velocity.copy(), torque.copy())


def _unknown(kind: str, name: str, choices: list[str]) -> str:
    close = difflib.get_close_matches(name, choices, n=3)
    hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
    return f"unknown {kind} {name!r}{hint}"
