"""JointPositionBarrier: a step covers at most a tenth of the distance left to a limit."""

import numpy as np

from seiko.limits import JointPositionBarrier


def test_the_box_shrinks_with_the_distance_to_the_limits(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    barrier = JointPositionBarrier(seiko.q_lower, seiko.q_upper, 7, seiko.robot.joint_names, 0.1)
    lower, upper = barrier.bounds(lin)
    joints = seiko.q[7:]
    assert np.allclose(joints + lin.dt * upper, joints + 0.1 * (seiko.q_upper - joints))
    assert np.allclose(joints + lin.dt * lower, joints + 0.1 * (seiko.q_lower - joints))
    assert barrier.columns(lin.variables) == slice(6, seiko.nv)
    assert barrier.active_name(lin, 3, True) == f"position/{seiko.robot.joint_names[3]}"


def test_the_bimanual_arms_decelerate_into_their_limits(step_checked):
    """The bimanual QP has the barrier by construction: pushed against a joint limit, the arm
    approaches it exponentially (no joint ever covers more than a tenth of the distance left)."""
    from seiko.bimanual import BimanualQP
    from seiko.preset import load_preset

    arms = BimanualQP(load_preset("dual_panda"))
    arms.fade_in = 0.0
    arms.set_object_target(arms.object_position + np.array([0.0, 0.0, 1.0]))  # far above: limits bind
    previous = arms.q.copy()
    worst = 0.0
    for _ in range(2000):
        assert arms.update(0.002).ok
        gap = np.minimum(previous - arms.q_lower, arms.q_upper - previous)
        step = np.abs(arms.q - previous)
        near = gap < 0.05
        if near.any():
            worst = max(worst, float(np.max(step[near] / np.maximum(gap[near], 1e-12))))
        previous = arms.q.copy()
    assert worst <= 0.1 + 1e-9
