"""BaseEquilibrium: the base rows of the linearized residual vanish at the next state."""

import numpy as np

from seiko.limits import BaseEquilibrium


def test_rows_are_the_base_rows_of_the_equilibrium(moving):
    lin = moving.seiko.linearization
    limit = BaseEquilibrium()
    assert limit.rows(lin.variables) == 6
    A, b = np.zeros((6, lin.variables.n)), np.zeros(6)
    limit.matrix(lin, A)
    limit.rhs(lin, b)
    assert np.array_equal(A, lin.E[:6])
    assert np.allclose(lin.r0[:6] + lin.dt * b, 0.0)
    assert np.abs(lin.r0[:6]).max() < 1e-3  # SEIKO's state is in equilibrium to begin with
