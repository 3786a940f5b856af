"""Contact stability cones: the rows of seiko_algorithm.md §4, checked against their meaning."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.contact import plane_stability_matrix, point_stability_matrix, stability_bounds

MU, X, Y = 0.6, 0.04, 0.03
PLANE = plane_stability_matrix(MU, X, Y)
LOWER, UPPER = stability_bounds(PLANE.shape[0], 0.0, np.inf)


def inside(wrench: np.ndarray, tolerance: float = 1e-9) -> bool:
    rows = PLANE @ wrench
    return bool(np.all(rows >= LOWER - tolerance) and np.all(rows <= UPPER + tolerance))


def corner_wrench(forces: np.ndarray) -> np.ndarray:
    """The wrench at the frame origin of four point forces at the rectangle's corners."""
    corners = np.array([[X, Y, 0.0], [X, -Y, 0.0], [-X, Y, 0.0], [-X, -Y, 0.0]])
    wrench = np.zeros(6)
    for p, f in zip(corners, forces):
        wrench[:3] += f
        wrench[3:] += np.cross(p, f)
    return wrench


friction_force = st.tuples(
    st.floats(0.0, 300.0), st.floats(-1.0, 1.0), st.floats(-1.0, 1.0)
).map(lambda t: np.array([t[1] * MU * t[0], t[2] * MU * t[0], t[0]]))


@settings(max_examples=300, deadline=None)
@given(st.lists(friction_force, min_size=4, max_size=4))
def test_any_sum_of_corner_forces_in_their_friction_pyramids_is_inside_the_cone(forces):
    """The cone is the set of wrenches of friction-pyramid forces at the corners (Caron 2015)."""
    assert inside(corner_wrench(np.array(forces)), tolerance=1e-7)


def test_each_kind_of_violation_leaves_the_cone():
    standing = np.array([0.0, 0.0, 400.0, 0.0, 0.0, 0.0])
    assert inside(standing)
    assert not inside(np.array([0.0, 0.0, -1.0, 0.0, 0.0, 0.0]))  # pulling
    assert not inside(standing + [MU * 400.0 + 1.0, 0, 0, 0, 0, 0])  # slipping in x
    assert not inside(standing + [0, -(MU * 400.0 + 1.0), 0, 0, 0, 0])  # slipping in y
    # CoP_x = -τy/fz beyond X, CoP_y = τx/fz beyond Y: tilting.
    assert inside(standing + [0, 0, 0, 0, -0.99 * X * 400.0, 0])
    assert not inside(standing + [0, 0, 0, 0, -1.01 * X * 400.0, 0])
    assert not inside(standing + [0, 0, 0, 1.01 * Y * 400.0, 0, 0])
    # Pure yaw torque up to μ (X + Y) fz is held, beyond it the foot spins.
    assert inside(standing + [0, 0, 0, 0, 0, 0.99 * MU * (X + Y) * 400.0])
    assert not inside(standing + [0, 0, 0, 0, 0, -1.01 * MU * (X + Y) * 400.0])


def test_normal_force_bounds_are_the_two_sided_first_row():
    lower, upper = stability_bounds(PLANE.shape[0], 100.0, 1000.0)
    assert (lower[0], upper[0]) == (100.0, 1000.0)
    assert np.all(lower[1:] == 0.0) and np.all(np.isinf(upper[1:]))


def test_point_pyramid():
    M = point_stability_matrix(0.5)
    lower, upper = stability_bounds(M.shape[0], 10.0, 150.0)

    def ok(f):
        rows = M @ np.asarray(f, dtype=float)
        return bool(np.all(rows >= lower - 1e-12) and np.all(rows <= upper + 1e-12))

    assert ok([4.0, -5.0, 10.0]) and ok([0.0, 0.0, 150.0])
    assert not ok([5.1, 0.0, 10.0]) and not ok([0.0, 0.0, 9.9]) and not ok([0.0, 0.0, 151.0])
