"""One SEIKO step: the retargeting QP over joint velocities and contact-wrench rates (§1–§4).

Decision variables (velocity form)::

    x = [ v ∈ R^nv,  λ̇_c for each enabled contact (6 per plane, 3 per point), in effector order ]

The QP is linearized around SEIKO's *own* integrated state (q, λ), not around measurements: a
real-time-iteration SQP with one QP per control step. The current residuals enter the right-hand
sides ("bias" terms) so that linearization drift is undone at the next step.

Linearized static equilibrium (``seiko.equilibrium``), with q⁺ = q ⊕ dt·v and λ⁺ = λ + dt·λ̇::

    r(q⁺, λ⁺) ≈ r0 + dt·E x,   E = [ D | −J^L_c1ᵀ | … | −J^W_ck,linᵀ C_ck | … ]

whose base rows must vanish and whose joint rows are the predicted torques τ⁺ = r0_j + dt·E_j x.

Costs, each ½ w ‖A x − b‖² (§3.2): centroidal momentum; joint velocity; posture
``clamp(q_ref − q_j)/dt``; 6D pose of every free effector ``[clampNorm(p_t − p);
clampNorm(log3(R_t Rᵀ))]/dt`` with LOCAL_WORLD_ALIGNED Jacobian rows ``[lin; ang]``;
orientation of enabled points; joint torques ``E_j x = −r0_j/dt``; wrench regularization
``λ̇_c = (λ_target − λ_c)/dt``.

Equalities (§3.3): enabled planes keep their 6D pose, enabled points their position (first-order
drift correction, no clamp); base equilibrium ``E_b x = −r0_b/dt`` (floating base only).

Inequalities (§3.4), all on the *next* state: ``q_lo <= q_j + dt v_j / k <= q_hi`` (``k = 10``:
the barrier of [L], so joints slow down into their limits) and ``|v_j| <= v_max`` merged into box
bounds; ``|λ̇| <=`` rate limits as box bounds;
``|r0_j + dt E_j x| <= τ_max``; contact stability ``M_c (λ_c + dt λ̇_c)`` within its cone.

Balance on flat ground (beyond the reference; ``seiko.support``): the CoM ``c`` keeps the margin
``m`` from the edges ``A c <= b`` of the support polygon, as a barrier like the joint limits,
``A J_c,xy v <= k · max(b − m − A c, 0) / dt`` — for the polygon of every enabled contact and,
while contacts unload, for the polygon of those that will remain, toward which a CoM task
``J_c,xy v = clampNorm(c* − c, s·dt)/dt`` pulls it at speed ``s`` at most (``c*`` the nearest
point with the margin).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from seiko.contact import EffectorState
from seiko.equilibrium import ExternalForces, static_residual_derivative
from seiko.filters import clamp_norm
from seiko.preset import EffectorSpec, SupportSpec, Weights
from seiko.qp_problem import QPProblem, QPSolution, QPStatus
from seiko.robot import Robot
from seiko.solvers import QPSolver, make_solver
from seiko.support import SupportPolygon, is_flat, support_points, support_polygon

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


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
class _Layout:
    """The structure of the QP for one set of enabled contacts, with its constant parts."""

    dt: float
    contacts: list[EffectorState]
    free: list[EffectorState]  # disabled effectors: pose-tracking cost rows
    points: list[EffectorState]  # enabled points: orientation cost rows
    n: int
    var_slices: list[slice]  # λ̇ of each contact in x
    ineq_slices: list[slice]  # stability rows of each contact in G
    m_cost: int
    m_eq: int
    cost_weights: np.ndarray
    G: np.ndarray  # contact blocks dt·M filled; torque rows filled per step
    g_lower: np.ndarray  # ±τ_max and the cone bounds, before subtracting the current state
    g_upper: np.ndarray
    x_lower: np.ndarray  # rate limits of λ̇; joint rows filled per step
    x_upper: np.ndarray
    diagonal: np.ndarray  # joint velocity + posture weights
    # Balance on flat ground: CoM rows in G, one block per support polygon kept (seiko.support).
    support: list[tuple[SupportPolygon, slice]] = field(default_factory=list)
    pull: SupportPolygon | None = None  # the support that remains once the releasing contacts go
    pull_row: int = 0  # its CoM task rows in the cost


@dataclass
class _Prepared:
    """The state-dependent part of a QP (see ``SeikoQP.prepare``), valid for ``key``."""

    key: tuple
    layout: _Layout
    E: np.ndarray
    r0: np.ndarray
    A: np.ndarray
    Aw: np.ndarray
    P: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    G: np.ndarray
    model_time: float
    assembly_time: float


@dataclass
class _Block:
    """Where a group of QP rows or variables lives, for reporting the active set."""

    name: str
    start: int
    size: int


class SeikoQP:
    """SEIKO's internal state and its one-QP-per-step update.

    State (kept between steps): the configuration ``q``, the last velocity ``v``, the state
    wrench of every enabled contact (``effectors[name].wrench``) and the joint torques ``tau``.
    ``solve`` builds and solves the QP without changing the state; ``integrate`` applies a
    (possibly scaled) solution.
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
        # Joint position limits as a barrier (as in [L]): a step may cover at most this fraction
        # of the distance left to a limit, so joints decelerate into their limits (exponentially,
        # time constant dt / gain) instead of stopping there in one tick.
        self.joint_limit_gain = 0.1
        self._dt = 0.0

        limits = robot.limits
        self.q_lower, self.q_upper = limits.position_lower, limits.position_upper
        self.v_max, self.tau_max = limits.velocity, limits.torque
        self.w_velocity = weights.velocity
        self.w_posture = weights.posture
        self.posture_clamp = weights.posture_clamp
        self.w_torque = np.full(self.nj, weights.torque)
        for name, value in weights.torque_per_joint.items():
            self.w_torque[robot.joint_index(name)] = value
        self.w_momentum = np.array([weights.momentum_linear] * 3 + [weights.momentum_angular] * 3)
        self.com_margin = support.com_margin
        self.w_com_pull = support.com_pull_weight
        self.support_gain = 0.1  # as the joint-limit barrier: a step covers 1/10 of the room left
        self.com_pull_speed = support.com_pull_speed  # m/s
        self.mass = pin.computeTotalMass(self.model)
        self.com = np.zeros(3)

        self._fext = ExternalForces(self.model)
        self._layout: _Layout | None = None
        self._prepared: _Prepared | None = None
        self._x = np.zeros(self.nv)
        self._tau_rate = np.zeros(self.nj)
        self.last_solution: QPSolution | None = None
        self._blocks_ineq: list[_Block] = []
        self._blocks_var: list[_Block] = []
        self.update_kinematics()

    # --- state access -----------------------------------------------------------------------

    @property
    def contacts(self) -> list[EffectorState]:
        """Enabled contacts, in effector order (the order of their QP variables)."""
        if self._layout is not None:
            return self._layout.contacts
        return [e for e in self.effectors.values() if e.enabled]

    def update_kinematics(self) -> None:
        """Frame placements and joint Jacobians at the current ``q``."""
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)

    def effector_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of an effector frame at the current ``q``."""
        placement = self.data.oMf[self.effectors[name].frame_id]
        return placement.translation.copy(), placement.rotation.copy()

    def set_plain_ik(self, on: bool) -> None:
        """IK without feasibility: a baseline to compare SEIKO against, never for a robot."""
        self.disable_inequalities = self.disable_equilibrium = on
        self._layout = None
        self.solver.reset()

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
        layout = self._layout
        if layout is None or layout.pull is None:
            return np.inf
        return layout.pull.margin(self.com)

    def support_margin(self) -> float:
        """The CoM's margin (m) in the support polygon of every enabled contact; +inf off flat ground."""
        layout = self._layout
        if layout is None or not layout.support:
            return np.inf
        return layout.support[0][0].margin(self.com)

    # --- the step ---------------------------------------------------------------------------

    def _support_polygons(self, contacts: list[EffectorState]) -> tuple[list[SupportPolygon], SupportPolygon | None]:
        """The polygons whose margin the QP keeps: every enabled contact's, and, while some
        unload, the remaining contacts'. None of them off flat ground or for a fixed base."""
        if not self.nb or self.disable_inequalities or not contacts:
            return [], None
        poses = [c.support_pose() for c in contacts]
        if not is_flat([rotation[:, 2] for _, _, rotation in poses]):
            return [], None
        polygons = [support_polygon(support_points(poses))]
        remaining = [c.support_pose() for c in contacts if not c.releasing]
        pull = None
        if remaining and len(remaining) < len(contacts):
            pull = support_polygon(support_points(remaining))
            polygons.append(pull)
        return polygons, pull

    def _structure(self, dt: float) -> _Layout:
        """The QP layout of the current contact set, rebuilt only when it (or dt) changes."""
        layout = self._layout
        if layout is not None and layout.dt == dt:
            return layout
        nv, nj, nb = self.nv, self.nj, self.nb
        contacts = self.contacts
        free = [e for e in self.effectors.values() if not e.enabled]
        points = [c for c in contacts if not c.is_plane]
        var_slices, ineq_slices = [], []
        column, row = nv, nj
        for contact in contacts:
            var_slices.append(slice(column, column + contact.size))
            ineq_slices.append(slice(row, row + contact.stability_matrix.shape[0]))
            column += contact.size
            row += contact.stability_matrix.shape[0]
        n = column
        polygons, pull = self._support_polygons(contacts)
        support = []
        for polygon in polygons:
            support.append((polygon, slice(row, row + len(polygon.b))))
            row += len(polygon.b)
        m_in = row
        pull_row = 6 + 6 * len(free) + 3 * len(points)
        m_cost = pull_row + (2 if pull is not None else 0) + nj
        weights = np.empty(m_cost)
        weights[:6] = self.w_momentum
        r = 6
        for effector in free:
            weights[r : r + 3] = effector.spec.weight_position
            weights[r + 3 : r + 6] = effector.spec.weight_orientation
            r += 6
        for contact in points:
            weights[r : r + 3] = contact.spec.weight_orientation
            r += 3
        if pull is not None:
            weights[r : r + 2] = self.w_com_pull
            r += 2
        weights[r:] = self.w_torque
        G = np.zeros((m_in, n))
        x_lower = np.full(n, -np.inf)
        x_upper = np.full(n, np.inf)
        g_lower = np.empty(m_in)
        g_upper = np.empty(m_in)
        g_lower[:nj] = -self.tau_max
        g_upper[:nj] = self.tau_max
        for contact, columns, rows in zip(contacts, var_slices, ineq_slices):
            G[rows, columns] = dt * contact.stability_matrix
            g_lower[rows], g_upper[rows] = contact.stability_bounds()
            x_lower[columns], x_upper[columns] = -contact.rate_limits(), contact.rate_limits()
        for _, rows in support:
            g_lower[rows], g_upper[rows] = -np.inf, np.inf
        diagonal = np.zeros(n)
        diagonal[nb:nv] = self.w_velocity + self.w_posture
        m_eq = sum(6 if c.is_plane else 3 for c in contacts) + (0 if self.disable_equilibrium else nb)
        self._layout = _Layout(
            dt, contacts, free, points, n, var_slices, ineq_slices, m_cost, m_eq,
            weights, G, g_lower, g_upper, x_lower, x_upper, diagonal, support, pull, pull_row,
        )
        self._blocks_var = [_Block("v", 0, nv)] + [
            _Block(c.name, s.start, c.size) for c, s in zip(contacts, var_slices)
        ]
        self._blocks_ineq = [_Block("torque", 0, nj)] + [
            _Block(c.name, s.start, s.stop - s.start) for c, s in zip(contacts, ineq_slices)
        ] + [_Block("support" if i == 0 else "remaining_support", s.start, s.stop - s.start) for i, (_, s) in enumerate(support)]
        return self._layout

    def prepare(self, dt: float) -> None:
        """The part of the next QP that depends on the state (q, λ, contact set) alone.

        Kinematics, Jacobians, the equilibrium residual and its derivative, the dense cost
        Hessian, the equalities and the torque inequalities do not depend on the targets: a
        control loop computes them right after publishing a reference, off the path from the
        operator's command to the next reference. ``build`` reuses them while the state is
        unchanged and recomputes them otherwise.
        """
        model, data, q = self.model, self.data, self.q
        nv, nj, nb = self.nv, self.nj, self.nb
        t0 = time.perf_counter()
        layout = self._structure(dt)
        contacts = layout.contacts
        self.update_kinematics()
        jacobians = {
            name: pin.getFrameJacobian(model, data, e.frame_id, LWA) for name, e in self.effectors.items()
        }
        self._fext.set_contacts(data, contacts)
        world_wrenches = []
        if self.nb and np.any(self.base_wrench):
            self._fext.add_world_at_joint(1, data.oMi[1].rotation, self.base_wrench)
            world_wrenches.append((pin.getJointJacobian(model, data, 1, LWA), self.base_wrench))
        r0 = pin.computeStaticTorque(model, data, q, self._fext.fext).copy()
        points = [(jacobians[c.name], c.contact_rotation @ c.wrench) for c in layout.points]
        derivative = static_residual_derivative(model, data, q, self._fext, points, world_wrenches)
        momentum_map = pin.computeCentroidalMap(model, data, q)
        self.com = data.com[0].copy()
        t1 = time.perf_counter()

        n = layout.n
        E = np.empty((nv, n))
        E[:, :nv] = derivative
        for contact, columns in zip(contacts, layout.var_slices):
            J = jacobians[contact.name]
            if contact.is_plane:
                R = data.oMf[contact.frame_id].rotation
                E[:, columns.start : columns.start + 3] = -(J[:3].T @ R)
                E[:, columns.start + 3 : columns.stop] = -(J[3:].T @ R)
            else:
                E[:, columns] = -(J[:3].T @ contact.contact_rotation)
        E_joint = E[nb:]
        inv_dt = 1.0 / dt

        # Dense least-squares rows: momentum, free-effector poses, point orientations, torques.
        # Their right-hand sides (the targets) are filled by build.
        A = np.zeros((layout.m_cost, n))
        A[:6, :nv] = momentum_map
        row = 6
        for effector in layout.free:
            A[row : row + 6, :nv] = jacobians[effector.name]
            row += 6
        for contact in layout.points:
            A[row : row + 3, :nv] = jacobians[contact.name][3:]
            row += 3
        com_xy = momentum_map[:2] / self.mass  # J_c,xy: the CoM Jacobian's horizontal rows
        if layout.pull is not None:
            A[row : row + 2, :nv] = com_xy
            row += 2
        A[row:] = E_joint
        Aw = A.T * layout.cost_weights
        P = Aw @ A

        # Equalities: contact poses (held where they were made), then base equilibrium.
        A_eq = np.zeros((layout.m_eq, n))
        b_eq = np.empty(layout.m_eq)
        row = 0
        for contact in contacts:
            placement = data.oMf[contact.frame_id]
            J = jacobians[contact.name]
            b_eq[row : row + 3] = contact.target_position - placement.translation
            if contact.is_plane:
                A_eq[row : row + 6, :nv] = J
                b_eq[row + 3 : row + 6] = pin.log3(contact.target_rotation @ placement.rotation.T)
                row += 6
            else:
                A_eq[row : row + 3, :nv] = J[:3]
                row += 3
        b_eq[:row] *= inv_dt
        if nb and not self.disable_equilibrium:
            A_eq[row:] = E[:nb]
            b_eq[row:] = -inv_dt * r0[:nb]

        # Torque rows of the inequalities: |r0_j + dt·E_j x| <= τ_max.
        G = layout.G.copy()
        G[:nj] = dt * E_joint
        for polygon, rows in layout.support:
            G[rows, :nv] = polygon.A @ com_xy
        self._prepared = _Prepared(
            key=self._state_key(dt), layout=layout, E=E, r0=r0, A=A, Aw=Aw, P=P, A_eq=A_eq, b_eq=b_eq, G=G,
            model_time=t1 - t0, assembly_time=time.perf_counter() - t1,
        )

    def _state_key(self, dt: float) -> tuple:
        wrenches = [c.wrench for c in self.contacts] + [self.base_wrench]
        return (dt, id(self._layout), self.q.tobytes(), np.concatenate(wrenches).tobytes())

    def build(self, dt: float) -> QPProblem:
        """The QP of the current state and targets (``prepare`` runs first if it is stale)."""
        prepared = self._prepared
        layout = self._structure(dt)
        if prepared is None or prepared.layout is not layout or prepared.key != self._state_key(dt):
            self.prepare(dt)
            prepared = self._prepared
        t0 = time.perf_counter()
        data, q = self.data, self.q
        nv, nj, nb = self.nv, self.nj, self.nb
        n = layout.n
        contacts = layout.contacts
        r0 = prepared.r0
        self.base_residual = r0[:nb].copy()
        self._r0_joint = r0[nb:].copy()
        self._E_joint = prepared.E[nb:]
        inv_dt = 1.0 / dt

        # Right-hand sides of the dense rows: pose errors (norm-clamped) and torques.
        b = np.zeros(layout.m_cost)
        row = 6
        for effector in layout.free:
            placement = data.oMf[effector.frame_id]
            spec = effector.spec
            b[row : row + 3] = clamp_norm(effector.target_position - placement.translation, spec.clamp_position)
            b[row + 3 : row + 6] = clamp_norm(
                pin.log3(effector.target_rotation @ placement.rotation.T), spec.clamp_orientation
            )
            row += 6
        for contact in layout.points:
            placement = data.oMf[contact.frame_id]
            b[row : row + 3] = clamp_norm(
                pin.log3(contact.target_rotation @ placement.rotation.T), contact.spec.clamp_orientation
            )
            row += 3
        if layout.pull is not None:
            # A little beyond the margin, so that the release condition is met, not approached.
            goal = layout.pull.nearest_inside(self.com, self.com_margin + 0.003)
            b[row : row + 2] = clamp_norm(goal - self.com[:2], self.com_pull_speed * dt)
            row += 2
        b[:row] *= inv_dt
        b[row:] = -inv_dt * self._r0_joint
        c = -(prepared.Aw @ b)
        P = prepared.P.copy()

        # Diagonal terms: joint velocity, posture, wrench regularization (weights and targets
        # change with contact switching and push mode, so they are not prepared).
        q_joint = q[self.robot.nq_base :]
        diagonal = layout.diagonal.copy()
        posture_error = np.minimum(np.maximum(self.posture_target - q_joint, -self.posture_clamp), self.posture_clamp)
        c[nb:nv] -= (self.w_posture * inv_dt) * posture_error
        for contact, columns in zip(contacts, layout.var_slices):
            diagonal[columns] = contact.wrench_weight
            c[columns] -= (inv_dt * contact.wrench_weight) * (contact.wrench_target - contact.wrench)
        P.flat[:: n + 1] += diagonal

        # Inequalities: next-step torques, then contact stability of the next wrench.
        if self.disable_inequalities:
            G = np.zeros((0, n))
            g_lower = g_upper = np.zeros(0)
            x_lower = np.full(n, -np.inf)
            x_upper = np.full(n, np.inf)
        else:
            G = prepared.G
            g_lower = layout.g_lower.copy()
            g_upper = layout.g_upper.copy()
            g_lower[:nj] -= self._r0_joint
            g_upper[:nj] -= self._r0_joint
            for contact, rows in zip(contacts, layout.ineq_slices):
                current = contact.stability_matrix @ contact.wrench
                g_lower[rows.start] = contact.normal_force_min
                g_upper[rows.start] = contact.normal_force_max
                g_lower[rows] -= current
                g_upper[rows] -= current
            support_rate = self.support_gain * inv_dt
            for polygon, rows in layout.support:
                room = polygon.b - self.com_margin - polygon.A @ self.com[:2]
                g_upper[rows] = support_rate * np.maximum(room, 0.0)
            # Box bounds: joint position and velocity limits on v_j, rate limits on λ̇.
            x_lower = layout.x_lower.copy()
            x_upper = layout.x_upper.copy()
            barrier = self.joint_limit_gain * inv_dt
            x_lower[nb:nv] = np.maximum(-self.v_max, (self.q_lower - q_joint) * barrier)
            x_upper[nb:nv] = np.minimum(self.v_max, (self.q_upper - q_joint) * barrier)
        self._dt = dt
        self._timing_model = prepared.model_time
        self._timing_assembly = prepared.assembly_time + time.perf_counter() - t0
        # Timings are those of the step's own prepare; a prepare done ahead counts only once.
        prepared.model_time = prepared.assembly_time = 0.0
        return QPProblem(P, c, prepared.A_eq, prepared.b_eq, G, g_lower, g_upper, x_lower, x_upper)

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
        x = solution.x.copy()
        # The QP already enforces these bounds up to its tolerance; clamp so that the
        # integrated state never leaves them by a rounding error.
        nb, nv = self.nb, self.nv
        x[nb:nv] = np.minimum(np.maximum(x[nb:nv], -self.v_max), self.v_max)
        layout = self._layout
        x[nv:] = np.minimum(np.maximum(x[nv:], layout.x_lower[nv:]), layout.x_upper[nv:])
        self._x = x
        return StepResult(True, solution.status, solution.message, solution.iterations, timings)

    def integrate(self, dt: float, scale: float = 1.0) -> None:
        """Apply the last solution, scaled by ``scale`` (the start-up fade-in), over ``dt``.

        ``q ← q ⊕ dt·v`` then joints clamped into their limits; ``λ ← λ + dt·λ̇``;
        ``τ ← r0_j + dt·E_j x`` (the predicted static torque of the new state).
        """
        if self._x.shape[0] != self._layout.n:
            return  # nothing solved since the contact set changed
        x = self._x * scale
        self.v = x[: self.nv].copy()
        self.q = pin.integrate(self.model, self.q, dt * self.v)
        joints = self.q[self.robot.nq_base :]
        joints[:] = np.minimum(np.maximum(joints, self.q_lower), self.q_upper)
        for contact, columns in zip(self._layout.contacts, self._layout.var_slices):
            contact.wrench += dt * x[columns]
        self._tau_rate = self._E_joint @ x
        self.tau = self._r0_joint + dt * self._tau_rate

    def state_is_finite(self) -> bool:
        """Whether q, v, τ and every contact wrench are finite numbers."""
        arrays = [self.q, self.v, self.tau, self.base_wrench, *(c.wrench for c in self.contacts)]
        return all(np.all(np.isfinite(a)) for a in arrays)

    def hold(self) -> None:
        """Stop: zero velocity, the state (q, λ, τ) unchanged."""
        self.v = np.zeros(self.nv)
        self._x = np.zeros_like(self._x)

    # --- outputs ----------------------------------------------------------------------------

    @property
    def solution_x(self) -> np.ndarray:
        return self._x

    def ahead_joint_positions(self, dt_ahead: float) -> np.ndarray:
        """``q_j + dt_ahead·v_j``: the position command sent slightly into the future."""
        return self.q[self.robot.nq_base :] + dt_ahead * self.v[self.nb :]

    def active_constraints(self, tolerance: float = 1e-9) -> list[str]:
        """Names of the constraints the last solution holds active, from the solver's duals.

        Box bounds on joint velocities are named ``position/<joint>`` or ``velocity/<joint>``
        after whichever limit set the bound; wrench-rate bounds ``rate/<effector>``.
        """
        solution = self.last_solution
        if solution is None or not solution.ok:
            return []
        names: list[str] = []
        duals = solution.duals_ineq
        for block in self._blocks_ineq:
            for i in np.nonzero(np.abs(duals[block.start : block.start + block.size]) > tolerance)[0]:
                if block.name == "torque":
                    names.append(f"torque/{self.robot.joint_names[i]}")
                elif block.name in ("support", "remaining_support"):
                    names.append(f"{block.name}/edge_{i}")
                else:
                    names.append(f"{block.name}/{self.effectors[block.name].row_names[i]}")
        box = solution.duals_box
        q_joint = self.q[self.robot.nq_base :]
        for i in np.nonzero(np.abs(box[self.nb : self.nv]) > tolerance)[0]:
            upper = box[self.nb + i] > 0
            gap = (self.q_upper[i] - q_joint[i]) if upper else (q_joint[i] - self.q_lower[i])
            kind = "position" if gap * self.joint_limit_gain < self.v_max[i] * self._dt else "velocity"
            names.append(f"{kind}/{self.robot.joint_names[i]}")
        for block in self._blocks_var[1:]:
            if np.any(np.abs(box[block.start : block.start + block.size]) > tolerance):
                names.append(f"rate/{block.name}")
        return names
