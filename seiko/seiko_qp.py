"""One SEIKO step: the retargeting QP over joint velocities and contact-wrench rates (§1–§4).

The QP is linearized around SEIKO's *own* integrated state (q, λ), not around measurements: a
real-time-iteration SQP with one QP per control step (``seiko.linearization``: the variables
``x = [v, λ̇_c…]`` and ``r(q⁺, λ⁺) ≈ r0 + dt·E x``). It is a composition of named terms, stacked
by ``seiko.qp_layout``:

- tasks (``seiko.tasks``, §3.2): centroidal momentum; the 6D pose of every free effector; the
  orientation of enabled points; the predicted joint torques; joint velocity and posture; the
  contact wrenches (their targets and weights from contact switching); while contacts unload,
  the CoM over the support that will remain; and any task added with ``add_task``;
- limits (``seiko.limits``, §3.3–§3.4): enabled contacts hold their pose; the floating base is
  in equilibrium; joint position (a barrier: joints decelerate into their limits), velocity and
  torque limits; each contact's stability cone and wrench-rate limits; and on flat ground the
  CoM's margin inside the support polygon (of every enabled contact and, while some unload, of
  those that will remain).

``solve`` builds and solves the QP without changing the state; ``integrate`` applies a
(possibly scaled) solution. The bimanual variant (``seiko.bimanual``) is another composition of
the same blocks.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from seiko.contact import EffectorState
from seiko.limits import (
    BaseEquilibrium,
    ContactHold,
    ContactStability,
    JointPositionBarrier,
    JointTorqueLimit,
    JointVelocityLimit,
    SupportPolygonLimit,
    WrenchRateLimit,
)
from seiko.linearization import Linearization, Linearizer, Variables
from seiko.preset import EffectorSpec, SupportSpec, Weights
from seiko.qp_layout import QPLayout
from seiko.qp_problem import QPProblem, QPSolution, QPStatus
from seiko.robot import Robot
from seiko.solvers import QPSolver, make_solver
from seiko.support import SupportPolygon, is_flat, support_points, support_polygon
from seiko.tasks import (
    CentreOfMassTask,
    EffectorPoseTask,
    JointTorqueTask,
    JointVelocityTask,
    MomentumTask,
    PointOrientationTask,
    PostureTask,
    Task,
    WrenchTask,
)


def contact_frame(normal: tuple[float, float, float] | None, rotation: np.ndarray) -> np.ndarray:
    """A point-contact frame C (world): z along ``normal``, x as close as possible to the x axis
    of ``rotation`` (the effector frame). Without a normal, C is the effector frame itself."""
    if normal is None:
        return rotation.copy()
    z = np.asarray(normal, dtype=float)
    z = z / np.linalg.norm(z)
    for axis in (rotation[:, 0], rotation[:, 1], np.eye(3)[0], np.eye(3)[1]):
        x = axis - (axis @ z) * z
        if np.linalg.norm(x) > 1e-3:
            break
    x = x / np.linalg.norm(x)
    return np.column_stack((x, np.cross(z, x), z))


@dataclass
class StepTimings:
    """Wall time (s) of the parts of one step."""

    model: float = 0.0  # Pinocchio: kinematics, Jacobians, equilibrium and derivatives
    assembly: float = 0.0  # building the QP matrices
    solve: float = 0.0  # the QP solver


@dataclass
class StepResult:
    ok: bool
    status: QPStatus
    message: str = ""
    iterations: int = 0
    timings: StepTimings = field(default_factory=StepTimings)


@dataclass
class _Support:
    """The support polygons of one contact set (flat ground only)."""

    polygons: list[SupportPolygon]
    remaining: SupportPolygon | None  # the contacts that stay once the releasing ones go


@dataclass
class _Prepared:
    """The state-dependent part of a QP, valid while ``key`` is the state's."""

    key: tuple
    lin: Linearization
    model_time: float
    assembly_time: float


class SeikoQP:
    """SEIKO's internal state and its one-QP-per-step update.

    State (kept between steps): the configuration ``q``, the last velocity ``v``, the state
    wrench of every enabled contact (``effectors[name].wrench``) and the joint torques ``tau``.
    """

    def __init__(
        self,
        robot: Robot,
        effectors: tuple[EffectorSpec, ...],
        weights: Weights,
        solver: QPSolver | str = "daqp",
        support: SupportSpec = SupportSpec(),
    ) -> None:
        self.robot = robot
        self.model = robot.model
        self.data = robot.data
        self.solver = make_solver(solver) if isinstance(solver, str) else solver
        self.effectors: dict[str, EffectorState] = {
            spec.name: EffectorState(spec, robot.frame_id(spec.frame)) for spec in effectors
        }
        self.nv, self.nj, self.nb = robot.nv, robot.nj, robot.nv_base
        self.q = robot.q_default.copy()
        self.v = np.zeros(self.nv)
        self.tau = np.zeros(self.nj)
        self.posture_target = robot.joints(self.q).copy()
        self.base_residual = np.zeros(self.nb)
        # A known external wrench on the base [f; τ] (world axes, torque about the base origin).
        self.base_wrench = np.zeros(6)
        # Debug / comparison switches. Plain IK = both on: contacts held and targets tracked, but
        # no balance, torque, joint-limit or contact-stability constraint (NOT safe on a robot).
        self.disable_inequalities = False
        self.disable_equilibrium = False
        self.joint_limit_gain = 0.1  # the barrier of seiko.limits.JointPositionBarrier

        limits = robot.limits
        self.q_lower, self.q_upper = limits.position_lower, limits.position_upper
        self.v_max, self.tau_max = limits.velocity, limits.torque
        self.weights = weights
        self.w_torque = np.full(self.nj, weights.torque)
        for name, value in weights.torque_per_joint.items():
            self.w_torque[robot.joint_index(name)] = value
        self.com_margin = support.com_margin
        self.support_spec = support
        self.support_gain = 0.1  # as the joint-limit barrier: a step covers 1/10 of the room left
        self.mass = pin.computeTotalMass(self.model)
        self.com = np.zeros(3)
        self.user_tasks: list[Task] = []

        self._layout: QPLayout | None = None
        self._linearizer: Linearizer | None = None
        self._layout_dt = 0.0
        self._support = _Support([], None)
        self._prepared: _Prepared | None = None
        self._x = np.zeros(self.nv)
        self.last_solution: QPSolution | None = None
        self._lin: Linearization | None = None
        # The effector poses of the last kinematics computed on ``data``: the prepared
        # linearization's (its kernel fills both), None after ``update_kinematics``.
        self._poses: dict[int, tuple[np.ndarray, np.ndarray]] | None = None
        self.update_kinematics()

    # --- state access -----------------------------------------------------------------------

    @property
    def contacts(self) -> list[EffectorState]:
        """Enabled contacts, in effector order (the order of their QP variables)."""
        if self._layout is not None:
            return list(self._layout.variables.contacts)
        return [e for e in self.effectors.values() if e.enabled]

    def update_kinematics(self) -> None:
        """Frame placements and joint Jacobians at the current ``q``."""
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)
        self._poses = None

    def effector_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of an effector frame at the last kinematics computed
        (``prepare`` or ``update_kinematics``: the current ``q`` in a step's course)."""
        frame = self.effectors[name].frame_id
        if self._poses is not None:
            # The kernel's copies: a fifth of the time of reading them back from pin.Data.
            position, rotation = self._poses[frame]
            return position.copy(), rotation.copy()
        placement = self.data.oMf[frame]
        return placement.translation.copy(), placement.rotation.copy()

    def set_plain_ik(self, on: bool) -> None:
        """IK without feasibility: a baseline to compare SEIKO against, never for a robot."""
        self.disable_inequalities = self.disable_equilibrium = on
        self._layout = None
        self.solver.reset()

    def add_task(self, task: Task) -> None:
        """A task of your own (``seiko.tasks.Task``), part of every QP from the next step on."""
        self.user_tasks.append(task)
        self._layout = None

    def set_contact(self, name: str, enabled: bool) -> None:
        """Add or remove an effector's force variables (``toggleContact``, §7.3).

        Enabling stores the current pose as the contact target (planes: position and
        orientation; points: position) and starts from a zero state wrench.
        """
        effector = self.effectors[name]
        if effector.enabled == enabled:
            return
        position, rotation = self.effector_pose(name)
        effector.target_position = position
        if effector.is_plane:
            effector.target_rotation = rotation
        elif enabled:
            effector.contact_rotation = contact_frame(effector.spec.normal, rotation)
        effector.enabled = enabled
        effector.wrench[:] = 0.0
        self._layout = None
        self.solver.reset()

    def set_releasing(self, name: str, releasing: bool) -> None:
        """Mark an enabled contact as being unloaded for release (or no longer): from now on the
        balance margins are kept without it (see the module docstring)."""
        effector = self.effectors[name]
        if effector.releasing != releasing:
            effector.releasing = releasing
            self._layout = None

    def release_margin(self) -> float:
        """The CoM's margin (m) in the support that remains once the releasing contacts go,
        at the last prepared state; +inf where it does not apply (no polygon to keep)."""
        remaining = self._support.remaining
        return remaining.margin(self.com) if remaining is not None else np.inf

    def support_margin(self) -> float:
        """The CoM's margin (m) in the support polygon of every enabled contact; +inf off flat ground."""
        polygons = self._support.polygons
        return polygons[0].margin(self.com) if polygons else np.inf

    # --- the composition --------------------------------------------------------------------

    def _support_polygons(self, contacts: list[EffectorState]) -> _Support:
        """The polygons whose margin the QP keeps: every enabled contact's, and, while some
        unload, the remaining contacts'. None of them off flat ground or for a fixed base."""
        if not self.nb or self.disable_inequalities or not contacts:
            return _Support([], None)
        poses = [c.support_pose() for c in contacts]
        if not is_flat([rotation[:, 2] for _, _, rotation in poses]):
            return _Support([], None)
        polygons = [support_polygon(support_points(poses))]
        remaining = [c.support_pose() for c in contacts if not c.releasing]
        pull = None
        if remaining and len(remaining) < len(contacts):
            pull = support_polygon(support_points(remaining))
            polygons.append(pull)
        return _Support(polygons, pull)

    def compose(self) -> QPLayout:
        """The tasks and limits of the current contact set (see the module docstring)."""
        robot, weights = self.robot, self.weights
        contacts = [e for e in self.effectors.values() if e.enabled]
        free = [e for e in self.effectors.values() if not e.enabled]
        variables = Variables.of(self.nv, self.nb, contacts)
        self._support = self._support_polygons(contacts)
        tasks: list[Task] = [MomentumTask(weights.momentum_linear, weights.momentum_angular)] if self.nb else []
        tasks += [EffectorPoseTask(e) for e in free]
        tasks += [PointOrientationTask(c) for c in contacts if not c.is_plane]
        remaining = self._support.remaining
        if remaining is not None:
            # A little beyond the margin, so that the release condition is met, not approached.
            goal_margin = self.com_margin + 0.003
            tasks.append(CentreOfMassTask(
                self.support_spec.com_pull_weight, self.support_spec.com_pull_speed,
                lambda lin: remaining.nearest_inside(lin.com, goal_margin),
            ))
        tasks += self.user_tasks
        tasks.append(JointTorqueTask(self.w_torque))
        diagonal = [
            JointVelocityTask(weights.velocity),
            PostureTask(weights.posture, weights.posture_clamp, lambda: self.posture_target, robot.nq_base),
            *(WrenchTask(c) for c in contacts),
        ]
        equalities = [ContactHold(c) for c in contacts]
        if self.nb and not self.disable_equilibrium:
            equalities.append(BaseEquilibrium())
        inequalities, bounds = [], []
        if not self.disable_inequalities:
            inequalities = [JointTorqueLimit(self.tau_max, robot.joint_names), *(ContactStability(c) for c in contacts)]
            names = ["support", "remaining_support"]
            inequalities += [
                SupportPolygonLimit(p, self.com_margin, self.support_gain, names[i])
                for i, p in enumerate(self._support.polygons)
            ]
            bounds = [
                JointPositionBarrier(self.q_lower, self.q_upper, robot.nq_base, robot.joint_names, self.joint_limit_gain),
                JointVelocityLimit(self.v_max, robot.joint_names),
                *(WrenchRateLimit(c) for c in contacts),
            ]
        return QPLayout(variables, tasks, diagonal, equalities, inequalities, bounds)

    def _structure(self, dt: float) -> QPLayout:
        """The layout of the current contact set, rebuilt only when it (or dt) changes."""
        if self._layout is None or self._layout_dt != dt:
            self._layout = self.compose()
            self._layout_dt = dt
            self._prepared = None
            self._linearizer = Linearizer(self.model, self.effectors, self._layout.variables, self.mass, momentum=bool(self.nb))
            contacts = self._layout.variables.contacts
            self._step_limit = np.concatenate([np.full(self.nb, np.inf), self.v_max, *(c.rate_limits() for c in contacts)])
            self._step_floor = -self._step_limit
        return self._layout

    # --- the step ---------------------------------------------------------------------------

    def prepare(self, dt: float) -> None:
        """The part of the next QP that depends on the state (q, λ, contact set) alone.

        Kinematics, Jacobians, the equilibrium residual and its derivative, the dense cost
        Hessian, the equalities and the inequality matrices do not depend on the targets: a
        control loop computes them right after publishing a reference, off the path from the
        operator's command to the next reference. ``build`` reuses them while the state is
        unchanged and recomputes them otherwise.
        """
        t0 = time.perf_counter()
        layout = self._structure(dt)
        lin = self._linearizer(self.data, self.q, dt, self.base_wrench if self.nb else None)
        self.com, self._poses = lin.com, lin.poses
        t1 = time.perf_counter()
        layout.prepare(lin)
        self._prepared = _Prepared(self._state_key(dt), lin, t1 - t0, time.perf_counter() - t1)

    def _state_key(self, dt: float) -> tuple:
        wrenches = b"".join(c.wrench.tobytes() for c in self.contacts)
        return (dt, id(self._layout), self.q.tobytes(), wrenches, self.base_wrench.tobytes())

    def build(self, dt: float) -> QPProblem:
        """The QP of the current state and targets (``prepare`` runs first if it is stale)."""
        layout = self._structure(dt)
        prepared = self._prepared
        if prepared is None or prepared.key != self._state_key(dt):
            self.prepare(dt)
            prepared = self._prepared
        t0 = time.perf_counter()
        lin = self._lin = prepared.lin
        self.base_residual = lin.r0[: self.nb].copy()
        problem = layout.build(lin, inequalities=not self.disable_inequalities)
        self._timing_model = prepared.model_time
        self._timing_assembly = prepared.assembly_time + time.perf_counter() - t0
        # Timings are those of the step's own prepare; a prepare done ahead counts only once.
        prepared.model_time = prepared.assembly_time = 0.0
        return problem

    def solve(self, dt: float) -> StepResult:
        """Build and solve the QP of the current state; the state itself is not changed.

        On success the clamped solution is kept for ``integrate``. On failure the previous
        state stays valid and nothing is kept (the caller holds the last feasible reference).
        """
        problem = self.build(dt)
        t0 = time.perf_counter()
        solution = self.solver.solve(problem)
        timings = StepTimings(self._timing_model, self._timing_assembly, time.perf_counter() - t0)
        self.last_solution = solution
        if not solution.ok:
            self._x = np.zeros(problem.n)
            return StepResult(False, solution.status, solution.message, solution.iterations, timings)
        # The QP already enforces the joint velocity and wrench rate limits up to its tolerance;
        # clamp so that the integrated state never leaves them by a rounding error.
        self._x = np.minimum(np.maximum(solution.x, self._step_floor), self._step_limit)
        return StepResult(True, solution.status, solution.message, solution.iterations, timings)

    def integrate(self, dt: float, scale: float = 1.0) -> None:
        """Apply the last solution, scaled by ``scale`` (the start-up fade-in), over ``dt``.

        ``q ← q ⊕ dt·v`` then joints clamped into their limits; ``λ ← λ + dt·λ̇``;
        ``τ ← r0_j + dt·E_j x`` (the predicted static torque of the new state).
        """
        layout, lin = self._layout, self._lin
        if layout is None or lin is None or self._x.shape[0] != layout.variables.n:
            return  # nothing solved since the contact set changed
        x = self._x * scale if scale != 1.0 else self._x
        self.v = x[: self.nv].copy()
        step = dt * x  # dt·[v; λ̇]
        self.q = pin.integrate(self.model, self.q, step[: self.nv])
        joints = self.q[self.robot.nq_base :]
        np.minimum(np.maximum(joints, self.q_lower, out=joints), self.q_upper, out=joints)
        for contact, columns in zip(layout.variables.contacts, layout.variables.slices):
            contact.wrench += step[columns]
        self.tau = lin.r0_joint + lin.E_joint.dot(step)

    def state_is_finite(self) -> bool:
        """Whether q, v, τ and every contact wrench are finite numbers."""
        # A sum of squares: NaN and ±inf propagate (an overflow, beyond 1e154, errs safe). One
        # dot per part: cheaper than joining them (and ndarray.dot than @, by 0.6 µs a call).
        total = self.q.dot(self.q) + self.v.dot(self.v) + self.tau.dot(self.tau) + self.base_wrench.dot(self.base_wrench)
        for contact in self.contacts:
            total += contact.wrench.dot(contact.wrench)
        return math.isfinite(total)

    def hold(self) -> None:
        """Stop: zero velocity, the state (q, λ, τ) unchanged."""
        self.v = np.zeros(self.nv)
        self._x = np.zeros_like(self._x)

    # --- outputs ----------------------------------------------------------------------------

    @property
    def linearization(self) -> Linearization | None:
        """The terms of the last prepared state (what every task and limit reads)."""
        return self._prepared.lin if self._prepared is not None else None

    @property
    def layout(self) -> QPLayout:
        """The composition of the current contact set."""
        return self._structure(self._layout_dt or 0.002)

    @property
    def solution_x(self) -> np.ndarray:
        return self._x

    def ahead_joint_positions(self, dt_ahead: float) -> np.ndarray:
        """``q_j + dt_ahead·v_j``: the position command sent slightly into the future."""
        return self.q[self.robot.nq_base :] + dt_ahead * self.v[self.nb :]

    def active_constraints(self, tolerance: float = 1e-9) -> list[str]:
        """Names of the constraints the last solution holds active, from the solver's duals:
        ``torque/<joint>``, ``<contact>/<cone row>``, ``support/edge_<i>``, and for the bounds
        ``position/<joint>`` or ``velocity/<joint>`` after whichever limit set the bound,
        ``rate/<contact>``."""
        solution = self.last_solution
        if solution is None or not solution.ok or self._layout is None or self._lin is None:
            return []
        return self._layout.active(self._lin, solution, tolerance)
