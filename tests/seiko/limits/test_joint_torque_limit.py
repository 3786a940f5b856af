"""JointTorqueLimit: the next torques within ±τ_max."""

import numpy as np

from seiko.limits import JointTorqueLimit


def test_bounds_put_the_predicted_torques_within_the_limits(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    limit = JointTorqueLimit(seiko.tau_max, seiko.robot.joint_names)
    nj = seiko.nj
    G, lower, upper = np.zeros((nj, lin.variables.n)), np.zeros(nj), np.zeros(nj)
    limit.matrix(lin, G)
    limit.bounds(lin, lower, upper)
    assert np.allclose(G, lin.dt * lin.E_joint)
    x = np.zeros(lin.variables.n)  # at rest the next torques are the current ones: inside
    assert np.all(lower <= G @ x) and np.all(G @ x <= upper)
    assert np.allclose(lin.r0_joint + upper, seiko.tau_max) and np.allclose(lin.r0_joint + lower, -seiko.tau_max)
    assert limit.names(lin.variables)[0] == f"torque/{seiko.robot.joint_names[0]}"
