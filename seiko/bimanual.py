"""Bimanual fixed-base SEIKO: two arms carrying one object (seiko_algorithm.md §9).

The operator commands the pose of the grasped object; both hand targets follow from it through
the grasp transforms recorded at reset. It is ``SeikoQP`` with another composition of the same
blocks, over ``x = [v ∈ R^nj, λ̇_L ∈ R^6, λ̇_R ∈ R^6]`` with ``λ_i`` the wrench the object
applies on hand ``i``, local to its grasp frame ``[f; τ]`` (normal +z: the squeeze):

- tasks: each hand's 6D pose toward the target the object pose implies; the predicted joint
  torques; joint velocity and posture; each grasp wrench's regularization;
- limits: the object's equilibrium of the next wrenches and the grasp's kinematic closure
  (equalities, ``seiko.limits.ObjectEquilibrium`` / ``GraspClosure``); joint torque limits and
  each grasp's contact cone (friction, CoP and yaw torque of the pad on the object); the joint
  position barrier, joint velocity and wrench-rate limits.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from seiko.equilibrium import ExternalForces, static_residual
from seiko.filters import FilterPoseCommand, PoseFilterParams
from seiko.limits import (
    ContactStability,
    GraspClosure,
    JointPositionBarrier,
    JointTorqueLimit,
    JointVelocityLimit,
    ObjectEquilibrium,
    WrenchRateLimit,
    wrench_to_object,
)
from seiko.linearization import LWA, Variables
from seiko.preset import Preset
from seiko.qp_layout import QPLayout
from seiko.qp_problem import QPProblem, QPStatus
from seiko.robot import Robot
from seiko.seiko_qp import SeikoQP, StepResult
from seiko.solvers import DEFAULT_SOLVER, QPSolver
from seiko.tasks import EffectorPoseTask, JointTorqueTask, JointVelocityTask, PostureTask, WrenchTask

GRAVITY = 9.81


class BimanualQP(SeikoQP):
    """The bimanual retargeter: state, object command filter, one QP per ``update``."""

    def __init__(self, preset: Preset, robot: Robot | None = None, solver: str | QPSolver = DEFAULT_SOLVER) -> None:
        if preset.bimanual is None:
            raise ValueError(f"preset {preset.name!r} has no [bimanual] table")
        if preset.floating_base:
            raise ValueError("the bimanual variant is for fixed-base robots")
        spec = preset.bimanual
        robot = robot if robot is not None else preset.robot()
        super().__init__(robot, (preset.effector(spec.left), preset.effector(spec.right)), preset.weights, solver)
        self.preset = preset
        self.hands = [self.effectors[spec.left], self.effectors[spec.right]]
        for hand in self.hands:
            hand.enabled = True
            hand.normal_force_min, hand.normal_force_max = hand.spec.normal_force
        self.object_mass = spec.object_mass
        self.external_object_wrench = np.zeros(6)
        values = {**PoseFilterParams().__dict__, **preset.pose_filter}
        self.filter = FilterPoseCommand(PoseFilterParams(**values))
        self.fade_in = 2.0
        self.reset()

    # --- the composition --------------------------------------------------------------------

    def compose(self) -> QPLayout:
        robot, weights = self.robot, self.weights
        left, right = self.hands
        self._equilibrium = ObjectEquilibrium(self.hands, lambda: self.object_position, self._object_wrench)
        return QPLayout(
            Variables.of(self.nv, 0, self.hands),
            tasks=[EffectorPoseTask(left), EffectorPoseTask(right), JointTorqueTask(self.w_torque)],
            diagonal=[
                JointVelocityTask(weights.velocity),
                PostureTask(weights.posture, weights.posture_clamp, lambda: self.posture_target, 0),
                WrenchTask(left), WrenchTask(right),
            ],
            equalities=[self._equilibrium, GraspClosure(left, right, self.closure)],
            inequalities=[] if self.disable_inequalities else [
                JointTorqueLimit(self.tau_max, robot.joint_names), ContactStability(left), ContactStability(right),
            ],
            bounds=[] if self.disable_inequalities else [
                JointPositionBarrier(self.q_lower, self.q_upper, 0, robot.joint_names, self.joint_limit_gain),
                JointVelocityLimit(self.v_max, robot.joint_names),
                WrenchRateLimit(left), WrenchRateLimit(right),
            ],
        )

    @property
    def equilibrium_residual(self) -> float:
        """``‖Σ X_i λ_i − w_obj‖∞`` at the last prepared state (N, Nm)."""
        return self._equilibrium.residual if self._layout is not None else 0.0

    # --- set-up -------------------------------------------------------------------------------

    def reset(self) -> bool:
        """Start at the default posture holding the object, its weight shared by the hands.

        The object frame is world-aligned at the midpoint of the two grasps (its CoM). The
        hands' poses in it and their relative pose are recorded: the grasp is rigid from now on.
        """
        self.q = self.robot.q_default.copy()
        self.v = np.zeros(self.robot.nv)
        self.posture_target = self.q.copy()
        self.update_kinematics()
        (p_l, R_l), (p_r, R_r) = (self._pose(h) for h in self.hands)
        self.object_position = 0.5 * (p_l + p_r)
        self.object_rotation = np.eye(3)
        world_object = pin.SE3(self.object_rotation, self.object_position)
        self.hand_in_object = [world_object.actInv(pin.SE3(R, p)) for p, R in ((p_l, R_l), (p_r, R_r))]
        self.closure = pin.SE3(R_l, p_l).actInv(pin.SE3(R_r, p_r))
        self._layout = None  # the closure is part of it
        self.target_position, self.target_rotation = self.object_position.copy(), self.object_rotation.copy()
        self.command_position, self.command_rotation = self.target_position.copy(), self.target_rotation.copy()
        self.filter.reset(self.object_position, self.object_rotation)
        self._hand_targets()
        self.time = 0.0
        self.fade_ratio = 0.0
        ok = self._static_grasp()
        fext = ExternalForces(self.model)
        fext.set_contacts(self.data, self.hands)
        self.tau = static_residual(self.model, self.data, self.q, fext)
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
        self.update_kinematics()
        self.object_position, self.object_rotation = self._object_pose()
        zero = np.zeros(3)
        self.target_position, self.target_rotation = self.filter.update(
            dt, False, self.command_position, self.command_rotation, zero, zero,
            self.object_position, self.object_rotation,
        )
        self._hand_targets()
        try:
            step = self.solve(dt)
        except Exception as error:  # noqa: BLE001 - never raise out of a step
            self.fault = f"bimanual step raised {type(error).__name__}: {error}"
            self.hold()
            return StepResult(False, QPStatus.NUMERICS, self.fault)
        if not step.ok:
            self.hold()
            self.fault = f"QP {step.status.value}; holding the last feasible state"
            return StepResult(False, step.status, self.fault, step.iterations, step.timings)
        self.integrate(dt, self.fade_ratio)
        self.fade_ratio = min(1.0, self.fade_ratio + dt / self.fade_in) if self.fade_in > 0 else 1.0
        self.time += dt
        self.fault = None
        return step

    # --- helpers ------------------------------------------------------------------------------

    def _hand_targets(self) -> None:
        """Each hand's target: the object's target pose composed with the grasp."""
        world_target = pin.SE3(self.target_rotation, self.target_position)
        for hand, grasp in zip(self.hands, self.hand_in_object):
            target = world_target * grasp
            hand.target_position, hand.target_rotation = target.translation.copy(), target.rotation.copy()

    def _pose(self, hand) -> tuple[np.ndarray, np.ndarray]:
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

    # --- outputs ------------------------------------------------------------------------------

    @property
    def hand_wrenches(self) -> list[np.ndarray]:
        return [h.wrench.copy() for h in self.hands]

    def object_equilibrium_error(self) -> float:
        """``‖Σ X_i λ_i − w_obj‖∞`` at the current state (N, Nm)."""
        self.update_kinematics()
        poses = [self._pose(h) for h in self.hands]
        com = self._object_pose()[0]
        total = sum(wrench_to_object(R, p, com) @ h.wrench for (p, R), h in zip(poses, self.hands))
        return float(np.max(np.abs(total - self._object_wrench())))
