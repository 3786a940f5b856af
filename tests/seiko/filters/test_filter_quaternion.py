"""Float-tuple quaternions against Pinocchio's rotations."""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from seiko.filters import quaternion

rotvecs = st.lists(st.floats(-1.0, 1.0), min_size=3, max_size=3).map(np.array)
angles = st.floats(0.0, math.pi - 1e-6)


def unit(axis):
    n = np.linalg.norm(axis)
    return axis / n if n > 1e-3 else np.array([0.0, 0.0, 1.0])


def rotation(axis, angle):
    return pin.exp3(angle * unit(axis))


def coeffs(R):
    return tuple(pin.Quaternion(R).coeffs().tolist())


@given(rotvecs, st.floats(0.0, math.pi))
def test_conversions_are_pinocchios_to_the_bit(axis, angle):
    """Both branches of the conversion (positive trace or not), and back."""
    R = rotation(axis, angle)
    q = quaternion.from_matrix(R.tolist())
    assert q == coeffs(R)
    assert np.array_equal(quaternion.to_matrix(q), pin.Quaternion(R).matrix())


def test_to_matrix_returns_a_new_rotation_matrix():
    R = rotation(np.array([1.0, 2.0, 3.0]), 2.5)
    out = quaternion.to_matrix(quaternion.from_matrix(R.tolist()))
    assert out.shape == (3, 3) and out.flags.writeable and out.flags.c_contiguous
    np.testing.assert_allclose(out, R, atol=1e-15)


@given(rotvecs, angles, rotvecs, angles, st.floats(0.0, 1.0), st.booleans())
def test_slerp_is_eigens_normalized_slerp_to_the_bit(axis_a, angle_a, axis_b, angle_b, t, flip):
    a, b = pin.Quaternion(rotation(axis_a, angle_a)), pin.Quaternion(rotation(axis_b, angle_b))
    if flip:  # the other sign of the same rotation
        b = pin.Quaternion(-b.coeffs())
    expected = a.slerp(t, b)
    expected.normalize()
    assert quaternion.slerp(tuple(a.coeffs().tolist()), tuple(b.coeffs().tolist()), t) == tuple(
        expected.coeffs().tolist()
    )


@given(rotvecs, angles, rotvecs, angles)
def test_offset_is_the_world_rotation_vector_between_two_rotations(axis_a, angle_a, axis_b, angle_b):
    Rb = rotation(axis_b, angle_b)
    Ra = rotation(axis_a, angle_a) @ Rb
    w = quaternion.offset(quaternion.from_matrix(Ra.tolist()), quaternion.from_matrix(Rb.tolist()))
    np.testing.assert_allclose(w, angle_a * unit(axis_a), atol=1e-12)
    np.testing.assert_allclose(pin.exp3(np.array(w)) @ Rb, Ra, atol=1e-14)


@pytest.mark.parametrize("angle", [0.0, 1e-300, 1e-9, 0.5, 3.0, math.pi - 1e-9, math.pi])
def test_offset_is_accurate_from_zero_to_pi_and_ignores_the_signs(angle):
    axis = np.array([2.0, -1.0, 0.5]) / math.sqrt(5.25)
    b = quaternion.from_matrix(pin.exp3(np.array([0.3, 0.1, -0.2])).tolist())
    half = 0.5 * angle
    e = (*(math.sin(half) * axis), math.cos(half))
    a = quaternion.multiply(e, b)
    expected = angle * axis if angle < math.pi else None
    for sa in (1.0, -1.0):
        for sb in (1.0, -1.0):
            w = quaternion.offset(tuple(sa * c for c in a), tuple(sb * c for c in b))
            if expected is not None:
                np.testing.assert_allclose(w, expected, rtol=1e-15, atol=1e-15)
            else:  # at π either direction is the shortest
                assert abs(abs(np.dot(w, axis)) - math.pi) < 1e-15


@given(rotvecs, st.floats(-4.0, 4.0), rotvecs, angles)
def test_moved_applies_a_world_rotation_vector(direction, scale, axis, angle):
    delta = scale * direction
    R = rotation(axis, angle)
    q = quaternion.moved(quaternion.from_matrix(R.tolist()), delta.tolist())
    np.testing.assert_allclose(quaternion.to_matrix(q), pin.exp3(delta) @ R, atol=1e-14)
    assert sum(c * c for c in q) == pytest.approx(1.0, abs=1e-15)


def test_moved_by_nothing_is_the_same_quaternion():
    q = quaternion.from_matrix(pin.exp3(np.array([0.1, 0.2, 0.3])).tolist())
    assert quaternion.moved(q, (0.0, 0.0, 0.0)) is q


def test_multiply_composes_like_the_matrices():
    Ra, Rb = pin.exp3(np.array([0.4, -1.0, 2.0])), pin.exp3(np.array([-0.3, 0.2, 0.9]))
    q = quaternion.multiply(quaternion.from_matrix(Ra.tolist()), quaternion.from_matrix(Rb.tolist()))
    np.testing.assert_allclose(quaternion.to_matrix(q), Ra @ Rb, atol=1e-15)
