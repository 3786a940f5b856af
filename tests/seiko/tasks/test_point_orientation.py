"""PointOrientationTask: an enabled point turns toward its target orientation."""

import numpy as np
import pinocchio as pin
import pytest

from seiko.linearization import Variables
from seiko.tasks import PointOrientationTask


def test_rows_are_the_angular_jacobian_and_the_target_the_rotation_error(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    hand = seiko.effectors["right_hand"]
    hand.target_rotation = pin.exp3(np.array([0.0, 0.0, 0.05])) @ lin.data.oMf[hand.frame_id].rotation
    task = PointOrientationTask(hand)
    assert task.rows(Variables.of(seiko.nv, seiko.nb, [])) == 3
    A, b = np.zeros((3, lin.variables.n)), np.zeros(3)
    task.matrix(lin, A)
    task.target(lin, b)
    assert np.array_equal(A[:, : seiko.nv], lin.jacobians["right_hand"][3:])
    assert b * lin.dt == pytest.approx([0.0, 0.0, 0.05], abs=1e-9)
