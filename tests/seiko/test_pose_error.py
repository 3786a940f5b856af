"""seiko.pose_error: the compiled pose errors against Pinocchio's log3 and numpy."""

import math

import numpy as np
import pinocchio as pin
import pytest

from seiko.pose_error import position_error_into, rotation_error_into


def clamped(error: np.ndarray, max_norm: float, scale: float) -> np.ndarray:
    norm = np.linalg.norm(error)
    return scale * (error * (max_norm / norm) if norm > max_norm else error)


def test_the_errors_are_the_clamped_differences_scaled():
    rng = np.random.default_rng(7)
    out = np.empty(3)
    for _ in range(500):
        target_R, R = pin.exp3(rng.normal(size=3) * 1.5), pin.exp3(rng.normal(size=3) * 1.5)
        target_p, p = rng.normal(size=3), rng.normal(size=3)
        max_norm, scale = rng.uniform(0.01, 4.0), rng.uniform(1.0, 1000.0)
        rotation_error_into(target_R, R, max_norm, scale, out)
        expected = clamped(pin.log3(target_R @ R.T), max_norm, scale)
        assert np.allclose(out, expected, rtol=1e-12, atol=1e-9 * scale)
        position_error_into(target_p, p, max_norm, scale, out)
        assert np.allclose(out, clamped(target_p - p, max_norm, scale), rtol=1e-14, atol=0.0)


def test_no_clamp_at_infinity_and_no_error_without_a_difference():
    R = pin.exp3(np.array([0.3, -0.2, 0.5]))
    out = np.full(3, np.nan)
    rotation_error_into(R, R, math.inf, 500.0, out)
    assert np.allclose(out, np.zeros(3), atol=1e-12)  # R Rᵀ is I within rounding
    position_error_into(np.array([3.0, 0.0, 4.0]), np.zeros(3), math.inf, 2.0, out)
    assert np.array_equal(out, [6.0, 0.0, 8.0])
    position_error_into(np.array([3.0, 0.0, 4.0]), np.zeros(3), 1.0, 2.0, out)
    assert np.allclose(out, [1.2, 0.0, 1.6])


def test_views_of_any_strides_are_read_and_written_in_place():
    target = pin.exp3(np.array([0.1, 0.2, 0.3]))
    rotation = np.asfortranarray(pin.exp3(np.array([0.3, -0.2, 0.1])))
    rows = np.zeros(6)
    rotation_error_into(target.T, rotation, math.inf, 1.0, rows[3:])
    assert np.allclose(rows[3:], pin.log3(target.T @ rotation.T), atol=1e-15)
    assert np.array_equal(rows[:3], np.zeros(3))
    column = np.zeros((3, 2))
    position_error_into(np.arange(6.0)[::2], np.zeros(3), math.inf, 1.0, column[:, 1])
    assert np.array_equal(column[:, 1], [0.0, 2.0, 4.0])


@pytest.mark.parametrize(
    "call, message",
    [
        (lambda: position_error_into(np.zeros(2), np.zeros(3), 1.0, 1.0, np.zeros(3)), "target must be"),
        (lambda: position_error_into(np.zeros(3, np.float32), np.zeros(3), 1.0, 1.0, np.zeros(3)), "target must be"),
        (lambda: position_error_into(np.zeros(3), [0.0, 0.0, 0.0], 1.0, 1.0, np.zeros(3)), "position must be"),
        (lambda: rotation_error_into(np.eye(3), np.eye(3), 1.0, 1.0, np.zeros(6)), "out must be"),
        (lambda: rotation_error_into(np.eye(3), np.zeros((3, 4)), 1.0, 1.0, np.zeros(3)), "rotation must be"),
    ],
)
def test_wrong_arrays_raise_value_error(call, message):
    with pytest.raises(ValueError, match=message):
        call()


def test_a_read_only_output_or_a_non_number_is_refused():
    frozen = np.zeros(3)
    frozen.flags.writeable = False
    with pytest.raises(ValueError, match="out must be writable"):
        position_error_into(np.ones(3), np.zeros(3), 1.0, 1.0, frozen)
    assert np.array_equal(frozen, np.zeros(3))
    with pytest.raises(TypeError):
        position_error_into(np.ones(3), np.zeros(3), "far", 1.0, np.zeros(3))
    with pytest.raises(TypeError):
        rotation_error_into(np.eye(3), np.eye(3), 1.0, 1.0)
