"""Velocity-command integration with a clamp around the state (push-mode normal force)."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.filters import FilterVelCommand, TrajectoryBangBangAcc, VelCommandParams

DT = 0.002


def test_defaults_are_the_push_mode_values():
    expected = VelCommandParams(clamp_radius=5.0, cutoff_freq=2.0, max_vel=10.0, max_acc=100.0)
    assert VelCommandParams() == expected


def test_first_update_starts_from_the_state():
    filt = FilterVelCommand()
    assert filt.value is None
    assert filt.update(DT, 0.0, 42.0) == 42.0
    assert filt.target == 42.0


def test_target_moves_at_the_commanded_rate_and_stops_at_the_radius():
    filt = FilterVelCommand()
    state = 50.0
    for k in range(1, 3001):
        filt.update(DT, 1.0, state)
        assert filt.target == pytest.approx(state + min(k * DT * 1.0, 5.0), abs=1e-9)
    # Six seconds later the output has settled on the clamped target.
    assert filt.value == pytest.approx(55.0, abs=1e-6)


def test_target_follows_a_moving_state():
    filt = FilterVelCommand()
    filt.update(DT, 0.0, 10.0)
    for _ in range(3000):
        filt.update(DT, 100.0, 10.0)
    assert filt.target == 15.0
    filt.update(DT, 0.0, 30.0)
    assert filt.target == 25.0


@settings(max_examples=40)
@given(st.lists(st.floats(-50.0, 50.0), min_size=1, max_size=20), st.floats(-100.0, 100.0))
def test_output_stays_within_the_radius_of_a_constant_state(rates, state):
    params = VelCommandParams()
    filt = FilterVelCommand(params)
    prev, prev_rate = state, 0.0
    for k, rate in enumerate(rates):
        for _ in range(50 + 37 * k % 200):
            out = filt.update(DT, rate, state)
            assert abs(filt.target - state) <= params.clamp_radius + 1e-12
            assert abs(out - state) <= params.clamp_radius + 1e-9
            out_rate = (out - prev) / DT
            assert abs(out_rate) <= params.max_vel + 1e-6
            assert abs(out_rate - prev_rate) <= params.max_acc * DT + 1e-6
            prev, prev_rate = out, out_rate


def test_output_is_lowpass_then_bang_bang():
    """A step of the clamped target: the rate-limited output lags the lowpassed target."""
    filt = FilterVelCommand(VelCommandParams(clamp_radius=5.0, max_vel=10.0, max_acc=100.0))
    filt.update(DT, 0.0, 0.0)
    filt.update(DT, 5.0 / DT, 0.0)  # the target jumps to the radius in one step
    outputs = [filt.update(DT, 0.0, 0.0) for _ in range(2000)]
    assert max(np.diff(outputs)) <= 10.0 * DT + 1e-12
    # Never faster than the rest-to-rest minimum-time profile to 5 N.
    traj = TrajectoryBangBangAcc(0.0, 0.0, 5.0, 0.0, 10.0, 100.0)
    assert all(o <= traj.position((k + 2) * DT) + 1e-12 for k, o in enumerate(outputs))
    assert outputs[-1] == pytest.approx(5.0, abs=1e-9)


def test_vectors_are_clamped_per_component():
    filt = FilterVelCommand(VelCommandParams(clamp_radius=1.0))
    state = np.array([0.0, 10.0])
    for _ in range(2000):
        out = filt.update(DT, np.array([2.0, -2.0]), state)
    assert filt.target.tolist() == [1.0, 9.0]
    assert out == pytest.approx([1.0, 9.0], abs=1e-6)


def test_reset_restarts_from_the_next_state():
    filt = FilterVelCommand()
    for _ in range(100):
        filt.update(DT, 10.0, 0.0)
    filt.reset()
    assert filt.update(DT, 0.0, 100.0) == 100.0


def test_invalid_params_are_rejected():
    with pytest.raises(ValueError):
        VelCommandParams(clamp_radius=-1.0)
    with pytest.raises(ValueError):
        VelCommandParams(max_vel=0.0)
