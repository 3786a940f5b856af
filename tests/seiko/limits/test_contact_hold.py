"""ContactHold: an enabled contact's Jacobian, its drift corrected in one step."""

import numpy as np

from seiko.limits import ContactHold


def test_a_plane_holds_six_rows_a_point_three_and_the_drift_is_undone(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    foot = seiko.effectors["left_foot"]
    hold = ContactHold(foot)
    A, b = np.zeros((6, lin.variables.n)), np.zeros(6)
    hold.matrix(lin, A)
    hold.rhs(lin, b)
    assert np.array_equal(A[:, : seiko.nv], lin.jacobians["left_foot"])
    assert np.abs(b).max() * lin.dt < 1e-6  # held where it was made
    foot.target_position = foot.target_position + np.array([0.0, 0.001, 0.0])
    hold.rhs(lin, b)
    assert np.allclose(b[:3] * lin.dt, [0.0, 0.001, 0.0], atol=1e-6)  # a 1 mm drift, corrected at once
    hand = seiko.effectors["left_hand"]
    hand.enabled = True
    assert ContactHold(hand).rows(lin.variables) == 3
