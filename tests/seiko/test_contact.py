"""Contact stability cones: the rows of seiko_algorithm.md §4, checked against their meaning."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.contact import (
    plane_stability_matrix,
    point_stability_matrix,
    pyramid_friction,
    stability_bounds,
    stability_matrix,
)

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


def _effector_cone(contact: str, safety: float = 0.9):
    from seiko.preset import EffectorSpec

    spec = EffectorSpec("e", "frame", contact, friction=0.6, friction_safety=safety)
    M = stability_matrix(spec)
    lower, upper = stability_bounds(M.shape[0], 0.0, np.inf)
    return spec, M, lower, upper


@settings(max_examples=300, deadline=None)
@given(
    st.sampled_from(["point", "plane"]),
    st.floats(1.0, 500.0),
    st.floats(-1.0, 1.0),
    st.floats(-1.0, 1.0),
)
def test_every_force_the_qp_allows_is_inside_coulombs_cone_with_the_safety_factor(contact, fn, a, b):
    """The QP's friction pyramid is inscribed in ‖f_t‖ <= safety · μ · f_n: anything it
    accepts — its corners included — holds, where the reference's pyramid reaches √2 μ f_n."""
    spec, M, lower, upper = _effector_cone(contact)
    mu_p = pyramid_friction(spec)
    force = np.array([a * mu_p * fn, b * mu_p * fn, fn])
    wrench = force if contact == "point" else np.concatenate((force, np.zeros(3)))
    rows = M @ wrench
    assert np.all(rows >= lower - 1e-9) and np.all(rows <= upper + 1e-9)
    assert np.hypot(force[0], force[1]) <= spec.coulomb_friction * fn * (1.0 + 1e-12)


def test_the_pyramid_corner_touches_the_cone_and_the_full_mu_corner_is_refused():
    spec, M, lower, upper = _effector_cone("point", safety=1.0)
    fn = 100.0
    corner = np.array([1.0, 1.0, 0.0]) * spec.friction * fn / np.sqrt(2.0) + [0.0, 0.0, fn]
    assert np.hypot(*corner[:2]) == pytest.approx(spec.friction * fn)  # on Coulomb's cone
    assert np.all(M @ corner >= lower - 1e-9)
    outer = np.array([spec.friction * fn, spec.friction * fn, fn])  # the reference's corner: √2 μ f_n
    assert np.any(M @ outer < lower - 1e-9)


def test_the_yaw_rows_use_the_inscribed_pyramid():
    """A pure yaw torque is held up to μ_p (X + Y) f_n, not μ (X + Y) f_n."""
    spec, M, lower, upper = _effector_cone("plane")
    mu_p = pyramid_friction(spec)
    X, Y = spec.cop_half_size
    fn = 400.0

    def ok(tz):
        rows = M @ np.array([0.0, 0.0, fn, 0.0, 0.0, tz])
        return bool(np.all(rows >= lower - 1e-9) and np.all(rows <= upper + 1e-9))

    assert ok(0.99 * mu_p * (X + Y) * fn) and not ok(1.01 * mu_p * (X + Y) * fn)
