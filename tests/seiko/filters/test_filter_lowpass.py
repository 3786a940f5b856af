"""Tustin lowpass on vectors and rotations."""

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.filters import LowPass, LowPassRotation, lowpass_alpha


def test_alpha_is_the_tustin_coefficient_clamped():
    omega = 2 * math.pi * 2.0
    assert lowpass_alpha(2.0, 0.002) == pytest.approx((1 - omega * 0.001) / (1 + omega * 0.001))
    assert lowpass_alpha(2.0, 0.0) == 1.0
    assert lowpass_alpha(2.0, 1.0) == 0.0  # ω dt/2 > 1 would give a negative α


@pytest.mark.parametrize("cutoff, dt", [(2.0, 0.002), (10.0, 0.01), (0.5, 0.1)])
def test_vector_step_response_is_alpha_to_the_k(cutoff, dt):
    alpha = lowpass_alpha(cutoff, dt)
    filt = LowPass(cutoff, np.zeros(3))
    u = np.array([1.0, -2.0, 0.5])
    for k in range(1, 300):
        y = filt.update(u, dt)
        np.testing.assert_allclose(y, u * (1.0 - alpha**k), rtol=1e-9, atol=1e-15)


def test_scalar_and_first_input_initialization():
    filt = LowPass(2.0)
    assert filt.value is None
    assert filt.update(3.0, 0.002) == 3.0
    assert isinstance(filt.update(4.0, 0.002), float)
    filt.reset()
    assert filt.update(-1.0, 0.002) == -1.0


def test_reset_copies_its_argument():
    v = np.array([1.0, 2.0])
    filt = LowPass(2.0, v)
    v[:] = 0.0
    assert filt.value.tolist() == [1.0, 2.0]


@pytest.mark.parametrize("theta", [0.5, 2.0, math.pi - 1e-3])
def test_rotation_step_response_is_alpha_to_the_k(theta):
    """Slerp moves the remaining geodesic angle by a factor α per step."""
    dt, cutoff = 0.002, 2.0
    alpha = lowpass_alpha(cutoff, dt)
    axis = np.array([1.0, -1.0, 2.0]) / math.sqrt(6.0)
    start = pin.exp3(np.array([0.2, 0.1, -0.3]))
    target = pin.exp3(theta * axis) @ start
    filt = LowPassRotation(cutoff, start)
    for k in range(1, 400):
        R = filt.update(target, dt)
        np.testing.assert_allclose(pin.log3(R @ start.T), theta * (1.0 - alpha**k) * axis, atol=1e-9)


@settings(max_examples=30)
@given(st.lists(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3), min_size=1, max_size=20))
def test_slerp_state_stays_unit(rotvecs):
    filt = LowPassRotation(2.0, np.eye(3))
    for k in range(3000):
        filt.update(pin.exp3(np.array(rotvecs[k % len(rotvecs)])), 0.002)
        assert filt.quaternion.norm() == pytest.approx(1.0, abs=1e-14)
    R = filt.value
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-13)


def test_rotation_lowpass_takes_the_short_way():
    filt = LowPassRotation(2.0, np.eye(3))
    target = pin.exp3(np.array([0.0, 0.0, 3.0]))
    for _ in range(2000):
        R = filt.update(target, 0.002)
        assert 0.0 <= pin.log3(R)[2] <= 3.0 + 1e-12


def test_invalid_cutoff_is_rejected():
    with pytest.raises(ValueError):
        LowPass(0.0)
    with pytest.raises(ValueError):
        LowPassRotation(-1.0)


def test_returned_values_are_new_arrays_of_the_state_shape():
    filt = LowPass(2.0, np.zeros((2, 3)))
    out = filt.update(np.ones((2, 3)), 0.002)
    assert out.shape == (2, 3)
    out[:] = 7.0
    filt.value[:] = 7.0
    np.testing.assert_allclose(filt.value, 1.0 - lowpass_alpha(2.0, 0.002))


def test_changing_the_cutoff_changes_the_gain():
    filt = LowPass(2.0, 0.0)
    filt.update(1.0, 0.002)
    filt.cutoff_hz = 20.0
    filt.reset(0.0)
    assert filt.update(1.0, 0.002) == pytest.approx(1.0 - lowpass_alpha(20.0, 0.002))
    with pytest.raises(ValueError):
        filt.cutoff_hz = 0.0
