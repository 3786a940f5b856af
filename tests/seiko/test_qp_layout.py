"""seiko.qp_layout: the stacking of the blocks into one QP, its compiled arithmetic included."""

import numpy as np
import pytest

from seiko._qp_layout import assemble_into


def assemble(P_dense, A, w, b, diagonal, dw, db, box, lo, hi):
    n = P_dense.shape[0]
    out = np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n)
    assemble_into(P_dense, A, w, b, np.asarray(diagonal, dtype=np.int64), np.asarray(dw, float), np.asarray(db, float),
                  np.asarray(box, dtype=np.int64), np.asarray(lo, float), np.asarray(hi, float), *out)
    return out


def test_p_c_and_the_bounds_are_the_layouts_equations():
    rng = np.random.default_rng(3)
    n, m = 5, 4
    A, w, b = rng.normal(size=(m, n)), rng.uniform(0.1, 2.0, m), rng.normal(size=m)
    P_dense = A.T @ np.diag(w) @ A
    # Two diagonal tasks on overlapping columns (as joint velocity and posture on the joints) add up.
    diagonal, dw, db = [1, 2, 3, 2, 3], [0.5, 0.5, 0.5, 2.0, 3.0], [0.0, 0.0, 0.0, 1.0, -1.0]
    box, lo, hi = [0, 1, 1, 4], [-1.0, -2.0, -1.5, 0.0], [1.0, 2.0, 0.5, np.inf]
    P, c, x_lower, x_upper = assemble(P_dense, A, w, b, diagonal, dw, db, box, lo, hi)
    expected_P = P_dense.copy()
    expected_c = -A.T @ (w * b)
    for i, weight, target in zip(diagonal, dw, db):
        expected_P[i, i] += weight
        expected_c[i] -= weight * target
    assert np.allclose(P, expected_P, rtol=1e-15, atol=0.0)
    assert np.allclose(c, expected_c, rtol=1e-14, atol=1e-15)
    assert np.array_equal(x_lower, [-1.0, -1.5, -np.inf, -np.inf, 0.0])  # the tightest of the bounds on each column
    assert np.array_equal(x_upper, [1.0, 0.5, np.inf, np.inf, np.inf])


def test_a_nan_bound_stays_nan_and_is_never_dropped():
    P_dense, A = np.eye(2), np.zeros((0, 2))
    _, _, x_lower, x_upper = assemble(P_dense, A, np.zeros(0), np.zeros(0), [], [], [], [0, 0, 1], [np.nan, -1.0, -1.0], [1.0, 1.0, np.nan])
    assert np.isnan(x_lower[0]) and x_lower[1] == -1.0
    assert x_upper[0] == 1.0 and np.isnan(x_upper[1])


def test_wrong_buffers_are_refused():
    n = 3
    good = [np.eye(n), np.zeros((1, n)), np.ones(1), np.zeros(1), np.array([0], np.int64), np.ones(1), np.zeros(1),
            np.zeros(0, np.int64), np.zeros(0), np.zeros(0), np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n)]
    assemble_into(*good)
    for index, bad, error in [
        (0, np.zeros((n, n - 1)), ValueError),  # not square
        (1, np.zeros((1, n + 1)), ValueError),  # A's columns are not the variables
        (4, np.array([0], np.int32), ValueError),  # column indices are int64
        (4, np.array([n], np.int64), IndexError),  # a column outside the variables
        (10, np.empty((n, n)).T, ValueError),  # an output that is not C-contiguous
        (11, np.empty(n + 1), ValueError),
    ]:
        arguments = list(good)
        arguments[index] = bad
        with pytest.raises(error):
            assemble_into(*arguments)
    with pytest.raises(TypeError):
        assemble_into(*good[:-1])
