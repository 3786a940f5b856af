"""EffectorPoseTask: the free effector's Jacobian, toward a norm-clamped pose error."""

import numpy as np
import pinocchio as pin
import pytest

from seiko.tasks import EffectorPoseTask


def test_the_target_is_the_clamped_pose_error_over_dt(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    hand = seiko.effectors["left_hand"]
    task = EffectorPoseTask(hand)
    A, b = np.zeros((6, lin.variables.n)), np.zeros(6)
    task.matrix(lin, A)
    task.target(lin, b)
    assert np.array_equal(A[:, : seiko.nv], lin.jacobians["left_hand"])
    placement = lin.data.oMf[hand.frame_id]
    error = hand.target_position - placement.translation
    clamp = hand.spec.clamp_position
    expected = error if np.linalg.norm(error) <= clamp else error * clamp / np.linalg.norm(error)
    assert np.allclose(b[:3], expected / lin.dt)
    turn = pin.log3(hand.target_rotation @ placement.rotation.T)
    assert np.linalg.norm(b[3:]) <= hand.spec.clamp_orientation / lin.dt + 1e-9
    assert np.allclose(b[3:] * lin.dt, turn) or np.linalg.norm(turn) > hand.spec.clamp_orientation
    assert task.weights() == pytest.approx([hand.spec.weight_position] * 3 + [hand.spec.weight_orientation] * 3)


def test_a_far_target_asks_for_a_bounded_velocity(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    hand = seiko.effectors["left_hand"]
    hand.target_position = lin.data.oMf[hand.frame_id].translation + np.array([10.0, 0.0, 0.0])
    b = np.zeros(6)
    EffectorPoseTask(hand).target(lin, b)
    assert np.linalg.norm(b[:3]) == pytest.approx(hand.spec.clamp_position / lin.dt)
    assert b[0] > 0.0
