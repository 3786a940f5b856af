"""Norm clamps, sphere clamps and deadband."""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from seiko.filters import (
    clamp_each,
    clamp_norm,
    clamp_orientation_into_sphere,
    clamp_orientation_update_into_sphere,
    clamp_position_into_sphere,
    clamp_position_update_into_sphere,
    deadband_norm,
)

vec3 = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)
radii = st.floats(0.01, 0.5)


def dist(a, b):
    return float(np.linalg.norm(np.asarray(a) - np.asarray(b)))


def angle(R, C):
    return float(np.linalg.norm(pin.log3(R @ C.T)))


# --- norm clamps and deadband -------------------------------------------------------------------


@given(vec3, st.floats(0.0, 2.0))
def test_clamp_norm_bounds_the_norm_and_keeps_the_direction(e, m):
    out = clamp_norm(e, m)
    n = np.linalg.norm(e)
    assert np.linalg.norm(out) == pytest.approx(min(n, m), abs=1e-12)
    if n > m:
        np.testing.assert_allclose(out * n, e * m, atol=1e-12)
    else:
        assert np.array_equal(out, e)


def test_clamp_each_clips_components():
    assert clamp_each(np.array([0.3, -2.0, 1.0]), 0.5).tolist() == [0.3, -0.5, 0.5]


@given(vec3, st.floats(0.0, 1.0))
def test_deadband_norm_is_the_continuous_deadband(v, w):
    out = deadband_norm(v, w)
    n = np.linalg.norm(v)
    if n <= w:
        assert np.all(out == 0.0)
    else:
        assert np.linalg.norm(out) == pytest.approx(n - w, abs=1e-12)
        np.testing.assert_allclose(out * n, v * (n - w), atol=1e-12)


def test_deadband_norm_is_continuous_at_the_width():
    v = np.array([3.0, 4.0, 0.0])
    assert np.linalg.norm(deadband_norm(v, 5.0 - 1e-9)) == pytest.approx(1e-9)
    assert np.all(deadband_norm(v, 5.0) == 0.0)
    assert np.all(deadband_norm(np.zeros(3), 0.0) == 0.0)
    assert np.array_equal(deadband_norm(v, -1.0), v)


# --- position sphere clamp ----------------------------------------------------------------------


@given(vec3, radii, st.floats(0.0, 0.999), vec3, vec3)
def test_position_update_from_inside_stays_inside(center, radius, depth, direction, delta):
    if np.linalg.norm(direction) < 1e-3:
        direction = np.array([1.0, 0.0, 0.0])
    point = center + depth * radius * direction / np.linalg.norm(direction)
    out = clamp_position_update_into_sphere(center, radius, point, delta)
    assert dist(out, center) <= radius + 1e-12
    moved = out - point
    if np.linalg.norm(delta) >= 1e-6:
        # Along unit(δ), by at most |δ|.
        length = float(moved @ delta) / np.linalg.norm(delta)
        assert -1e-12 <= length <= np.linalg.norm(delta) + 1e-12
        np.testing.assert_allclose(moved, length * delta / np.linalg.norm(delta), atol=1e-12)
    if np.linalg.norm(delta) < 1e-6:
        assert np.array_equal(out, point)
    elif dist(point + delta, center) <= radius:
        np.testing.assert_allclose(out, point + delta, atol=1e-15)


def test_position_update_stops_on_the_sphere():
    center = np.array([1.0, 2.0, 3.0])
    out = clamp_position_update_into_sphere(center, 0.03, center, np.array([0.0, 0.1, 0.0]))
    np.testing.assert_allclose(out, center + [0.0, 0.03, 0.0], atol=1e-15)


def test_position_update_from_outside_moving_inward_is_allowed():
    center = np.zeros(3)
    point = np.array([0.1, 0.0, 0.0])
    out = clamp_position_update_into_sphere(center, 0.03, point, np.array([-0.05, 0.0, 0.0]))
    np.testing.assert_allclose(out, [0.05, 0.0, 0.0], atol=1e-15)
    # Crossing the whole sphere is capped at its far side.
    out = clamp_position_update_into_sphere(center, 0.03, point, np.array([-1.0, 0.0, 0.0]))
    np.testing.assert_allclose(out, [-0.03, 0.0, 0.0], atol=1e-15)


def test_position_update_from_outside_moving_outward_ends_on_the_sphere():
    """C++ semantics: the larger root is negative, so the point is pulled back along the line."""
    center = np.zeros(3)
    point = np.array([0.1, 0.0, 0.0])
    out = clamp_position_update_into_sphere(center, 0.03, point, np.array([0.01, 0.0, 0.0]))
    np.testing.assert_allclose(out, [0.03, 0.0, 0.0], atol=1e-15)


def test_position_update_missing_the_sphere_or_tiny_is_unchanged():
    center = np.zeros(3)
    point = np.array([0.1, 0.0, 0.0])
    sideways = clamp_position_update_into_sphere(center, 0.03, point, np.array([0.0, 0.01, 0.0]))
    assert np.array_equal(sideways, point)
    tiny = clamp_position_update_into_sphere(center, 0.03, center, np.array([1e-7, 0.0, 0.0]))
    assert np.array_equal(tiny, center)


@given(vec3, radii, vec3)
def test_position_projection(center, radius, point):
    out = clamp_position_into_sphere(center, radius, point)
    if dist(point, center) <= radius:
        assert np.array_equal(out, point)
    else:
        assert dist(out, center) == pytest.approx(radius, abs=1e-12)
        # On the segment from the center to the point.
        assert dist(out, center) + dist(out, point) == pytest.approx(dist(point, center), abs=1e-12)


def test_clamps_do_not_modify_their_arguments():
    center, point, delta = np.zeros(3), np.array([0.01, 0.0, 0.0]), np.array([1.0, 0.0, 0.0])
    for out in (
        clamp_position_update_into_sphere(center, 0.03, point, delta),
        clamp_position_into_sphere(center, 0.001, point),
        clamp_norm(point, 1.0),
    ):
        out[:] = 7.0
    assert point.tolist() == [0.01, 0.0, 0.0] and delta.tolist() == [1.0, 0.0, 0.0]


# --- orientation sphere clamp -------------------------------------------------------------------


def rotation(v):
    return pin.exp3(np.asarray(v, dtype=float))


@given(vec3, st.floats(0.05, 0.5), vec3, st.floats(0.0, 0.999), vec3, st.sampled_from([0.002, 0.05, 1.0]))
def test_orientation_update_from_inside_stays_inside(c, radius, w, depth, delta, scale):
    center = rotation(c)
    if np.linalg.norm(w) < 1e-3:
        w = np.array([0.0, 0.0, 1.0])
    point = rotation(depth * radius * w / np.linalg.norm(w)) @ center
    out = clamp_orientation_update_into_sphere(center, radius, point, scale * delta)
    # |log3(exp3(a) exp3(w))| <= |a + w| on SO(3): no slack needed beyond rounding.
    assert angle(out, center) <= radius + 1e-12
    np.testing.assert_allclose(out @ out.T, np.eye(3), atol=1e-12)


def test_orientation_update_on_one_axis_matches_the_position_rule():
    """About a single axis rotation vectors add exactly, so both clamps must agree."""
    axis = np.array([0.0, 0.6, 0.8])
    center = rotation(0.4 * axis)
    for start, step in [(0.0, 0.05), (0.15, 0.1), (0.3, 0.05), (0.3, -0.05), (-0.5, 0.2), (0.1, -1.0)]:
        point = rotation(start * axis) @ center
        out = clamp_orientation_update_into_sphere(center, 0.2, point, step * axis)
        expected = clamp_position_update_into_sphere(np.zeros(3), 0.2, start * axis, step * axis)
        np.testing.assert_allclose(pin.log3(out @ center.T), expected, atol=1e-12)


def test_orientation_update_applies_the_world_frame_delta():
    center = rotation([0.0, 0.0, 1.0])
    delta = np.array([0.01, -0.02, 0.0])
    out = clamp_orientation_update_into_sphere(center, 0.2, center, delta)
    np.testing.assert_allclose(out, rotation(delta) @ center, atol=1e-15)


def test_orientation_velocity_integration_saturates_at_the_radius():
    center = rotation([0.3, 0.2, 0.1])
    point = center
    for _ in range(2000):
        point = clamp_orientation_update_into_sphere(center, 0.2, point, 0.002 * np.array([1.0, 1.0, 0.0]))
        assert angle(point, center) <= 0.2 + 1e-12
    assert angle(point, center) == pytest.approx(0.2, abs=1e-12)


@given(vec3, st.floats(0.05, 0.5), vec3)
def test_orientation_projection(c, radius, w):
    center = rotation(c)
    point = rotation(3.0 * w) @ center
    out = clamp_orientation_into_sphere(center, radius, point)
    full = pin.log3(point @ center.T)
    distance = np.linalg.norm(full)
    if abs(distance - radius) < 1e-12:
        # On the sphere to rounding (run 230: 0.05999999999999999 by log3, just above 0.06 by the
        # quaternion offset the clamp uses): left as it is or projected onto itself.
        np.testing.assert_allclose(out, point, atol=1e-12)
    elif distance < radius:
        assert np.array_equal(out, point)
    else:
        # On the geodesic from the center towards the point, at the radius.
        np.testing.assert_allclose(pin.log3(out @ center.T), radius * full / np.linalg.norm(full), atol=1e-9)


def test_orientation_projection_near_pi():
    center = np.eye(3)
    point = rotation((math.pi - 1e-9) * np.array([0.0, 0.0, 1.0]))
    out = clamp_orientation_into_sphere(center, 0.2, point)
    assert angle(out, center) == pytest.approx(0.2, abs=1e-9)
