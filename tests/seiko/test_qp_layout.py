"""seiko.qp_layout: the stacking of the blocks into one QP, its compiled arithmetic included."""

import numpy as np
import pytest

from seiko._qp_layout import assemble_into, gram_into
from seiko.limits import ContactStability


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


def test_the_gram_product_is_the_weighted_normal_matrix():
    rng = np.random.default_rng(5)
    A, w = rng.normal(size=(7, 4)), rng.uniform(0.1, 3.0, 7)
    P = np.empty((4, 4))
    gram_into(A, w, P)
    assert np.allclose(P, A.T @ np.diag(w) @ A, rtol=1e-14, atol=1e-14)
    with pytest.raises(ValueError):
        gram_into(A, w[:-1], P)  # one weight per row
    with pytest.raises(ValueError):
        gram_into(A, w, np.empty((4, 4)).T)  # an output that is not C-contiguous


def test_constant_blocks_are_written_once_per_dt_and_again_when_dt_changes(moving):
    """The contact cones' rows (dt·M), the joint velocity and wrench rate bounds and the
    posture's weights depend on the contact set and dt alone: the layout writes them at its
    first state, keeps them at the next, and rewrites the rows at a new dt."""
    seiko = moving.seiko
    layout, lin = seiko.layout, seiko.linearization
    cones = [e for e in layout.inequalities if isinstance(e.block, ContactStability)]
    assert cones and all(e.block.constant_matrix for e in cones)
    first_lower = layout.build(lin).x_lower.copy()  # the problem's arrays are the layout's
    for entry in cones:
        columns = lin.variables.of_contact(entry.block.contact.name)
        assert np.array_equal(entry.matrix[:, columns], lin.dt * entry.block.contact.stability_matrix)
    for _ in range(3):
        assert moving.update(0.002).ok
    again = seiko.layout.build(seiko.linearization)
    assert seiko.layout is layout
    assert not np.array_equal(again.x_lower, first_lower)  # the joint position barrier moved
    # The constant parts of the bounds are the same values: the velocity limits still bind every joint.
    joints = lin.variables.joints
    assert np.all(again.x_upper[joints] <= seiko.v_max) and np.all(again.x_lower[joints] >= -seiko.v_max)
    layout.prepare(lin.__class__(**{**lin.__dict__, "dt": 0.004}))
    for entry in cones:
        columns = lin.variables.of_contact(entry.block.contact.name)
        assert np.array_equal(entry.matrix[:, columns], 0.004 * entry.block.contact.stability_matrix)


def test_the_equality_and_inequality_rows_are_one_buffer_the_problem_carries(moving):
    seiko = moving.seiko
    problem = seiko.layout.build(seiko.linearization)
    m_eq = problem.A.shape[0]
    assert problem.rows is not None and problem.rows.flags.c_contiguous
    assert np.shares_memory(problem.rows, problem.A) and np.shares_memory(problem.rows, problem.G)
    assert np.array_equal(problem.rows[:m_eq], problem.A) and np.array_equal(problem.rows[m_eq:], problem.G)
    problem.check_shapes()
