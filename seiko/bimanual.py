"""Bimanual fixed-base SEIKO: two arms carrying one object (seiko_algorithm.md §9).

The operator commands the pose of the grasped object; both hand targets follow from it through
the grasp transforms recorded at reset. One QP per step (velocity form) over::

    x = [ v ∈ R^nj,  λ̇_L ∈ R^6,  λ̇_R ∈ R^6 ]

with ``λ_i`` the wrench the object applies on hand ``i``, local to its grasp frame ``[f; τ]``
(normal +z: the squeeze). With ``r(q, λ) = G(q) − Σ_i J^L_iᵀ λ_i`` (the joint torques) and its
derivative ``D`` (λ held in the hand frames)::

    τ⁺ = r0 + dt·E x,   E = [ D | −J^L_Lᵀ | −J^L_Rᵀ ]

Costs: joint velocity; posture ``clamp(q_ref − q)/dt``; each hand's 6D pose toward the target
the object pose implies ``[clampNorm(p_t − p); clampNorm(log3(R_t Rᵀ))]/dt`` (LOCAL_WORLD_ALIGNED
Jacobian rows ``[lin; ang]``); torques ``E x = −r0/dt``; wrench regularization
``λ̇_i = (λ_t,i − λ_i)/dt``.

Equalities:

- **object equilibrium** of the next wrenches, about the object's CoM ``c`` in world axes:
  ``Σ_i X_i (λ_i + dt·λ̇_i) = w_obj`` with ``X_i = [[R_i, 0], [[p_i − c]× R_i, R_i]]`` and
  ``w_obj = [0, 0, −m g, 0, 0, 0] + w_ext`` (the object presses on the hands with its weight).
  ``X_i``'s dependence on q is not linearized (as in the reference); the bias corrects it;
- **kinematic closure**: the right hand keeps its pose in the left hand's frame,
  ``J_rel v = [R_Lᵀ(p_R − p_L)_des − … ; log3(R_rel,des R_relᵀ)]/dt`` with the relative Jacobian
  ``J_rel,lin = R_Lᵀ(J_R,lin − J_L,lin + [p_R − p_L]× J_L,ang)``, ``J_rel,ang = R_Lᵀ(J_R,ang − J_L,ang)``.

Inequalities: joint position and velocity limits (box on v), wrench-rate limits (box on λ̇),
``|r0 + dt·E x| <= τ_max``, and each grasp's contact cone on the next wrench (friction, CoP and
yaw torque of the pad on the object).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from seiko.contact import EffectorState
from seiko.equilibrium import ExternalForces, skew, static_residual_derivative
from seiko.filters import FilterPoseCommand, PoseFilterParams, clamp_norm
from seiko.preset import Preset
from seiko.qp_problem import QPProblem, QPStatus
from seiko.robot import Robot
from seiko.seiko_qp import StepResult, StepTimings
from seiko.solvers import DEFAULT_SOLVER, QPSolver, make_solver

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
GRAVITY = 9.81


def wrench_to_object(rotation: np.ndarray, position: np.ndarray, com: np.ndarray) -> np.ndarray:
    """``X``: a wrench local to a frame at ``(rotation, position)`` → world axes about ``com``."""
    X = np.zeros((6, 6))
    X[:3, :3] = rotation
    X[3:, 3:] = rotation
    X[3:, :3] = skew(position - com) @ rotation
    return X


@dataclass
class BimanualState:
    object_position: np.ndarray
    object_rotation: np.ndarray
    equilibrium_residual: float


class BimanualQP:
    """The bimanual retargeter: state, object command filter, one QP per ``update``."""

    def __init__(self, preset: Preset, robot: Robot | None = None, solver: str | QPSolver = DEFAULT_SOLVER) -> None:
        if preset.bimanual is None:
            raise ValueError(f"preset {preset.name!r} has no [bimanual] table")
        if preset.floating_base:
            raise ValueError("the bimanual variant is for fixed-base robots")
        self.preset = preset
        self.robot = robot if robot is not None else preset.robot()
        self.model, self.data = self.robot.model, self.robot.data
        self.solver = make_solver(solver) if isinstance(solver, str) else solver
        spec = preset.bimanual
        self.hands = [
            EffectorState(preset.effector(name), self.robot.frame_id(preset.effector(name).frame))
            for name in (spec.left, spec.right)
        ]
        for hand in self.hands:
            hand.enabled = True
            hand.normal_force_min, hand.normal_force_max = hand.spec.normal_force
        self.object_mass = spec.object_mass
        self.external_object_wrench = np.zeros(6)
        weights = preset.weights
        self.w_velocity, self.w_posture, self.posture_clamp = weights.velocity, weights.posture, weights.posture_clamp
        self.w_torque = np.full(self.robot.nj, weights.torque)
        for name, value in weights.torque_per_joint.items():
            self.w_torque[self.robot.joint_index(name)] = value
        limits = self.robot.limits
        self.q_lower, self.q_upper, self.v_max, self.tau_max = (
            limits.position_lower, limits.position_upper, limits.velocity, limits.torque,
        )
        values = {**PoseFilterParams().__dict__, **preset.pose_filter}
        self.filter = FilterPoseCommand(PoseFilterParams(**values))
        self._fext = ExternalForces(self.model)
        self.disable_inequalities = False
        self.fade_in = 2.0
        self.last_solution = None
        self.equilibrium_residual = 0.0
        self._model_time = 0.0
        self.reset()

    # --- set-up -------------------------------------------------------------------------------

    def reset(self) -> bool:
        """Start at the default posture holding the object, its weight shared by the hands.

        The object frame is world-aligned at the midpoint of the two grasps (its CoM). The
        hands' poses in it and their relative pose are recorded: the grasp is rigid from now on.
        """
        self.q = self.robot.q_default.copy()
        self.v = np.zeros(self.robot.nv)
        self.posture_target = self.q.copy()
        self._kinematics()
        (p_l, R_l), (p_r, R_r) = (self._pose(h) for h in self.hands)
        self.object_position = 0.5 * (p_l + p_r)
        self.object_rotation = np.eye(3)
        world_object = pin.SE3(self.object_rotation, self.object_position)
        self.hand_in_object = [world_object.actInv(pin.SE3(R, p)) for p, R in ((p_l, R_l), (p_r, R_r))]
        self.closure = pin.SE3(R_l, p_l).actInv(pin.SE3(R_r, p_r))
        self.target_position, self.target_rotation = self.object_position.copy(), self.object_rotation.copy()
        self.command_position, self.command_rotation = self.target_position.copy(), self.target_rotation.copy()
        self.filter.reset(self.object_position, self.object_rotation)
        self.time = 0.0
        self.fade_ratio = 0.0
        ok = self._static_grasp()
        self.tau = pin.computeStaticTorque(self.model, self.data, self.q, self._loaded_fext().fext).copy()
        self.fault = None if ok else "no static grasp holds the object"
        return ok

    def _static_grasp(self) -> bool:
        """Wrenches that hold the object at the current posture (static inverse dynamics).

        Variables λ = [λ_L; λ_R]; cost ``Σ w_τ τ_i(λ)² + Σ ‖λ_i‖²_W`` with τ(λ) = G − B λ;
        equality: the object equilibrium; inequalities: torque limits and the grasp cones.
        """
        poses = [self._pose(h) for h in self.hands]
        X = np.hstack([wrench_to_object(R, p, self.object_position) for p, R in poses])
        B = self._wrench_jacobians()
        gravity = pin.computeGeneralizedGravity(self.model, self.data, self.q).copy()
        P = B.T @ (B * self.w_torque[:, None]) + np.diag(np.concatenate([h.wrench_weight for h in self.hands]))
        c = -(B.T @ (self.w_torque * gravity))
        G, lower, upper = [-B], [-self.tau_max - gravity], [self.tau_max - gravity]
        for i, hand in enumerate(self.hands):
            block = np.zeros((hand.stability_matrix.shape[0], 12))
            block[:, 6 * i : 6 * i + 6] = hand.stability_matrix
            lo, up = hand.stability_bounds()
            G.append(block)
            lower.append(lo)
            upper.append(up)
        problem = QPProblem(
            P, c, X, self._object_wrench(), np.vstack(G), np.concatenate(lower), np.concatenate(upper),
            np.full(12, -np.inf), np.full(12, np.inf),
        )
        self.solver.reset()
        solution = self.solver.solve(problem)
        self.solver.reset()
        if solution.ok:
            self.hands[0].wrench, self.hands[1].wrench = solution.x[:6].copy(), solution.x[6:].copy()
        return solution.ok

    # --- commands -----------------------------------------------------------------------------

    def set_object_target(self, position: np.ndarray, rotation: np.ndarray | None = None) -> None:
        """Where the operator wants the object (world; its CoM and orientation)."""
        self.command_position = np.array(position, dtype=float)
        if rotation is not None:
            self.command_rotation = np.array(rotation, dtype=float)

    # --- the step -----------------------------------------------------------------------------

    def update(self, dt: float) -> StepResult:
        """Filter the object command, solve, integrate; holds the state on failure."""
        self._kinematics()
        self.object_position, self.object_rotation = self._object_pose()
        zero = np.zeros(3)
        self.target_position, self.target_rotation = self.filter.update(
            dt, False, self.command_position, self.command_rotation, zero, zero,
            self.object_position, self.object_rotation,
        )
        t0 = time.perf_counter()
        try:
            problem = self._build(dt)
        except Exception as error:  # noqa: BLE001 - never raise out of a step
            self.fault = f"bimanual step raised {type(error).__name__}: {error}"
            return StepResult(False, QPStatus.NUMERICS, self.fault)
        t1 = time.perf_counter()
        solution = self.solver.solve(problem)
        timings = StepTimings(self._model_time, t1 - t0 - self._model_time, time.perf_counter() - t1)
        if not solution.ok:
            self.v = np.zeros(self.robot.nv)
            self.fault = f"QP {solution.status.value}; holding the last feasible state"
            return StepResult(False, solution.status, self.fault, solution.iterations, timings)
        self.last_solution = solution
        x = solution.x * self.fade_ratio
        nj = self.robot.nj
        x[:nj] = np.minimum(np.maximum(x[:nj], -self.v_max), self.v_max)
        self.v = x[:nj].copy()
        self.q = pin.integrate(self.model, self.q, dt * self.v)
        self.q[:] = np.minimum(np.maximum(self.q, self.q_lower), self.q_upper)
        for i, hand in enumerate(self.hands):
            rate = hand.rate_limits()
            hand.wrench = hand.wrench + dt * np.minimum(np.maximum(x[nj + 6 * i : nj + 6 * i + 6], -rate), rate)
        self.tau = self._r0 + dt * (self._E @ x)
        self.fade_ratio = min(1.0, self.fade_ratio + dt / self.fade_in) if self.fade_in > 0 else 1.0
        self.time += dt
        self.fault = None
        return StepResult(True, solution.status, solution.message, solution.iterations, timings)

    def _build(self, dt: float) -> QPProblem:
        model, data, q = self.model, self.data, self.q
        nj = self.robot.nj
        n = nj + 12
        t0 = time.perf_counter()
        jacobians = [pin.getFrameJacobian(model, data, h.frame_id, LWA) for h in self.hands]
        fext = self._loaded_fext()
        r0 = pin.computeStaticTorque(model, data, q, fext.fext).copy()
        D = static_residual_derivative(model, data, q, fext, points=[])
        self._model_time = time.perf_counter() - t0
        B = self._wrench_jacobians()
        E = np.hstack((D, -B))
        self._r0, self._E = r0, E
        inv_dt = 1.0 / dt
        poses = [self._pose(h) for h in self.hands]

        # Least squares rows: both hand poses, torques.
        A = np.zeros((12 + nj, n))
        b = np.zeros(12 + nj)
        w = np.empty(12 + nj)
        world_target = pin.SE3(self.target_rotation, self.target_position)
        for i, (hand, J, (p, R)) in enumerate(zip(self.hands, jacobians, poses)):
            target = world_target * self.hand_in_object[i]
            rows = slice(6 * i, 6 * i + 6)
            A[rows, :nj] = J
            b[6 * i : 6 * i + 3] = clamp_norm(target.translation - p, hand.spec.clamp_position) * inv_dt
            b[6 * i + 3 : 6 * i + 6] = clamp_norm(pin.log3(target.rotation @ R.T), hand.spec.clamp_orientation) * inv_dt
            w[6 * i : 6 * i + 3] = hand.spec.weight_position
            w[6 * i + 3 : 6 * i + 6] = hand.spec.weight_orientation
        A[12:] = E
        b[12:] = -r0 * inv_dt
        w[12:] = self.w_torque
        Aw = A.T * w
        P = Aw @ A
        c = -(Aw @ b)
        diagonal = np.zeros(n)
        diagonal[:nj] = self.w_velocity + self.w_posture
        error = np.minimum(np.maximum(self.posture_target - q, -self.posture_clamp), self.posture_clamp)
        c[:nj] -= (self.w_posture * inv_dt) * error
        for i, hand in enumerate(self.hands):
            s = slice(nj + 6 * i, nj + 6 * i + 6)
            diagonal[s] = hand.wrench_weight
            c[s] -= (inv_dt * hand.wrench_weight) * (hand.wrench_target - hand.wrench)
        P.flat[:: n + 1] += diagonal

        # Equalities: object equilibrium of the next wrenches, then the grasp closure.
        com = self.object_position
        X = [wrench_to_object(R, p, com) for p, R in poses]
        A_eq = np.zeros((12, n))
        b_eq = np.empty(12)
        A_eq[:6, nj:nj + 6] = dt * X[0]
        A_eq[:6, nj + 6:] = dt * X[1]
        b_eq[:6] = self._object_wrench() - X[0] @ self.hands[0].wrench - X[1] @ self.hands[1].wrench
        self.equilibrium_residual = float(np.max(np.abs(b_eq[:6])))
        (p_l, R_l), (p_r, R_r) = poses
        J_l, J_r = jacobians
        A_eq[6:9, :nj] = R_l.T @ (J_r[:3] - J_l[:3] + skew(p_r - p_l) @ J_l[3:])
        A_eq[9:12, :nj] = R_l.T @ (J_r[3:] - J_l[3:])
        b_eq[6:9] = (self.closure.translation - R_l.T @ (p_r - p_l)) * inv_dt
        b_eq[9:12] = pin.log3(self.closure.rotation @ (R_l.T @ R_r).T) * inv_dt

        # Inequalities: next torques, grasp cones of the next wrenches; box: joints and rates.
        x_lower, x_upper = np.full(n, -np.inf), np.full(n, np.inf)
        if self.disable_inequalities:
            return QPProblem(P, c, A_eq, b_eq, np.zeros((0, n)), np.zeros(0), np.zeros(0), x_lower, x_upper)
        rows = nj + sum(h.stability_matrix.shape[0] for h in self.hands)
        G = np.zeros((rows, n))
        g_lower, g_upper = np.empty(rows), np.empty(rows)
        G[:nj] = dt * E
        g_lower[:nj], g_upper[:nj] = -self.tau_max - r0, self.tau_max - r0
        row = nj
        for i, hand in enumerate(self.hands):
            M = hand.stability_matrix
            lo, up = hand.stability_bounds()
            current = M @ hand.wrench
            G[row : row + M.shape[0], nj + 6 * i : nj + 6 * i + 6] = dt * M
            g_lower[row : row + M.shape[0]], g_upper[row : row + M.shape[0]] = lo - current, up - current
            row += M.shape[0]
            x_lower[nj + 6 * i : nj + 6 * i + 6], x_upper[nj + 6 * i : nj + 6 * i + 6] = -hand.rate_limits(), hand.rate_limits()
        x_lower[:nj] = np.maximum(-self.v_max, (self.q_lower - q) * inv_dt)
        x_upper[:nj] = np.minimum(self.v_max, (self.q_upper - q) * inv_dt)
        return QPProblem(P, c, A_eq, b_eq, G, g_lower, g_upper, x_lower, x_upper)

    # --- helpers ------------------------------------------------------------------------------

    def _kinematics(self) -> None:
        pin.computeJointJacobians(self.model, self.data, self.q)
        pin.updateFramePlacements(self.model, self.data)

    def _pose(self, hand: EffectorState) -> tuple[np.ndarray, np.ndarray]:
        placement = self.data.oMf[hand.frame_id]
        return placement.translation.copy(), placement.rotation.copy()

    def _object_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The object pose implied by the left grasp (the closure keeps the right one consistent)."""
        p, R = self._pose(self.hands[0])
        world_object = pin.SE3(R, p) * self.hand_in_object[0].inverse()
        return world_object.translation.copy(), world_object.rotation.copy()

    def _object_wrench(self) -> np.ndarray:
        return np.array([0.0, 0.0, -self.object_mass * GRAVITY, 0.0, 0.0, 0.0]) + self.external_object_wrench

    def _wrench_jacobians(self) -> np.ndarray:
        """``B = [J^L_Lᵀ | J^L_Rᵀ]`` (nj x 12): the joint torques of the hands' local wrenches."""
        blocks = []
        for hand in self.hands:
            J = pin.getFrameJacobian(self.model, self.data, hand.frame_id, LWA)
            R = self.data.oMf[hand.frame_id].rotation
            blocks += [J[:3].T @ R, J[3:].T @ R]
        return np.hstack(blocks)

    def _loaded_fext(self) -> ExternalForces:
        self._fext.set_contacts(self.data, self.hands)
        return self._fext

    # --- outputs ------------------------------------------------------------------------------

    @property
    def hand_wrenches(self) -> list[np.ndarray]:
        return [h.wrench.copy() for h in self.hands]

    def object_equilibrium_error(self) -> float:
        """``‖Σ X_i λ_i − w_obj‖∞`` at the current state (N, Nm)."""
        self._kinematics()
        poses = [self._pose(h) for h in self.hands]
        com = self._object_pose()[0]
        total = sum(wrench_to_object(R, p, com) @ h.wrench for (p, R), h in zip(poses, self.hands))
        return float(np.max(np.abs(total - self._object_wrench())))
