"""ContactStability: the cone of the next wrench, with the switching's normal-force bounds."""

import numpy as np

from seiko.limits import ContactStability


def test_the_current_wrench_is_inside_and_a_pulling_rate_is_not(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    foot = seiko.effectors["left_foot"]
    limit = ContactStability(foot)
    rows = limit.rows(lin.variables)
    assert rows == 17
    G, lower, upper = np.zeros((rows, lin.variables.n)), np.zeros(rows), np.zeros(rows)
    limit.matrix(lin, G)
    limit.bounds(lin, lower, upper)
    x = np.zeros(lin.variables.n)
    assert np.all(lower <= G @ x + 1e-9) and np.all(G @ x <= upper + 1e-9)
    pull = x.copy()
    pull[lin.variables.of_contact("left_foot")][2] = 0.0
    columns = lin.variables.of_contact("left_foot")
    pull[columns.start + 2] = -2.0 * foot.normal_force / lin.dt  # the next normal force negative
    assert np.any(G @ pull < lower - 1e-9)
    assert limit.names(lin.variables)[0] == "left_foot/normal_force"
