"""An independent feasibility check of a whole-body reference.

Given a configuration ``q``, joint torques ``τ``, contact wrenches and the contact set, it
recomputes from the model alone (its own Pinocchio data, no QP internals):

- base equilibrium residual ``‖G_b(q) − Σ J_bᵀ λ − w_ext‖`` (floating base; ``w_ext`` a known
  external base wrench) and the consistency of the torques with the joint rows of the static
  equation, ``τ = G_j(q) − Σ J_jᵀ λ``;
- joint position margins to the limits SEIKO enforces, and torque ratios ``|τ_i|/τ_max,i``;
- per contact, the exact physics rather than the QP's polyhedral approximation: no pulling and
  the normal force bound, Coulomb's cone ``‖f_t‖ <= μ_c f_n`` (``μ_c`` = the preset's friction
  safety factor times μ; ratio ``‖f_t‖/(μ_c f_n)``), centre of pressure ``|CoP_x|/X`` and
  ``|CoP_y|/Y`` (planes) and the yaw-torque bounds;
- contact pose drift from the pose stored when the contact was made;
- on flat ground (every contact normal vertical), the centre of mass over the support polygon
  of the contacts as made (the drift check bounds how far they moved since) with at least
  ``com_margin`` to spare (``seiko.support``).

Wrench conventions: planes ``[f; τ]`` in the contact frame; points, the force in world axes.
The robot service calls ``check`` before publishing every reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from seiko.contact import plane_stability_matrix
from seiko.equilibrium import ExternalForces
from seiko.preset import EffectorSpec
from seiko.robot import Robot
from seiko.support import SupportPolygon, is_flat, support_points, support_polygon

@dataclass(frozen=True)
class Tolerances:
    base_residual: float = 0.5  # N and Nm; 0.05 % of Talos's weight
    torque_consistency: float = 0.5  # Nm
    limit: float = 1e-6  # relative slack on torque / position limits
    cone: float = 1e-6  # N, slack on the cone inequalities
    position_drift: float = 1e-4  # m
    orientation_drift: float = 1e-3  # rad
    com_margin: float = 2e-3  # m the CoM may lack of its margin (the QP's linearization of c(q))


@dataclass(frozen=True)
class ContactSample:
    """One enabled contact as published: wrench, frame and where it must stay.

    ``wrench``: plane, local ``[f; τ]`` (6); point, the world force (3). ``rotation`` is the
    point-contact frame ``C`` (world; z = normal). ``normal_force_max`` is the upper bound.
    ``target_position``/``target_rotation``: where the contact was made (``None`` for a contact
    that moves by design, like a grasp: no drift check).
    """

    spec: EffectorSpec
    wrench: np.ndarray
    target_position: np.ndarray | None
    target_rotation: np.ndarray | None
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    normal_force_max: float | None = None


@dataclass
class ContactMargins:
    name: str
    normal_force: float
    friction_ratio: float
    cop_ratio: float  # max of the two CoP ratios (planes; 0 for points)
    cone_violation: float  # max amount by which a cone row is violated (<= 0 when inside)
    position_drift: float
    orientation_drift: float


@dataclass
class FeasibilityReport:
    feasible: bool
    base_residual: float
    torque_consistency: float
    max_torque_ratio: float
    min_position_margin: float  # rad; negative when a joint is outside its limits
    contacts: list[ContactMargins]
    violations: list[str]
    com_margin: float = np.inf  # m, the CoM's distance inside the support polygon (+inf off flat ground)

    def summary(self) -> str:
        return "feasible" if self.feasible else "; ".join(self.violations)


@dataclass
class WorstMargins:
    """The worst value of each margin over a run of reports (a run's summary)."""

    base_residual: float = 0.0
    torque_ratio: float = 0.0
    friction_ratio: float = 0.0
    cop_ratio: float = 0.0
    position_margin: float = np.inf  # rad, the smallest
    contact_drift: float = 0.0  # m
    com_margin: float = np.inf  # m, the smallest (+inf if never on flat ground)

    def add(self, report: FeasibilityReport) -> None:
        self.com_margin = min(self.com_margin, report.com_margin)
        self.base_residual = max(self.base_residual, report.base_residual)
        self.torque_ratio = max(self.torque_ratio, report.max_torque_ratio)
        self.position_margin = min(self.position_margin, report.min_position_margin)
        for contact in report.contacts:
            self.friction_ratio = max(self.friction_ratio, contact.friction_ratio)
            self.cop_ratio = max(self.cop_ratio, contact.cop_ratio)
            self.contact_drift = max(self.contact_drift, contact.position_drift)


class FeasibilityChecker:
    """Checks references of one robot; keeps its own Pinocchio data."""

    def __init__(self, robot: Robot, tolerances: Tolerances = Tolerances(), com_margin: float = 0.0) -> None:
        """``com_margin``: the preset's ``support.com_margin`` (m) the CoM must keep on flat ground."""
        self.robot = robot
        self.com_margin = com_margin
        self.model = robot.model
        self.data = robot.model.createData()
        self.tolerances = tolerances
        self._matrices: dict[str, np.ndarray] = {}
        self._frame_ids: dict[str, int] = {}
        self._fext = ExternalForces(self.model)
        self._polygon: tuple[tuple, SupportPolygon] | None = None

    def check(
        self, q: np.ndarray, tau: np.ndarray, contacts: list[ContactSample], base_wrench: np.ndarray | None = None
    ) -> FeasibilityReport:
        """``base_wrench``: the known external wrench on the base (world ``[f; τ]``, torque about
        the base origin) that the reference balances, if any."""
        robot, model, data, tol = self.robot, self.model, self.data, self.tolerances
        violations: list[str] = []
        if q.shape != (robot.nq,) or tau.shape != (robot.nj,) or not (np.isfinite(q).all() and np.isfinite(tau).all()):
            return FeasibilityReport(False, np.inf, np.inf, np.inf, -np.inf, [], ["malformed q or tau"])
        pin.framesForwardKinematics(model, data, q)
        margins: list[ContactMargins] = []
        supports: list[tuple[EffectorSpec, np.ndarray, np.ndarray]] = []
        self._fext.clear()
        for contact in contacts:
            spec = contact.spec
            frame = self._frame_ids.get(spec.frame)
            if frame is None:
                frame = self._frame_ids[spec.frame] = robot.frame_id(spec.frame)
            placement = data.oMf[frame]
            wrench = np.asarray(contact.wrench, dtype=float)
            if spec.is_plane:
                self._fext.add_local(frame, wrench)
                local = wrench
            else:
                self._fext.add_local(frame, placement.rotation.T @ wrench)
                local = contact.rotation.T @ wrench
            margins.append(self._contact_margins(contact, local, placement, violations))
            supports.append(self._support_pose(contact, placement))
        com_margin = self._com_margin(q, supports, violations)
        if base_wrench is not None and robot.floating_base and np.any(base_wrench):
            if base_wrench.shape != (6,) or not np.all(np.isfinite(base_wrench)):
                return FeasibilityReport(False, np.inf, np.inf, np.inf, -np.inf, [], ["malformed base wrench"])
            self._fext.add_world_at_joint(1, data.oMi[1].rotation, np.asarray(base_wrench, dtype=float))
        # r = G(q) − Σ Jᵀλ over all nv rows, by one recursive pass (RNEA with v = a = 0).
        residual = pin.computeStaticTorque(model, data, q, self._fext.fext)
        nb = robot.nv_base
        base = float(abs(residual[:nb]).max()) if nb else 0.0
        consistency = float(abs(residual[nb:] - tau).max()) if robot.nj else 0.0
        if base > tol.base_residual:
            violations.append(f"base equilibrium residual {base:.3g} > {tol.base_residual}")
        if consistency > tol.torque_consistency:
            violations.append(f"torques inconsistent with equilibrium by {consistency:.3g} Nm")
        limits = robot.limits
        ratios = np.abs(tau) / limits.torque
        worst = int(ratios.argmax()) if robot.nj else 0
        max_ratio = float(ratios[worst]) if robot.nj else 0.0
        if max_ratio > 1.0 + tol.limit:
            violations.append(f"torque {robot.joint_names[worst]} at {max_ratio:.4f} of its limit")
        joints = q[robot.nq_base :]
        slack = tol.limit * (limits.position_upper - limits.position_lower)
        margin = np.minimum(joints - limits.position_lower, limits.position_upper - joints)
        worst = int((margin + slack).argmin()) if robot.nj else 0
        min_margin = float(margin[worst]) if robot.nj else 0.0
        if robot.nj and margin[worst] + slack[worst] < 0.0:
            violations.append(f"joint {robot.joint_names[worst]} outside its limits by {-min_margin:.3g} rad")
        return FeasibilityReport(
            feasible=not violations,
            base_residual=base,
            torque_consistency=consistency,
            max_torque_ratio=max_ratio,
            min_position_margin=min_margin,
            contacts=margins,
            violations=violations,
            com_margin=com_margin,
        )

    def _com_margin(
        self, q: np.ndarray, supports: list[tuple[EffectorSpec, np.ndarray, np.ndarray]], violations: list[str]
    ) -> float:
        """The CoM's margin (m) in the support polygon; +inf off flat ground or for a fixed base."""
        if not self.robot.floating_base or not supports or not is_flat([rotation[:, 2] for _, _, rotation in supports]):
            return np.inf
        com = pin.centerOfMass(self.model, self.data, q, False)
        margin = self._support_polygon(supports).margin(com)
        if margin < self.com_margin - self.tolerances.com_margin:
            violations.append(
                f"centre of mass {margin * 1e3:.1f} mm inside the support polygon, "
                f"less than the {self.com_margin * 1e3:.0f} mm margin"
            )
        return margin

    @staticmethod
    def _support_pose(contact: ContactSample, placement: pin.SE3) -> tuple[EffectorSpec, np.ndarray, np.ndarray]:
        """Where a contact supports the robot: as made when the sample says where (the drift
        check bounds the difference), else where its frame is."""
        spec = contact.spec
        position = placement.translation if contact.target_position is None else contact.target_position
        if not spec.is_plane:
            return spec, position, contact.rotation
        return spec, position, placement.rotation if contact.target_rotation is None else contact.target_rotation

    def _support_polygon(self, supports: list[tuple[EffectorSpec, np.ndarray, np.ndarray]]) -> SupportPolygon:
        """The polygon of ``supports``, rebuilt only when they change (contacts made as they
        stand keep theirs from tick to tick)."""
        key = tuple((spec.name, np.asarray(p, dtype=float).tobytes(), np.asarray(r, dtype=float).tobytes()) for spec, p, r in supports)
        if self._polygon is None or self._polygon[0] != key:
            self._polygon = (key, support_polygon(support_points(supports)))
        return self._polygon[1]

    def _contact_margins(
        self, contact: ContactSample, local: np.ndarray, placement: pin.SE3, violations: list[str]
    ) -> ContactMargins:
        """Exact contact physics on the wrench: no pulling, Coulomb's cone ``‖f_t‖ <= μ_c f_n``
        (``μ_c`` = safety factor · μ, not the QP's pyramid), the CoP inside its rectangle, the
        yaw torque within the wrench cone of a rectangle of Coulomb corners (the closed form of
        the pyramid circumscribing the cone: a necessary condition)."""
        spec, tol = contact.spec, self.tolerances
        fn = float(local[2])
        mu = spec.coulomb_friction
        tangential = math.hypot(local[0], local[1])
        excess = [-fn, tangential - mu * fn]
        cop_ratio = 0.0
        if spec.is_plane:
            matrix = self._matrices.get(spec.name)
            if matrix is None:
                matrix = self._matrices[spec.name] = plane_stability_matrix(mu, *spec.cop_half_size)
            # Rows 5..16: the CoP rectangle and the yaw-torque bounds, each ">= 0".
            excess.append(-float((matrix[5:] @ local).min()))
            if fn > 1e-9:
                half_x, half_y = spec.cop_half_size
                cop_ratio = max(abs(local[4]) / (half_x * fn), abs(local[3]) / (half_y * fn))
        cone_violation = max(excess)
        f_max = contact.normal_force_max if contact.normal_force_max is not None else spec.normal_force[1]
        if fn < -tol.cone:
            violations.append(f"{spec.name}: pulling on its contact ({fn:.3g} N)")
        elif tangential - mu * fn > tol.cone:
            violations.append(
                f"{spec.name}: friction force {tangential:.3g} N outside Coulomb's cone "
                f"(mu_c {mu:.3g} x {fn:.3g} N = {mu * fn:.3g} N)"
            )
        elif cone_violation > tol.cone:
            violations.append(f"{spec.name}: CoP or yaw torque outside the contact's wrench cone by {cone_violation:.3g}")
        if fn > f_max * (1.0 + tol.limit) + tol.cone:
            violations.append(f"{spec.name}: normal force {fn:.1f} N above {f_max:.1f} N")
        friction_ratio = tangential / (mu * fn) if fn > 1e-9 else (0.0 if tangential < 1e-9 else np.inf)
        position_drift = orientation_drift = 0.0
        if contact.target_position is not None:
            offset = placement.translation - contact.target_position
            position_drift = math.sqrt(offset @ offset)
        if contact.target_rotation is not None and spec.is_plane:
            turn = pin.log3(contact.target_rotation @ placement.rotation.T)
            orientation_drift = math.sqrt(turn @ turn)
        if position_drift > tol.position_drift:
            violations.append(f"{spec.name}: contact moved {position_drift * 1e3:.2f} mm")
        if orientation_drift > tol.orientation_drift:
            violations.append(f"{spec.name}: contact rotated {orientation_drift:.2g} rad")
        return ContactMargins(
            spec.name, fn, float(friction_ratio), float(cop_ratio), cone_violation, position_drift, orientation_drift
        )
