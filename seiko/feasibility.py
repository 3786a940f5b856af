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
The robot service calls ``check`` before publishing every reference. The numbers come from the
compiled kernel ``seiko._feasibility`` (the same quantities, in one pass over the model); the
verdict, the tolerances and the messages are here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pinocchio  # noqa: F401 - first: the kernel links the libraries its import loads

from seiko._feasibility import CONTACT_FIELDS, SUMMARY_FIELDS, Checker
from seiko.contact import plane_stability_matrix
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
    """Checks references of one robot; keeps its own Pinocchio data.

    The numbers come from the compiled kernel ``seiko._feasibility`` (from the model alone,
    nothing of the QP's terms); the verdict and its words are made here.
    """

    def __init__(self, robot: Robot, tolerances: Tolerances = Tolerances(), com_margin: float = 0.0) -> None:
        """``com_margin``: the preset's ``support.com_margin`` (m) the CoM must keep on flat ground."""
        self.robot = robot
        self.com_margin = com_margin
        self.model = robot.model
        self.data = robot.model.createData()
        self.tolerances = tolerances
        limits = robot.limits
        self._kernel = Checker(
            self.model, robot.nq_base, robot.nv_base, limits.torque, limits.position_lower, limits.position_upper,
            tolerances.limit,
        )
        self._kinds: dict[str, int] = {}
        self._polygon: tuple[tuple, SupportPolygon] | None = None

    def _kind(self, spec: EffectorSpec) -> int:
        """The kernel's index of a contact kind, registered on first use."""
        kind = self._kinds.get(spec.name)
        if kind is None:
            mu = spec.coulomb_friction
            half_x, half_y = spec.cop_half_size if spec.is_plane else (0.0, 0.0)
            # Rows 5..16 of the plane's stability matrix: the CoP rectangle and the yaw-torque bounds.
            rows = plane_stability_matrix(mu, half_x, half_y)[5:].copy() if spec.is_plane else _NO_ROWS
            kind = self._kinds[spec.name] = self._kernel.add_kind(
                self.robot.frame_id(spec.frame), spec.is_plane, mu, half_x, half_y, rows
            )
        return kind

    def check(
        self, q: np.ndarray, tau: np.ndarray, contacts: list[ContactSample], base_wrench: np.ndarray | None = None
    ) -> FeasibilityReport:
        """``base_wrench``: the known external wrench on the base (world ``[f; τ]``, torque about
        the base origin) that the reference balances, if any."""
        robot, tol = self.robot, self.tolerances
        violations: list[str] = []
        if q.shape != (robot.nq,) or tau.shape != (robot.nj,) or not math.isfinite(q @ q + tau @ tau):  # NaN, ±inf propagate
            return FeasibilityReport(False, np.inf, np.inf, np.inf, -np.inf, [], ["malformed q or tau"])
        external = _NO_WRENCH
        if base_wrench is not None and robot.floating_base and any(np.ravel(base_wrench).tolist()):
            if base_wrench.shape != (6,) or not np.all(np.isfinite(base_wrench)):
                return FeasibilityReport(False, np.inf, np.inf, np.inf, -np.inf, [], ["malformed base wrench"])
            external = np.asarray(base_wrench, dtype=float)
        kernel = self._kernel
        numbers = np.empty((len(contacts), CONTACT_FIELDS))
        summary = np.empty(SUMMARY_FIELDS)
        kernel.begin(self.data, q)
        for contact, row in zip(contacts, numbers):
            try:
                kernel.contact(
                    self._kind(contact.spec), np.asarray(contact.wrench, dtype=float), contact.rotation,
                    _NO_POSITION if contact.target_position is None else np.asarray(contact.target_position, dtype=float),
                    _NO_ROTATION if contact.target_rotation is None else np.asarray(contact.target_rotation, dtype=float),
                    row,
                )
            except (ValueError, TypeError) as error:  # the kernel checks sizes and finiteness
                return FeasibilityReport(False, np.inf, np.inf, np.inf, -np.inf, [], [f"malformed contact {contact.spec.name}: {error}"])
        kernel.finish(q, tau, external, summary)
        margins = [self._contact_margins(contact, row, violations) for contact, row in zip(contacts, numbers)]
        supports = [(c.spec, row[6:9], row[9:].reshape(3, 3)) for c, row in zip(contacts, numbers)]
        com_margin = self._com_margin(summary[7:], supports, violations)
        base, consistency, max_ratio, min_margin = (float(summary[i]) for i in (0, 1, 2, 4))
        if base > tol.base_residual:
            violations.append(f"base equilibrium residual {base:.3g} > {tol.base_residual}")
        if consistency > tol.torque_consistency:
            violations.append(f"torques inconsistent with equilibrium by {consistency:.3g} Nm")
        if max_ratio > 1.0 + tol.limit:
            violations.append(f"torque {robot.joint_names[int(summary[3])]} at {max_ratio:.4f} of its limit")
        if robot.nj and summary[6] < 0.0:  # the margin with the slack of tol.limit
            violations.append(f"joint {robot.joint_names[int(summary[5])]} outside its limits by {-min_margin:.3g} rad")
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
        self, com: np.ndarray, supports: list[tuple[EffectorSpec, np.ndarray, np.ndarray]], violations: list[str]
    ) -> float:
        """The CoM's margin (m) in the support polygon; +inf off flat ground or for a fixed base."""
        if not self.robot.floating_base or not supports or not is_flat([rotation[:, 2] for _, _, rotation in supports]):
            return np.inf
        margin = self._support_polygon(supports).margin(com)
        if margin < self.com_margin - self.tolerances.com_margin:
            violations.append(
                f"centre of mass {margin * 1e3:.1f} mm inside the support polygon, "
                f"less than the {self.com_margin * 1e3:.0f} mm margin"
            )
        return margin

    def _support_polygon(self, supports: list[tuple[EffectorSpec, np.ndarray, np.ndarray]]) -> SupportPolygon:
        """The polygon of ``supports``, rebuilt only when they change (contacts made as they
        stand keep theirs from tick to tick)."""
        key = tuple((spec.name, p.tobytes(), r.tobytes()) for spec, p, r in supports)
        if self._polygon is None or self._polygon[0] != key:
            self._polygon = (key, support_polygon(support_points(supports)))
        return self._polygon[1]

    def _contact_margins(self, contact: ContactSample, numbers: np.ndarray, violations: list[str]) -> ContactMargins:
        """Exact contact physics on the wrench: no pulling, Coulomb's cone ``‖f_t‖ <= μ_c f_n``
        (``μ_c`` = safety factor · μ, not the QP's pyramid), the CoP inside its rectangle, the
        yaw torque within the wrench cone of a rectangle of Coulomb corners (the closed form of
        the pyramid circumscribing the cone: a necessary condition); the drift from where the
        contact was made. ``numbers``: the kernel's fields for this contact (CONTACT_FIELDS)."""
        spec, tol = contact.spec, self.tolerances
        fn, tangential, cone_violation, cop_ratio, position_drift, orientation_drift = numbers[:6].tolist()
        mu = spec.coulomb_friction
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
        if position_drift > tol.position_drift:
            violations.append(f"{spec.name}: contact moved {position_drift * 1e3:.2f} mm")
        if orientation_drift > tol.orientation_drift:
            violations.append(f"{spec.name}: contact rotated {orientation_drift:.2g} rad")
        return ContactMargins(
            spec.name, fn, float(friction_ratio), cop_ratio, cone_violation, position_drift, orientation_drift
        )


_NO_ROWS = np.zeros((0, 6))
_NO_WRENCH = np.zeros(0)
_NO_POSITION = np.zeros(0)
_NO_ROTATION = np.zeros((0, 0))
