"""Minimum-time bang-bang trajectory and the filters built on it."""

import math
import sys

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.filters import FilterBangBangAcc, FilterBangBangAccRotation, TrajectoryBangBangAcc

EPS = 1e-9

limits = st.tuples(st.floats(0.05, 5.0), st.floats(0.05, 20.0))
positions = st.floats(-5.0, 5.0)
fractions = st.floats(-1.0, 1.0)


def rest_to_rest_time(distance, vmax, amax):
    """Closed form: triangular if the peak velocity stays below vmax, else trapezoidal."""
    distance = abs(distance)
    if distance <= vmax * vmax / amax:
        return 2.0 * math.sqrt(distance / amax)
    return distance / vmax + vmax / amax


def max_reachable(T, v0, v1, vmax, amax):
    """Largest displacement reachable in exactly T from v0 to v1 under the limits.

    It is the integral of the pointwise-largest admissible velocity profile
    min(v0 + a t, vmax, v1 + a (T - t)), which is piecewise linear: integrate it exactly
    between its breakpoints.
    """
    def profile(t):
        return min(v0 + amax * t, vmax, v1 + amax * (T - t))

    breaks = {0.0, T, (vmax - v0) / amax, T - (vmax - v1) / amax, (v1 - v0 + amax * T) / (2 * amax)}
    ts = sorted(t for t in breaks if 0.0 <= t <= T)
    return sum(0.5 * (profile(a) + profile(b)) * (b - a) for a, b in zip(ts, ts[1:]))


def reachable(T, d, v0, v1, vmax, amax, tol):
    if abs(v1 - v0) > amax * T + tol:
        return False
    upper = max_reachable(T, v0, v1, vmax, amax)
    lower = -max_reachable(T, -v0, -v1, vmax, amax)
    return lower - tol <= d <= upper + tol


def sample_times(traj, n=400):
    T = traj.duration
    return np.concatenate([np.linspace(0.0, T, n), [T + 0.5]])


# --- trajectory ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "distance, vmax, amax",
    [(0.5, 1.0, 1.0), (1.0, 1.0, 1.0), (3.0, 1.0, 1.0), (-0.02, 0.2, 2.0), (-2.0, 0.2, 2.0), (0.0, 1.0, 1.0)],
)
def test_rest_to_rest_takes_the_analytic_minimum_time(distance, vmax, amax):
    traj = TrajectoryBangBangAcc(0.3, 0.0, 0.3 + distance, 0.0, vmax, amax)
    T = rest_to_rest_time(distance, vmax, amax)
    assert traj.duration == pytest.approx(T, abs=1e-12)
    assert traj.state(T)[:2] == pytest.approx((0.3 + distance, 0.0), abs=1e-12)
    peak = max(abs(traj.velocity(t)) for t in np.linspace(0, T, 1001))
    assert peak == pytest.approx(min(vmax, math.sqrt(abs(distance) * amax)), rel=1e-3, abs=1e-12)


@given(positions, positions, limits)
def test_rest_to_rest_time_matches_closed_form(p0, p1, lim):
    vmax, amax = lim
    traj = TrajectoryBangBangAcc(p0, 0.0, p1, 0.0, vmax, amax)
    assert traj.duration == pytest.approx(rest_to_rest_time(p1 - p0, vmax, amax), rel=1e-9, abs=1e-12)


@given(positions, fractions, positions, fractions, limits)
def test_trajectory_respects_limits_and_reaches_the_goal(p0, f0, p1, f1, lim):
    vmax, amax = lim
    v0, v1 = f0 * vmax, f1 * vmax
    traj = TrajectoryBangBangAcc(p0, v0, p1, v1, vmax, amax)
    assert traj.state(0.0)[:2] == (p0, v0)
    p_end, v_end, _ = traj.state(traj.duration)
    assert p_end == pytest.approx(p1, abs=1e-9) and v_end == pytest.approx(v1, abs=1e-9)
    ts = sample_times(traj)
    states = np.array([traj.state(t) for t in ts])
    assert np.all(np.abs(states[:, 1]) <= vmax + EPS)
    assert np.all(np.abs(states[:, 2]) <= amax + EPS)
    # Continuity: velocity is amax-Lipschitz, position integrates velocity.
    dt = np.diff(ts)
    assert np.all(np.abs(np.diff(states[:, 1])) <= amax * dt + 1e-9)
    mid_vel = 0.5 * (states[1:, 1] + states[:-1, 1])
    assert np.all(np.abs(np.diff(states[:, 0]) - mid_vel * dt) <= 0.25 * amax * dt**2 + 1e-9)


@settings(max_examples=150)
@given(positions, fractions, positions, fractions, limits)
def test_trajectory_duration_is_minimal(p0, f0, p1, f1, lim):
    """No shorter duration admits a profile from (p0, v0) to (p1, v1): checked on the exact
    reachable interval of positions, an argument independent of the planner."""
    vmax, amax = lim
    v0, v1 = f0 * vmax, f1 * vmax
    d = p1 - p0
    T = TrajectoryBangBangAcc(p0, v0, p1, v1, vmax, amax).duration
    assert reachable(T, d, v0, v1, vmax, amax, tol=1e-7)
    # Below the smallest normal float, rounding is absolute: T·(1 − 1e-3) may round back to T,
    # and reachable() itself is no longer exact. Subnormal durations are checked as reachable only.
    shorter_durations = np.linspace(0.0, T * (1.0 - 1e-3), 200)[1:] if T >= sys.float_info.min else []
    for shorter in shorter_durations:
        assert not reachable(shorter, d, v0, v1, vmax, amax, tol=0.0), shorter


@given(positions, st.floats(1.0, 10.0), positions, limits)
def test_trajectory_brakes_an_initial_velocity_beyond_the_limit(p0, excess, p1, lim):
    vmax, amax = lim
    v0 = -excess * vmax if p1 > p0 else excess * vmax
    traj = TrajectoryBangBangAcc(p0, v0, p1, 0.0, vmax, amax)
    t_brake = (abs(v0) - vmax) / amax
    for t in np.linspace(0.0, t_brake, 20):
        assert abs(traj.velocity(t)) == pytest.approx(abs(v0) - amax * t, abs=1e-9)
    ts = sample_times(traj)
    after = [abs(traj.velocity(t)) for t in ts if t >= t_brake]
    assert max(after) <= vmax + EPS
    assert traj.state(traj.duration)[:2] == pytest.approx((p1, 0.0), abs=1e-9)


def test_trajectory_reaches_a_final_velocity_beyond_the_limit():
    traj = TrajectoryBangBangAcc(0.0, 0.0, 10.0, 3.0, 1.0, 2.0)
    assert traj.state(traj.duration)[:2] == pytest.approx((10.0, 3.0), abs=1e-12)
    # Only the final ramp from vmax up to v1 exceeds vmax.
    t_ramp = (3.0 - 1.0) / 2.0
    assert all(abs(traj.velocity(t)) <= 1.0 + EPS for t in np.linspace(0, traj.duration - t_ramp, 200))


def test_trajectory_extrapolates_at_constant_velocity():
    traj = TrajectoryBangBangAcc(1.0, 0.5, 2.0, -0.25, 1.0, 1.0)
    assert traj.state(-2.0) == (1.0 - 1.0, 0.5, 0.0)
    assert traj.state(traj.duration + 2.0) == pytest.approx((2.0 - 0.5, -0.25, 0.0))


@pytest.mark.parametrize(
    "vmax, amax", [(0.0, 1.0), (1.0, 0.0), (-1.0, 1.0), (math.inf, 1.0), (1.0, math.nan)]
)
def test_invalid_limits_are_rejected(vmax, amax):
    with pytest.raises(ValueError):
        TrajectoryBangBangAcc(0.0, 0.0, 1.0, 0.0, vmax, amax)
    with pytest.raises(ValueError):
        FilterBangBangAcc(vmax, amax)


# --- vector filter ------------------------------------------------------------------------------


@pytest.mark.parametrize("goal", [0.013, 0.5, -1.7])
def test_filter_follows_the_minimum_time_trajectory_and_stops(goal):
    vmax, amax, dt = 0.2, 2.0, 0.002
    filt = FilterBangBangAcc(vmax, amax, 0.0)
    traj = TrajectoryBangBangAcc(0.0, 0.0, goal, 0.0, vmax, amax)
    n = math.ceil(traj.duration / dt) + 5
    values = [filt.update(goal, dt) for _ in range(n)]
    expected = [traj.position((k + 1) * dt) for k in range(n)]
    assert values == pytest.approx(expected, abs=1e-9)
    assert values[-1] == goal and filt.velocity == 0.0
    # Monotone approach, no overshoot.
    signed = np.sign(goal) * np.array(values)
    assert np.all(np.diff(signed) >= -1e-15) and np.all(signed <= abs(goal))


@given(positions, positions, st.integers(1, 200), positions, limits, st.floats(0.2, 1.0), st.floats(1e-4, 2.0))
def test_filter_step_is_the_trajectory_evaluated_at_dt(p0, via, n, goal, lim, slow_down, dt):
    """From any moving state, one step lands where the minimum-time trajectory to (goal, 0) is
    after dt, the velocity state being first clamped to the (possibly lowered) limit."""
    vmax, amax = lim
    filt = FilterBangBangAcc(vmax, amax, p0)
    for _ in range(n):
        filt.update(via, 0.01)
    filt.max_vel = slow_down * vmax
    p, v = filt.value, filt.velocity
    v_clamped = max(-filt.max_vel, min(filt.max_vel, v))
    traj = TrajectoryBangBangAcc(p, v_clamped, goal, 0.0, filt.max_vel, amax)
    assert filt.update(goal, dt) == pytest.approx(traj.position(dt), abs=1e-9)
    assert filt.velocity == pytest.approx(traj.velocity(dt), abs=1e-9)


def test_filter_on_vectors_is_per_component():
    filt = FilterBangBangAcc(1.0, 1.0, np.zeros(2))
    for _ in range(60):
        out = filt.update(np.array([1.0, -3.0]), 0.05)
    # Each component runs its own rest-to-rest profile (2 s and 4 s long); at t = 3 s the
    # second one has 1 s of deceleration (0.5) left.
    assert out == pytest.approx([1.0, -3.0 + 0.5 * 1.0 * 1.0], abs=1e-9)
    assert isinstance(out, np.ndarray) and out.shape == (2,)


@settings(max_examples=60)
@given(
    st.lists(st.floats(-1.0, 1.0), min_size=1, max_size=30),
    limits,
    st.sampled_from([0.002, 0.01, 0.1]),
)
def test_filter_never_exceeds_its_limits(goals, lim, dt):
    vmax, amax = lim
    filt = FilterBangBangAcc(vmax, amax, np.zeros(3))
    pos, vel = filt.value, filt.velocity
    for k, g in enumerate(goals):
        goal = np.array([g, -g, 0.5 * g])
        for _ in range(1 + k % 7):
            new_pos = filt.update(goal, dt)
            new_vel = filt.velocity
            assert np.all(np.abs(new_vel) <= vmax + EPS)
            assert np.all(np.abs(new_vel - vel) <= amax * dt + EPS)
            assert np.all(np.abs(new_pos - pos) <= vmax * dt + EPS)
            pos, vel = new_pos, new_vel


def test_filter_tolerates_a_lowered_velocity_limit_while_moving():
    filt = FilterBangBangAcc(1.0, 1.0, 0.0)
    for _ in range(100):
        filt.update(10.0, 0.02)
    assert filt.velocity == pytest.approx(1.0)
    filt.max_vel = 0.1
    prev = filt.value
    for _ in range(5000):
        value = filt.update(10.0, 0.02)
        assert abs(filt.velocity) <= 0.1 + EPS and value - prev <= 0.1 * 0.02 + EPS
        prev = value
    assert value == 10.0


def test_filter_initializes_on_first_input_and_ignores_non_positive_dt():
    filt = FilterBangBangAcc(1.0, 1.0)
    assert filt.value is None
    assert filt.update(2.5, 0.01) == 2.5
    assert filt.update(3.0, 0.0) == 2.5
    filt.reset(np.array([1.0, 2.0]))
    assert filt.velocity.tolist() == [0.0, 0.0]


@pytest.mark.parametrize("size", [2, 3])
def test_a_goal_of_another_size_is_an_error(size):
    filt = FilterBangBangAcc(1.0, 1.0, np.zeros(size))
    with pytest.raises(ValueError):
        filt.update(np.zeros(size + 1), 0.01)


# --- rotation filter ----------------------------------------------------------------------------


def run_rotation(filt, target, dt, steps):
    rots, omegas = [filt.value], [filt.velocity]
    for _ in range(steps):
        rots.append(filt.update(target, dt))
        omegas.append(filt.velocity)
    return rots, omegas


def unit(v):
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


@pytest.mark.parametrize(
    "rotvec",
    [
        [0.3, -0.2, 0.1],
        [0.0, 0.0, 2.0],
        (math.pi - 1e-6) * unit([1.0, 2.0, -0.5]),
        math.pi * unit([0.0, 1.0, 1.0]),
        math.pi * np.array([1.0, 0.0, 0.0]),
    ],
)
def test_rotation_filter_respects_limits_and_converges(rotvec):
    vmax, amax, dt = 1.0, 3.0, 0.002
    start = pin.exp3(np.array([0.1, 0.0, -0.2]))
    target = pin.exp3(np.asarray(rotvec, dtype=float)) @ start
    filt = FilterBangBangAccRotation(vmax, amax, start)
    rots, omegas = run_rotation(filt, target, dt, steps=3000)
    for k in range(len(rots) - 1):
        step = pin.log3(rots[k + 1] @ rots[k].T)
        # The step is exactly the per-axis displacement, bounded by vmax·dt per world axis.
        assert np.all(np.abs(step) <= vmax * dt + EPS)
        assert np.all(np.abs(omegas[k + 1] - omegas[k]) <= amax * dt + EPS)
    assert np.linalg.norm(pin.log3(target @ rots[-1].T)) < 1e-9
    assert np.all(omegas[-1] == 0.0)
    np.testing.assert_allclose(rots[-1] @ rots[-1].T, np.eye(3), atol=1e-12)


def test_rotation_filter_single_axis_matches_the_scalar_trajectory():
    vmax, amax, dt = 1.0, 3.0, 0.002
    filt = FilterBangBangAccRotation(vmax, amax, np.eye(3))
    target = pin.exp3(np.array([0.0, 0.0, 1.2]))
    traj = TrajectoryBangBangAcc(0.0, 0.0, 1.2, 0.0, vmax, amax)
    for k in range(1, 1000):
        angle = pin.log3(filt.update(target, dt))[2]
        assert angle == pytest.approx(traj.position(k * dt), abs=1e-9)


def test_returned_rotations_are_new_arrays():
    filt = FilterBangBangAccRotation(1.0, 3.0, np.eye(3))
    out = filt.update(pin.exp3(np.array([0.0, 0.0, 1.0])), 0.002)
    expected = out.copy()
    out[:] = 0.0
    filt.value[:] = 0.0
    np.testing.assert_array_equal(filt.value, expected)


def test_rounding_never_forces_a_detour():
    """0.08 is 2e-17 short of the direct braking distance from 0.5 to 0.3 m/s; a detour through
    negative velocity would take 1.2 s longer."""
    traj = TrajectoryBangBangAcc(0.0, 0.5, 0.08, 0.3, 1.0, 1.0)
    assert traj.duration == pytest.approx(0.2)
    assert min(traj.velocity(t) for t in np.linspace(0.0, 0.2, 101)) == pytest.approx(0.3)


def test_a_direct_distance_lost_to_underflow_never_forces_a_detour():
    """v1²/2 underflows to a subnormal for v1 = 2.5e-161: d = 0 is the direct move, within
    rounding; a detour through negative velocity would take 2.4 times longer."""
    traj = TrajectoryBangBangAcc(0.0, 0.0, 0.0, 2.5e-161, 0.125, 1.0)
    assert traj.duration == pytest.approx(2.5e-161, rel=1e-12)
