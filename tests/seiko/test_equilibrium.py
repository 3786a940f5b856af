"""The derivative identities of seiko_algorithm.md §15, against central finite differences: the
derivative ``D`` each step uses is the first nv columns of ``E`` from ``seiko.linearization``."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from seiko.contact import EffectorState
from seiko.equilibrium import ExternalForces, skew, static_residual
from seiko.linearization import Linearizer, Variables
from seiko.robot import Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
STEP = 1e-6


def finite_difference(robot: Robot, q: np.ndarray, function) -> np.ndarray:
    """Central differences of ``function(q)`` in the tangent space (q ⊕ δ)."""
    columns = []
    for i in range(robot.nv):
        delta = np.zeros(robot.nv)
        delta[i] = STEP
        plus = function(pin.integrate(robot.model, q, delta))
        minus = function(pin.integrate(robot.model, q, -delta))
        columns.append((plus - minus) / (2 * STEP))
    return np.column_stack(columns)


@pytest.fixture(scope="module")
def posture(talos_robot: Robot) -> np.ndarray:
    rng = np.random.default_rng(7)
    delta = np.zeros(talos_robot.nv)
    delta[:6] = rng.normal(scale=0.1, size=6)
    delta[6:] = rng.normal(scale=0.2, size=talos_robot.nj)
    return pin.integrate(talos_robot.model, talos_robot.q_default, delta)


def effector(talos_preset, talos_robot: Robot, name: str, wrench: np.ndarray) -> EffectorState:
    spec = talos_preset.effector(name)
    state = EffectorState(spec, talos_robot.frame_id(spec.frame))
    state.enabled = True
    state.wrench = np.asarray(wrench, dtype=float)
    return state


def derivative(robot: Robot, q: np.ndarray, contacts, base_wrench: np.ndarray | None = None) -> np.ndarray:
    """``D = ∂r/∂q`` as a SEIKO step computes it, at the contacts' state wrenches."""
    linearizer = Linearizer(robot.model, {c.name: c for c in contacts}, Variables.of(robot.nv, 6, contacts), robot.mass)
    return linearizer(robot.model.createData(), q, 0.002, base_wrench).E[:, : robot.nv]


def local_fixed_derivative(robot: Robot, q: np.ndarray, fext: ExternalForces) -> np.ndarray:
    """Pinocchio's derivative alone, every wrench in ``fext`` held fixed in its local frame."""
    return pin.computeStaticTorqueDerivatives(robot.model, robot.model.createData(), q, fext.fext).copy()


def residual_function(robot: Robot, contacts, world_forces: dict[str, np.ndarray]):
    """r(q) with plane wrenches fixed in their local frame and point forces fixed in the world."""
    model = robot.model
    data = model.createData()
    fext = ExternalForces(model)

    def residual(q: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, q)
        fext.clear()
        for contact in contacts:
            if contact.is_plane:
                fext.add_local(contact.frame_id, contact.wrench)
            else:
                rotation = data.oMf[contact.frame_id].rotation
                fext.add_local(contact.frame_id, rotation.T @ world_forces[contact.name])
        return static_residual(model, data, q, fext)

    return residual


def test_gravity_derivative_matches_finite_differences(talos_robot, posture):
    model, data = talos_robot.model, talos_robot.model.createData()
    analytic = pin.computeGeneralizedGravityDerivatives(model, data, posture)
    numeric = finite_difference(
        talos_robot, posture, lambda q: pin.computeGeneralizedGravity(model, data, q).copy()
    )
    assert np.max(np.abs(analytic - numeric)) < 1e-5 * max(1.0, np.max(np.abs(analytic)))


def test_static_torque_is_gravity_minus_jacobian_transpose_wrench(talos_preset, talos_robot, posture):
    model, data = talos_robot.model, talos_robot.model.createData()
    foot = effector(talos_preset, talos_robot, "left_foot", [10.0, -5.0, 400.0, 3.0, -2.0, 1.0])
    pin.computeJointJacobians(model, data, posture)
    pin.updateFramePlacements(model, data)
    fext = ExternalForces(model)
    fext.set_contacts(data, [foot])
    J_local = pin.getFrameJacobian(model, data, foot.frame_id, pin.ReferenceFrame.LOCAL)
    expected = pin.computeGeneralizedGravity(model, data, posture) - J_local.T @ foot.wrench
    assert np.allclose(static_residual(model, data, posture, fext), expected, atol=1e-9)


def test_plane_wrench_derivative_matches_finite_differences(talos_preset, talos_robot, posture):
    feet = [
        effector(talos_preset, talos_robot, "left_foot", [12.0, -4.0, 430.0, 5.0, -3.0, 0.5]),
        effector(talos_preset, talos_robot, "right_foot", [-8.0, 6.0, 410.0, -2.0, 4.0, -0.7]),
    ]
    analytic = derivative(talos_robot, posture, feet)
    numeric = finite_difference(talos_robot, posture, residual_function(talos_robot, feet, {}))
    scale = np.max(np.abs(analytic))
    assert scale > 100.0  # a meaningful Hessian–wrench product, not a zero matrix
    assert np.max(np.abs(analytic - numeric)) < 1e-6 * scale


def test_point_force_derivative_subtracts_the_world_fixed_correction(talos_preset, talos_robot, posture):
    """Point forces are fixed in the world: D0 − J_linᵀ[f_W]×J_ang is right, D0 + … is not."""
    model, data = talos_robot.model, talos_robot.model.createData()
    foot = effector(talos_preset, talos_robot, "left_foot", [5.0, 2.0, 500.0, 1.0, -1.0, 0.2])
    hand = effector(talos_preset, talos_robot, "left_hand", [10.0, -20.0, 80.0])
    pin.computeJointJacobians(model, data, posture)
    pin.updateFramePlacements(model, data)
    hand.contact_rotation = pin.rpy.rpyToMatrix(0.3, -1.2, 0.4)
    world_force = hand.contact_rotation @ hand.wrench
    fext = ExternalForces(model)
    fext.set_contacts(data, [foot, hand])
    J_hand = pin.getFrameJacobian(model, data, hand.frame_id, LWA)
    analytic = derivative(talos_robot, posture, [foot, hand])
    numeric = finite_difference(
        talos_robot, posture, residual_function(talos_robot, [foot, hand], {"left_hand": world_force})
    )
    scale = np.max(np.abs(analytic))
    assert np.max(np.abs(analytic - numeric)) < 1e-6 * scale
    correction = J_hand[:3].T @ skew(world_force) @ J_hand[3:]
    assert np.allclose(analytic, local_fixed_derivative(talos_robot, posture, fext) - correction, atol=1e-9)
    wrong_sign = analytic + 2 * correction
    assert np.max(np.abs(wrong_sign - numeric)) > 1.0


def test_world_and_local_point_corrections_are_equal(talos_robot, posture):
    """J^L_linᵀ [f_L]× J^L_ang = J^W_linᵀ [f_W]× J^W_ang, which is what the code uses."""
    model, data = talos_robot.model, talos_robot.model.createData()
    pin.computeJointJacobians(model, data, posture)
    pin.updateFramePlacements(model, data)
    frame = talos_robot.frame_id("left_hand_contact")
    R = data.oMf[frame].rotation
    f_world = np.array([3.0, -40.0, 25.0])
    J_w = pin.getFrameJacobian(model, data, frame, LWA)
    J_l = pin.getFrameJacobian(model, data, frame, pin.ReferenceFrame.LOCAL)
    local = J_l[:3].T @ skew(R.T @ f_world) @ J_l[3:]
    world = J_w[:3].T @ skew(f_world) @ J_w[3:]
    assert np.allclose(local, world, atol=1e-9)


def test_local_world_aligned_linear_jacobian_is_the_position_derivative(talos_robot, posture):
    model, data = talos_robot.model, talos_robot.model.createData()
    frame = talos_robot.frame_id("right_hand_contact")
    pin.computeJointJacobians(model, data, posture)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, frame, LWA)

    def position(q):
        pin.framesForwardKinematics(model, data, q)
        return data.oMf[frame].translation.copy()

    assert np.allclose(J[:3], finite_difference(talos_robot, posture, position), atol=1e-7)


def test_centroidal_map_rows_are_linear_then_angular(talos_robot, posture):
    model, data = talos_robot.model, talos_robot.model.createData()
    v = np.random.default_rng(3).normal(size=talos_robot.nv)
    Ag = pin.computeCentroidalMap(model, data, posture).copy()
    pin.computeCentroidalMomentum(model, data, posture, v)
    assert np.allclose(Ag @ v, data.hg.vector, atol=1e-9)
    # The linear part is the mass times the CoM velocity.
    pin.centerOfMass(model, data, posture, v)
    assert np.allclose((Ag @ v)[:3], talos_robot.mass * data.vcom[0], atol=1e-9)


def test_a_world_fixed_base_wrench_adds_its_rotation_terms(talos_robot: Robot, posture):
    """A known external wrench on the base (a payload: fixed in the world, not in the base frame)
    differentiates with ``J_linᵀ[f]×J_ang + J_angᵀ[τ]×J_ang`` subtracted; without it the
    derivative is off by tens of N."""
    model = talos_robot.model
    data = model.createData()
    wrench = np.array([10.0, -20.0, -80.0, 4.0, -5.0, 6.0])

    def residual(q: np.ndarray) -> np.ndarray:
        fext = ExternalForces(model)
        pin.forwardKinematics(model, data, q)
        fext.add_world_at_joint(1, data.oMi[1].rotation, wrench)
        return static_residual(model, data, q, fext)

    fext = ExternalForces(model)
    pin.forwardKinematics(model, data, posture)
    fext.add_world_at_joint(1, data.oMi[1].rotation, wrench)
    expected = finite_difference(talos_robot, posture, residual)
    analytic = derivative(talos_robot, posture, [], wrench)
    assert np.abs(analytic - expected).max() < 1e-5
    assert np.abs(local_fixed_derivative(talos_robot, posture, fext) - expected).max() > 1.0


def test_external_forces_add_up_on_a_joint_and_clear_to_zero(talos_robot: Robot):
    """Wrenches on frames of one joint add up (each mapped to the joint by its placement); a
    cleared vector holds nothing of the last step, so reusing it every step is safe."""
    model = talos_robot.model
    frame = talos_robot.frame_id("left_sole_link")
    joint = model.frames[frame].parentJoint
    first, second = np.array([1.0, -2.0, 300.0, 0.5, -0.4, 0.1]), np.array([-3.0, 4.0, 100.0, 0.2, 0.3, -0.2])
    fext = ExternalForces(model)
    fext.add_local(frame, first)
    fext.add_local(frame, second)
    at_joint = model.frames[frame].placement.toDualActionMatrix() @ (first + second)
    assert np.allclose(fext.fext[joint].vector, at_joint)
    fext.add_world_at_joint(1, np.eye(3), first)
    assert np.allclose(fext.fext[1].vector, first)
    fext.clear()
    assert all(not force.vector.any() for force in fext.fext)
    fext.add_local(frame, first)
    assert np.allclose(fext.fext[joint].vector, model.frames[frame].placement.toDualActionMatrix() @ first)
