"""What a preset's robot is, and what in the preset looks wrong (``seiko preset check``).

``check_preset`` builds the preset's robot and reports, as text lines:

- the model: URDF, base, sizes, mass; every actuated joint with the limits SEIKO enforces (after
  the preset's overrides, margins and factors; ``*`` marks an overridden joint); locked joints;
- the effectors: frame, the joint carrying it, contact model and parameters, and the distance
  from the frame to the robot's collision geometry (to its link origins without any);
- the standing SEIKO starts from: the static equilibrium in the default posture on the default
  contacts (the retargeter's reset), checked by the independent feasibility check.

and warnings about data that loads but would make a run wrong or meaningless:

- placeholder limits in the model (the URDF's, where the preset does not override them): a
  revolute bound beyond a full turn (the QP then has no position limit), velocities or efforts of
  URDF exporters' round numbers (>= 100 rad/s, >= 1000 Nm), zero velocity or effort;
- continuous joints locked automatically;
- effector frames far (> 0.1 m) from the robot;
- a default posture outside the enforced limits (SEIKO clamps it at start);
- contacts made at start whose normal is tilted (> 10°) from vertical: the robot does not stand
  on flat ground (a point's normal is its frame's z unless the preset gives ``normal``);
- contact minimum normal forces that together exceed the robot's weight;
- no static equilibrium in the default standing, or one the feasibility check refuses.

Errors that prevent building the robot are not warnings: they raise ``PresetError``.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import coal  # Pinocchio's collision library, installed with it
import numpy as np
import pinocchio as pin

from seiko.bimanual import BimanualQP
from seiko.feasibility import ContactSample, FeasibilityChecker, FeasibilityReport
from seiko.preset import EffectorSpec, Preset
from seiko.retargeter import Retargeter
from seiko.robot import Robot

GRAVITY = 9.81  # m/s²

# Placeholders: what URDF exporters write when the real value is unknown (Solo12: ±10 rad,
# 1000 rad/s, 1000 Nm). No leg or arm joint turns faster than ~100 rad/s (950 rpm) at its output.
FULL_TURN = 2.0 * math.pi  # rad: a revolute bound beyond it leaves the joint no range
PLACEHOLDER_SPEED = {"revolute": 100.0, "prismatic": 10.0}  # rad/s, m/s
PLACEHOLDER_EFFORT = {"revolute": 1000.0, "prismatic": 10000.0}  # Nm, N
FAR_FROM_ROBOT = 0.1  # m: an effector frame farther than this from the robot touches nothing of it
TILTED = math.radians(10.0)  # rad: a contact normal at start this far from vertical is not on flat ground
UNITS = {"revolute": ("rad", "rad/s", "Nm"), "prismatic": ("m", "m/s", "N")}


@dataclass
class PresetReport:
    """The summary lines of one preset and its warnings (each a sentence, no prefix)."""

    preset: Preset
    summary: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)

    def lines(self) -> list[str]:
        tail = [f"warning: {w}" for w in self.warnings] or ["no warnings"]
        return self.summary + tail


def check_preset(preset: Preset) -> PresetReport:
    """Build ``preset``'s robot and report on it (raises ``PresetError`` when it cannot)."""
    robot = preset.robot()
    report = PresetReport(preset)
    _model(report, preset, robot)
    _joints(report, robot)
    _effectors(report, preset, robot)
    if preset.bimanual is not None:
        _bimanual_standing(report, preset, robot)
    else:
        _standing(report, preset, robot)
    return report


def _joint_kind(robot: Robot, name: str) -> str:
    """``"prismatic"`` or ``"revolute"``: the units of a joint's limits."""
    shortname = robot.model.joints[robot.model.getJointId(name)].shortname()
    return "prismatic" if shortname.startswith("JointModelP") else "revolute"


def _model(report: PresetReport, preset: Preset, robot: Robot) -> None:
    add = report.summary.append
    add(f"preset {preset.name}: {preset.description}" if preset.description else f"preset {preset.name}")
    add(f"  file      {preset.location}")
    source = robot.urdf_path if robot.urdf_path else f"composed of {len(preset.parts)} URDFs"
    add(f"  model     {source}" + (f" + {robot.srdf_path.name}" if robot.srdf_path else ""))
    # A fixed base's root link is part of the world: only the links that move count.
    mass = (f"mass {robot.mass:.2f} kg (weight {robot.mass * GRAVITY:.1f} N)" if robot.floating_base
            else f"moving mass {robot.mass:.2f} kg")
    base = "floating" if robot.floating_base else "fixed"
    add(f"  base      {base}; nq {robot.nq}, nv {robot.nv}, {robot.nj} actuated joints; {mass}")
    locked = [f"{n} ({_locked_value(robot, n)})" for n in preset.locked_joints]
    locked += [f"{n} (continuous, locked automatically at {robot.locked_positions[n]:.3f} rad)" for n in robot.auto_locked]
    add("  locked    " + (", ".join(locked) if locked else "none"))
    for name in robot.auto_locked:
        report.warnings.append(
            f"joint {name} is continuous (no position range): locked at {robot.locked_positions[name]:.3f} rad; "
            f"give it a position range in [limits.joints.{name}] to actuate it"
        )


def _locked_value(robot: Robot, name: str) -> str:
    value = robot.locked_positions.get(name)
    return "locked" if value is None else f"at {value:.3f}"


def _joints(report: PresetReport, robot: Robot) -> None:
    """The enforced limits per joint, and the placeholder ones among the model's (hardware) limits."""
    model, limits = robot.model, robot.limits
    add = report.summary.append
    add("  joints    limits SEIKO enforces (after overrides *, margins and factors): position, velocity, torque")
    width = max((len(n) for n in robot.joint_names), default=0)
    placeholders: dict[str, list[str]] = {"position": [], "velocity": [], "torque": [], "zero": []}
    for i, name in enumerate(robot.joint_names):
        kind = _joint_kind(robot, name)
        unit_q, unit_v, unit_t = UNITS[kind]
        joint = model.joints[model.getJointId(name)]
        mark = "*" if name in robot.overridden else " "
        add(f"    {name:<{width}} {mark} [{limits.position_lower[i]:8.3f}, {limits.position_upper[i]:8.3f}] {unit_q:<3} "
            f"{limits.velocity[i]:8.3f} {unit_v:<5} {limits.torque[i]:9.3f} {unit_t}")
        lower, upper = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        velocity, effort = model.velocityLimit[joint.idx_v], model.effortLimit[joint.idx_v]
        if kind == "revolute" and max(-lower, upper) > FULL_TURN + 1e-6:
            placeholders["position"].append(f"{name} [{lower:.3g}, {upper:.3g}]")
        if velocity >= PLACEHOLDER_SPEED[kind]:
            placeholders["velocity"].append(f"{name} {velocity:.4g} {unit_v}")
        if effort >= PLACEHOLDER_EFFORT[kind]:
            placeholders["torque"].append(f"{name} {effort:.4g} {unit_t}")
        if velocity <= 0.0 or effort <= 0.0:
            placeholders["zero"].append(name)
    meaning = {
        "position": "revolute position limits beyond a full turn (no effective range)",
        "velocity": "placeholder velocity limits",
        "torque": "placeholder torque limits",
        "zero": "zero velocity or torque limits (the joint cannot move or hold a load)",
    }
    for key, joints in placeholders.items():
        if joints:
            report.warnings.append(
                f"{meaning[key]} on {len(joints)} joint(s): {_listing(joints)}; "
                "give the robot's real ones in [limits.joints]"
            )


def _listing(items: list[str], shown: int = 4) -> str:
    return ", ".join(items[:shown]) + (f" and {len(items) - shown} more" if len(items) > shown else "")


def _effectors(report: PresetReport, preset: Preset, robot: Robot) -> None:
    model = robot.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, robot.q_default)
    distance, measured_to = _distance_to_robot(robot, data)
    add = report.summary.append
    add(f"  effectors (distance from the frame to the robot's {measured_to})")
    for spec in preset.effectors:
        frame_id = robot.frame_id(spec.frame)
        placement = data.oMf[frame_id]
        gap = distance(placement.translation)
        add(f"    {spec.name}: frame {spec.frame} on joint {model.names[model.frames[frame_id].parentJoint]}, "
            f"{_contact(spec)}, {gap * 1e3:.0f} mm from the robot")
        if gap > FAR_FROM_ROBOT:
            report.warnings.append(
                f"effector {spec.name}: frame {spec.frame} is {gap:.2f} m from the robot's {measured_to}: "
                "a contact there touches nothing of the robot (a wrong frame or offset?)"
            )
        if spec.enabled and robot.floating_base:
            _tilt_warning(report, spec, placement.rotation[:, 2])


def _tilt_warning(report: PresetReport, spec: EffectorSpec, frame_z: np.ndarray) -> None:
    """A contact the robot starts on whose normal is not vertical: a point's normal defaults to
    its frame's z, which on a leg's last link rarely is."""
    given = spec.normal is not None and not spec.is_plane
    normal = np.asarray(spec.normal, dtype=float) if given else frame_z
    tilt = math.acos(float(np.clip(normal[2] / np.linalg.norm(normal), -1.0, 1.0)))
    if tilt > TILTED:
        source = "its normal" if given else f"its frame's z (the {spec.contact} normal)"
        hint = "; give it normal = [0, 0, 1]" if not given and not spec.is_plane else ""
        report.warnings.append(
            f"effector {spec.name}: a contact at start, {source} is {math.degrees(tilt):.0f} deg from vertical: "
            f"not flat ground{hint}"
        )


def _contact(spec: EffectorSpec) -> str:
    if spec.is_plane:
        x, y = spec.cop_half_size
        shape = f"plane (CoP within ±{x * 1e3:.0f} x ±{y * 1e3:.0f} mm)"
    else:
        normal = "its frame's z" if spec.normal is None else "[" + ", ".join(f"{c:g}" for c in spec.normal) + "]"
        shape = f"point (normal {normal})"
    low, high = spec.normal_force
    state = "a contact at start" if spec.enabled else "free at start"
    return (f"{shape}, mu {spec.friction:g} x {spec.friction_safety:g}, normal force [{low:g}, {high:g}] N, "
            f"{spec.force_rate:g} N/s, {state}")


def _distance_to_robot(robot: Robot, data: pin.Data) -> tuple[Callable[[np.ndarray], float], str]:
    """A function point (world) → its distance (m) to the robot in the default posture, and what
    it measures to: the collision geometry, or the link origins when there is none to load."""
    try:
        geometry = pin.buildGeomFromUrdfString(
            robot.model, robot.urdf_xml, pin.GeometryType.COLLISION, package_dirs=[str(d) for d in robot.search_dirs]
        )
    except (ValueError, RuntimeError):  # meshes that cannot be found: fall back to the links
        geometry = None
    if geometry is not None and geometry.ngeoms:
        geometry_data = pin.GeometryData(geometry)
        pin.updateGeometryPlacements(robot.model, data, geometry, geometry_data)
        probe = coal.Sphere(1e-6)

        def to_geometry(point: np.ndarray) -> float:
            placement = coal.Transform3s(np.eye(3), point)
            gaps = [
                coal.distance(probe, placement, g.geometry, geometry_data.oMg[i], coal.DistanceRequest(), coal.DistanceResult())
                for i, g in enumerate(geometry.geometryObjects)
            ]
            return max(0.0, min(gaps))

        return to_geometry, "collision geometry"
    links = np.array([data.oMf[i].translation for i, f in enumerate(robot.model.frames) if f.type == pin.FrameType.BODY])
    return (lambda point: float(np.min(np.linalg.norm(links - point, axis=1)))), "link origins (no collision geometry)"


def _posture_outside(report: PresetReport, robot: Robot) -> None:
    joints = robot.q_default[robot.nq_base :]
    lower, upper = robot.limits.position_lower, robot.limits.position_upper
    outside = [f"{robot.joint_names[i]} {joints[i]:.3f} not in [{lower[i]:.3f}, {upper[i]:.3f}]"
               for i in np.nonzero((joints < lower - 1e-9) | (joints > upper + 1e-9))[0]]
    if outside:
        report.warnings.append(f"the default posture is outside the enforced limits (clamped at start): {_listing(outside)}")


def _standing(report: PresetReport, preset: Preset, robot: Robot) -> None:
    """The static equilibrium SEIKO starts from, checked independently."""
    _posture_outside(report, robot)
    enabled = [e for e in preset.effectors if e.enabled]
    weight = robot.mass * GRAVITY
    least = sum(e.normal_force[0] for e in enabled)
    if robot.floating_base and least > weight:
        report.warnings.append(
            f"the default contacts' minimum normal forces add up to {least:.1f} N, more than the robot's "
            f"weight ({weight:.1f} N): on flat ground they cannot all be met"
        )
    if robot.floating_base and preset.external_wrench.max_force < 2.0 * weight:
        # A foot's sensor reads the whole weight in single support, more at a touchdown.
        report.warnings.append(
            f"external_wrench.max_force ({preset.external_wrench.max_force:.0f} N) is below twice the robot's "
            f"weight ({weight:.0f} N): a foot's force sensor in single support would be refused as absurd"
        )
    retargeter = Retargeter(preset, robot=robot)
    add = report.summary.append
    on = ", ".join(e.name for e in enabled) or "no contacts"
    if not retargeter.reset():
        add(f"  standing  default posture on {on}: NO static equilibrium ({retargeter.fault})")
        report.warnings.append(
            f"no static equilibrium in the default posture on {on} within the limits ({retargeter.fault}): "
            "SEIKO cannot start; check the posture, the contacts' force bounds and the torque limits"
        )
        return
    checker = FeasibilityChecker(robot, com_margin=preset.support.com_margin)
    samples = retargeter.contact_samples()
    result = checker.check(retargeter.seiko.q, retargeter.seiko.tau, samples, retargeter.base_wrench)
    _standing_lines(report, robot, on, result, retargeter.seiko.tau)


def _bimanual_standing(report: PresetReport, preset: Preset, robot: Robot) -> None:
    """The static grasp of the object the bimanual QP starts from."""
    _posture_outside(report, robot)
    qp = BimanualQP(preset, robot=robot)
    on = f"{preset.bimanual.left} and {preset.bimanual.right} holding {preset.bimanual.object_mass:g} kg"
    if qp.fault:
        report.summary.append(f"  standing  default posture, {on}: NO static grasp ({qp.fault})")
        report.warnings.append(f"no static grasp in the default posture ({qp.fault}): SEIKO cannot start")
        return
    samples = [ContactSample(hand.spec, hand.wrench.copy(), None, None) for hand in qp.hands]
    result = FeasibilityChecker(robot).check(qp.q, qp.tau, samples)
    _standing_lines(report, robot, on, result, qp.tau)


def _standing_lines(report: PresetReport, robot: Robot, on: str, result: FeasibilityReport, tau: np.ndarray) -> None:
    add = report.summary.append
    forces = ", ".join(f"{c.name} {c.normal_force:.1f} N" for c in result.contacts) or "none"
    ratios = np.abs(tau) / robot.limits.torque if robot.nj else np.zeros(0)
    worst = f" ({robot.joint_names[int(ratios.argmax())]})" if robot.nj else ""
    add(f"  standing  default posture on {on}: static equilibrium found")
    add(f"    normal forces {forces}; max torque ratio {result.max_torque_ratio:.3f}{worst}; "
        f"min joint margin {result.min_position_margin:.3f}" +
        (f"; CoM {result.com_margin * 1e3:.0f} mm inside the support polygon" if math.isfinite(result.com_margin) else ""))
    if not result.feasible:
        report.warnings.append(f"the default standing fails the feasibility check: {result.summary()}")
