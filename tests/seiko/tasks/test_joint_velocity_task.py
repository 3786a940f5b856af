"""JointVelocityTask: every joint velocity toward zero, the base free."""

import numpy as np

from seiko.tasks import JointVelocityTask


def test_joint_velocities_go_to_zero_with_one_weight(moving):
    lin = moving.seiko.linearization
    task = JointVelocityTask(1000.0)
    assert task.columns(lin.variables) == slice(6, moving.seiko.nv)
    assert np.all(task.weights(lin) == 1000.0) and not task.target(lin).any()
