"""``Linearizer``: the residual it reads back from the derivative pass is the static residual, the
wrench columns and poses are the frames', and bad arguments raise instead of corrupting memory."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from seiko.contact import EffectorState
from seiko.equilibrium import ExternalForces, static_residual
from seiko.linearization import Linearizer, Variables
from seiko.robot import Robot

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def contact(talos_preset, talos_robot: Robot, name: str, wrench: list[float]) -> EffectorState:
    spec = talos_preset.effector(name)
    state = EffectorState(spec, talos_robot.frame_id(spec.frame))
    state.enabled = True
    state.wrench = np.asarray(wrench, dtype=float)
    return state


def loaded_state(talos_preset, talos_robot: Robot):
    """Talos at a random configuration with feet (planes) and a hand (a point force in a tilted
    contact frame) loaded: its contacts and a fresh ``q``."""
    model = talos_robot.model
    rng = np.random.default_rng(11)
    delta = np.concatenate((rng.normal(scale=0.1, size=6), rng.normal(scale=0.2, size=talos_robot.nj)))
    q = pin.integrate(model, talos_robot.q_default, delta)
    feet = [
        contact(talos_preset, talos_robot, "left_foot", [12.0, -4.0, 430.0, 5.0, -3.0, 0.5]),
        contact(talos_preset, talos_robot, "right_foot", [-8.0, 6.0, 410.0, -2.0, 4.0, -0.7]),
    ]
    hand = contact(talos_preset, talos_robot, "left_hand", [10.0, -20.0, 80.0])
    hand.contact_rotation = pin.rpy.rpyToMatrix(0.3, -1.2, 0.4)
    return q, [*feet, hand]


def test_the_residual_is_the_static_torque_of_every_wrench_on_the_robot(talos_preset, talos_robot: Robot):
    """Feet (planes), a hand (a point force in a tilted contact frame) and a base payload."""
    model = talos_robot.model
    q, contacts = loaded_state(talos_preset, talos_robot)
    base_wrench = np.array([10.0, -20.0, -80.0, 4.0, -5.0, 6.0])
    variables = Variables.of(talos_robot.nv, 6, contacts)
    linearizer = Linearizer(model, {c.name: c for c in contacts}, variables, talos_robot.mass)
    lin = linearizer(model.createData(), q, 0.002, base_wrench)

    reference = model.createData()
    pin.framesForwardKinematics(model, reference, q)
    fext = ExternalForces(model)
    fext.set_contacts(reference, contacts)
    fext.add_world_at_joint(1, reference.oMi[1].rotation, base_wrench)
    expected = static_residual(model, reference, q, fext)
    assert np.abs(expected).max() > 10.0  # a loaded state, not a zero vector
    assert np.allclose(lin.r0, expected, atol=1e-9)


def test_the_wrench_columns_map_each_contact_wrench_and_the_poses_are_the_frames(talos_preset, talos_robot: Robot):
    """E's columns of a plane are ``−J^Lᵀ`` (its wrench is local to the frame), those of a point
    ``−J^W_linᵀ C``; ``pose`` is the frame's world placement at this state, read-only."""
    model = talos_robot.model
    q, contacts = loaded_state(talos_preset, talos_robot)
    variables = Variables.of(talos_robot.nv, 6, contacts)
    lin = Linearizer(model, {c.name: c for c in contacts}, variables, talos_robot.mass)(model.createData(), q, 0.002)
    reference = model.createData()
    pin.computeJointJacobians(model, reference, q)
    pin.updateFramePlacements(model, reference)
    for contact, columns in zip(contacts, variables.slices):
        placement = reference.oMf[contact.frame_id]
        position, rotation = lin.pose(contact)
        assert np.allclose(position, placement.translation) and np.allclose(rotation, placement.rotation)
        assert not position.flags.writeable and not rotation.flags.writeable
        if contact.is_plane:
            local = pin.getFrameJacobian(model, reference, contact.frame_id, pin.ReferenceFrame.LOCAL)
            assert np.allclose(lin.E[:, columns], -local.T, atol=1e-12)
        else:
            world = pin.getFrameJacobian(model, reference, contact.frame_id, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            assert np.allclose(lin.E[:, columns], -world[:3].T @ contact.contact_rotation, atol=1e-12)
        assert np.allclose(lin.jacobians[contact.name], pin.getFrameJacobian(model, reference, contact.frame_id, LWA))


def test_the_centroidal_terms_are_pinocchios(talos_preset, talos_robot: Robot):
    model = talos_robot.model
    q, contacts = loaded_state(talos_preset, talos_robot)
    lin = Linearizer(model, {c.name: c for c in contacts}, Variables.of(talos_robot.nv, 6, contacts), talos_robot.mass)(
        model.createData(), q, 0.002
    )
    reference = model.createData()
    Ag = pin.computeCentroidalMap(model, reference, q)
    assert np.allclose(lin.momentum_map, Ag) and np.allclose(lin.com, reference.com[0])
    assert np.allclose(lin.com_jacobian, pin.jacobianCenterOfMass(model, reference, q), atol=1e-9)
    fixed = Linearizer(model, {c.name: c for c in contacts}, Variables.of(talos_robot.nv, 6, contacts), talos_robot.mass,
                       momentum=False)(model.createData(), q, 0.002)
    assert fixed.momentum_map is None and fixed.com_jacobian is None


def test_wrong_sizes_raise_value_errors(talos_preset, talos_robot: Robot):
    """The compiled kernel checks every size before it writes: a wrong q, contact wrench or base
    wrench is a ValueError, not a read past an array."""
    model = talos_robot.model
    q, contacts = loaded_state(talos_preset, talos_robot)
    linearizer = Linearizer(model, {c.name: c for c in contacts}, Variables.of(talos_robot.nv, 6, contacts), talos_robot.mass)
    with pytest.raises(ValueError, match="q has"):
        linearizer(model.createData(), q[:-1], 0.002)
    contacts[0].wrench = np.zeros(3)
    with pytest.raises(ValueError, match="wrenches"):
        linearizer(model.createData(), q, 0.002)
    with pytest.raises(ValueError, match="base wrench"):
        contacts[0].wrench = np.zeros(6)
        linearizer(model.createData(), q, 0.002, np.zeros(4))


def test_a_linearization_stays_valid_through_the_next_call(talos_preset, talos_robot: Robot):
    """Two sets of buffers in turn: the one a step builds from is not touched while the next
    state's is prepared; the call after that reuses it (what the docstring promises)."""
    model = talos_robot.model
    q, contacts = loaded_state(talos_preset, talos_robot)
    linearizer = Linearizer(model, {c.name: c for c in contacts}, Variables.of(talos_robot.nv, 6, contacts), talos_robot.mass)
    first = linearizer(model.createData(), q, 0.002)
    r0, E, com = first.r0.copy(), first.E.copy(), first.com.copy()
    moved = pin.integrate(model, q, np.full(model.nv, 0.05))
    second = linearizer(model.createData(), moved, 0.004)
    assert second is not first and first.dt == 0.002 and first.q is q
    assert np.array_equal(first.r0, r0) and np.array_equal(first.E, E) and np.array_equal(first.com, com)
    assert not np.allclose(second.r0, r0)  # another state: other numbers
    assert np.allclose(second.com_jacobian, pin.jacobianCenterOfMass(model, model.createData(), moved), atol=1e-9)
    third = linearizer(model.createData(), q, 0.002)
    assert third is first and np.allclose(third.r0, r0, atol=1e-12)
