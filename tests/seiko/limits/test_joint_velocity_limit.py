"""JointVelocityLimit: ±v_max on every joint."""

import numpy as np

from seiko.limits import JointVelocityLimit


def test_the_box_is_the_velocity_limit(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    limit = JointVelocityLimit(seiko.v_max, seiko.robot.joint_names)
    lower, upper = limit.bounds(lin)
    assert np.array_equal(upper, seiko.v_max) and np.array_equal(lower, -seiko.v_max)
    assert limit.active_name(lin, 0, False) == f"velocity/{seiko.robot.joint_names[0]}"
