"""Minimum-time bang-bang trajectories and the velocity/acceleration-limiting filters built on them
(seiko_algorithm.md §6.4).

**Trajectory.** From ``(p0, v0)`` to ``(p1, v1)`` under ``|v| ≤ v_max`` and ``|a| ≤ a_max`` the
minimum-time profile has at most three phases: full acceleration ``a = s·a_max`` from ``v0`` to a
peak velocity ``v_p``, an optional cruise at ``v_p = s·v_max``, and full acceleration ``−a`` from
``v_p`` to ``v1``. With ``d = p1 − p0`` and the displacement of the direct single-phase move
``d_direct = (v0 + v1)/2 · |v1 − v0| / a_max``, the first phase accelerates positively
(``s = +1``) iff ``d > d_direct`` (``d = d_direct``: one phase); then, in the frame where ``s = +1``::

    v_p² = a_max·d + (v0² + v1²)/2        (no cruise, if v_p ≤ v_max)
    v_p  = v_max,  t_cruise = (d − (2 v_max² − v0² − v1²)/(2 a_max)) / v_max      (otherwise)

This is the exact optimum for ``|v0|, |v1| ≤ v_max``. The C++ original picks ``s`` from the sign
of ``d`` and needs a retry with the opposite sign; this formulation has no failure case.

**Filters.** Each cycle, per scalar component: clamp the velocity state to ``±v_max`` (the limit
may have been lowered), plan from ``(p, v)`` to ``(input, 0)``, and move along the plan for
``dt``. The limits are therefore per axis (a box), not isotropic. The filter reaches a constant
input in the minimum time and stops on it exactly, without overshoot.

The per-component loops use plain floats: for three components this is several times cheaper
than numpy, whose per-call overhead dominates on 3-vectors. The filter step is the planner
specialised to ``v1 = 0``; the tests check it against ``TrajectoryBangBangAcc``.
"""

from __future__ import annotations

import math
import sys
from bisect import bisect_right
from collections.abc import Sequence

import numpy as np

from seiko.filters import quaternion
from seiko.filters.quaternion import Quaternion


def _check_limits(max_vel: float, max_acc: float) -> None:
    if not (0.0 < max_vel < math.inf and 0.0 < max_acc < math.inf):
        raise ValueError(f"limits must be positive and finite, got max_vel={max_vel}, max_acc={max_acc}")


def _plan(d: float, v0: float, v1: float, max_vel: float, max_acc: float):
    """Minimum-time profile covering ``d`` from ``v0`` to ``v1`` (both within ``±max_vel``).

    Returns ``(a, v_peak, t1, t2, t3)``: acceleration ``a`` for ``t1``, cruise at ``v_peak`` for
    ``t2``, acceleration ``−a`` for ``t3``.
    """
    d_direct = 0.5 * (v0 + v1) * abs(v1 - v0) / max_acc
    # The minimum time jumps at d = d_direct when v0 and v1 have the same sign (just short of
    # it, the move needs a detour through the opposite velocity): within rounding, go direct.
    # Below the smallest normal float rounding is absolute, not relative: hence the floor.
    if abs(d - d_direct) <= max(1e-12 * max(abs(d), abs(d_direct)), sys.float_info.min):
        s = 1.0 if v1 >= v0 else -1.0
        w0, w1 = s * v0, s * v1
        w_peak = w1
    else:
        s = 1.0 if d > d_direct else -1.0
        w0, w1 = s * v0, s * v1
        # max() with w0, w1 absorbs rounding: analytically v_peak >= both already.
        w_peak = max(math.sqrt(max(max_acc * s * d + 0.5 * (w0 * w0 + w1 * w1), 0.0)), w0, w1)
    t_cruise = 0.0
    if w_peak > max_vel:
        w_peak = max_vel
        ramps = (2.0 * max_vel * max_vel - w0 * w0 - w1 * w1) / (2.0 * max_acc)
        t_cruise = max(s * d - ramps, 0.0) / max_vel
    return s * max_acc, s * w_peak, (w_peak - w0) / max_acc, t_cruise, (w_peak - w1) / max_acc


def _step(p: float, v: float, goal: float, max_vel: float, max_acc: float, dt: float):
    """One filter step of one component: plan (p, clamp(v)) → (goal, 0) and advance by ``dt``.

    This is ``_plan`` specialised to ``v1 = 0`` (which has no detour case) and evaluated at
    ``dt``, inlined since it runs six times per effector and cycle. Comparisons stand in for
    ``min``, ``max`` and ``abs``: a builtin call costs more than the arithmetic of a phase.
    """
    if v > max_vel:
        v = max_vel
    elif v < -max_vel:
        v = -max_vel
    d = goal - p
    s = 1.0 if d >= 0.5 * v * (v if v >= 0.0 else -v) / max_acc else -1.0
    w0 = s * v
    peak_sq = max_acc * s * d + 0.5 * w0 * w0
    w_peak = math.sqrt(peak_sq) if peak_sq > 0.0 else 0.0
    if w0 > w_peak:
        w_peak = w0
    t_cruise = 0.0
    if w_peak > max_vel:
        w_peak = max_vel
        cruise = s * d - (max_vel * max_vel - 0.5 * w0 * w0) / max_acc
        if cruise > 0.0:
            t_cruise = cruise / max_vel
    a = s * max_acc
    t1 = (w_peak - w0) / max_acc
    if dt < t1:
        return p + dt * (v + 0.5 * a * dt), v + a * dt
    vp = s * w_peak
    p += 0.5 * (v + vp) * t1
    dt -= t1
    if t_cruise > 0.0:
        if dt < t_cruise:
            return p + vp * dt, vp
        p += vp * t_cruise
        dt -= t_cruise
    if dt < w_peak / max_acc:
        return p + dt * (vp - 0.5 * a * dt), vp - a * dt
    return goal, 0.0


class TrajectoryBangBangAcc:
    """Minimum-time trajectory from ``(p0, v0)`` to ``(p1, v1)`` under ``|v| ≤ v_max``, ``|a| ≤ a_max``.

    A boundary velocity beyond ``v_max`` is not an error: the trajectory first brakes at
    ``a_max`` down to ``±v_max`` (respectively ends by accelerating at ``a_max`` from ``±v_max``
    to ``v1``) and plans the rest within the limit. Outside ``[0, duration]`` the trajectory
    extrapolates at constant velocity: ``p0 + v0·t`` before, ``p1 + v1·(t − T)`` after.
    """

    def __init__(self, p0: float, v0: float, p1: float, v1: float, max_vel: float, max_acc: float) -> None:
        _check_limits(max_vel, max_acc)
        self.p0, self.v0, self.p1, self.v1 = float(p0), float(v0), float(p1), float(v1)
        self.max_vel, self.max_acc = float(max_vel), float(max_acc)
        # The profile as constant-acceleration pieces (acceleration, duration), in order.
        pieces = []
        p, v = self.p0, self.v0
        if abs(v) > max_vel:
            v_in = math.copysign(max_vel, v)
            t_in = (abs(v) - max_vel) / max_acc
            pieces.append((-math.copysign(max_acc, v), t_in))
            p, v = p + 0.5 * (v + v_in) * t_in, v_in
        p_out, v_out, t_out = self.p1, self.v1, 0.0
        if abs(self.v1) > max_vel:
            v_out = math.copysign(max_vel, self.v1)
            t_out = (abs(self.v1) - max_vel) / max_acc
            p_out = self.p1 - 0.5 * (v_out + self.v1) * t_out
        a, _, t1, t2, t3 = _plan(p_out - p, v, v_out, max_vel, max_acc)
        pieces += [(a, t1), (0.0, t2), (-a, t3), (math.copysign(max_acc, self.v1), t_out)]
        # Segments as (start time, position, velocity, acceleration).
        self._segments: list[tuple[float, float, float, float]] = []
        t, p, v = 0.0, self.p0, self.v0
        for acc, length in pieces:
            if length > 0.0:
                self._segments.append((t, p, v, acc))
                t, p, v = t + length, p + length * (v + 0.5 * acc * length), v + acc * length
        self.duration = t
        self._starts = [segment[0] for segment in self._segments]

    def state(self, t: float) -> tuple[float, float, float]:
        """``(position, velocity, acceleration)`` at time ``t``."""
        if t <= 0.0:
            return self.p0 + self.v0 * t, self.v0, 0.0
        if t >= self.duration:
            return self.p1 + self.v1 * (t - self.duration), self.v1, 0.0
        # 0 < t < duration, so there is a segment and the first one starts at 0.
        start, p, v, acc = self._segments[bisect_right(self._starts, t) - 1]
        tau = t - start
        return p + tau * (v + 0.5 * acc * tau), v + acc * tau, acc

    def position(self, t: float) -> float:
        return self.state(t)[0]

    def velocity(self, t: float) -> float:
        return self.state(t)[1]

    def acceleration(self, t: float) -> float:
        return self.state(t)[2]


class _Limits:
    """``max_vel`` / ``max_acc`` attributes, validated on assignment (they may change at run time)."""

    def __init__(self, max_vel: float, max_acc: float) -> None:
        _check_limits(max_vel, max_acc)
        self._max_vel = float(max_vel)
        self._max_acc = float(max_acc)

    @property
    def max_vel(self) -> float:
        return self._max_vel

    @max_vel.setter
    def max_vel(self, value: float) -> None:
        _check_limits(value, self._max_acc)
        self._max_vel = float(value)

    @property
    def max_acc(self) -> float:
        return self._max_acc

    @max_acc.setter
    def max_acc(self, value: float) -> None:
        _check_limits(self._max_vel, value)
        self._max_acc = float(value)


class FilterBangBangAcc(_Limits):
    """Velocity- and acceleration-limited tracking of a float or a 1-D array, per component.

    Each ``update(u, dt)``, for every component ``i``::

        v_i ← clamp(v_i, ±v_max)
        (p_i, v_i) ← TrajectoryBangBangAcc(p_i, v_i, u_i, 0, v_max, a_max) evaluated at dt

    Before the first input (or after ``reset()``) the first input becomes the state, at rest.
    ``update_floats`` is the same on a sequence of floats, for callers that keep their values as
    floats (FilterPoseCommand).
    """

    def __init__(self, max_vel: float, max_acc: float, value=None) -> None:
        super().__init__(max_vel, max_acc)
        self._pos: tuple[float, ...] | None = None
        self._vel: tuple[float, ...] = ()
        self._scalar = False
        self.reset(value)

    def _out(self, values: tuple[float, ...]):
        return values[0] if self._scalar else np.array(values)

    @property
    def value(self):
        """Filtered position (a new float or array), or None before the first input."""
        return None if self._pos is None else self._out(self._pos)

    @property
    def velocity(self):
        """Velocity state, same shape as the value."""
        return None if self._pos is None else self._out(self._vel)

    def reset(self, value=None) -> None:
        """Set the state to ``value`` at rest; with None, the next input becomes the state."""
        if value is None:
            self._pos = None
            return
        self._scalar = np.ndim(value) == 0
        self._pos = tuple(np.ravel(np.asarray(value, dtype=float)).tolist())
        self._vel = (0.0,) * len(self._pos)

    def update(self, target, dt: float):
        """Advance the state by ``dt`` (≤ 0 means no time elapsed) towards ``target``; return it."""
        if self._pos is None:
            self.reset(target)
        goals = (float(target),) if self._scalar else np.ravel(target).tolist()
        return self._out(self.update_floats(goals, dt))

    def update_floats(self, goals: Sequence[float], dt: float) -> tuple[float, ...]:
        """``update`` towards the components ``goals``; returns the new position state."""
        if self._pos is None:
            self._pos = tuple(goals)
            self._vel = (0.0,) * len(self._pos)
        if dt < 0.0:
            dt = 0.0
        vmax, amax = self._max_vel, self._max_acc
        if len(self._pos) == 3:
            # Unrolled for the positions of pose commands: the loop costs as much as a step.
            # (Unpacking raises the ValueError for a number of goals other than 3.)
            (p0, p1, p2), (v0, v1, v2), (g0, g1, g2) = self._pos, self._vel, goals
            p0, v0 = _step(p0, v0, g0, vmax, amax, dt)
            p1, v1 = _step(p1, v1, g1, vmax, amax, dt)
            p2, v2 = _step(p2, v2, g2, vmax, amax, dt)
            self._pos, self._vel = (p0, p1, p2), (v0, v1, v2)
            return self._pos
        if len(goals) != len(self._pos):
            raise ValueError(f"{len(goals)} goals for a state of {len(self._pos)} components")
        pos, vel = [], []
        for p, v, goal in zip(self._pos, self._vel, goals):
            p, v = _step(p, v, goal, vmax, amax, dt)
            pos.append(p)
            vel.append(v)
        self._pos, self._vel = tuple(pos), tuple(vel)
        return self._pos


class FilterBangBangAccRotation(_Limits):
    """Velocity- and acceleration-limited tracking of a rotation, in the tangent space.

    The state is a rotation ``R`` and a WORLD-frame angular velocity ``ω``. Each ``update``::

        u = log3(R_input Rᵀ)                       (world rotation vector still to go)
        per axis i: (δ_i, ω_i) ← TrajectoryBangBangAcc(0, clamp(ω_i), u_i, 0) at dt
        R ← exp3(δ) R

    The limits apply per world axis, so ``|ω|`` may reach ``√3·v_max`` along a diagonal.
    ``R`` is kept as a unit quaternion (``seiko.filters.quaternion``), renormalized each step;
    ``update_quaternion`` is ``update`` on quaternion tuples.
    """

    def __init__(self, max_vel: float, max_acc: float, rotation: np.ndarray | None = None) -> None:
        super().__init__(max_vel, max_acc)
        self._quat: Quaternion | None = None
        self._omega = (0.0, 0.0, 0.0)
        self.reset(rotation)

    @property
    def value(self) -> np.ndarray | None:
        """Filtered rotation matrix (a new array), or None before the first input."""
        return None if self._quat is None else quaternion.to_matrix(self._quat)

    @property
    def velocity(self) -> np.ndarray:
        """World-frame angular velocity state."""
        return np.array(self._omega)

    def reset(self, rotation: np.ndarray | None = None) -> None:
        """Set the state to ``rotation`` at rest; with None, the next input becomes the state."""
        self._quat = None if rotation is None else quaternion.from_array(rotation)
        self._omega = (0.0, 0.0, 0.0)

    def update(self, target: np.ndarray, dt: float) -> np.ndarray:
        """Advance the state by ``dt`` towards the rotation matrix ``target``; return it (a new array)."""
        goal = quaternion.from_array(target)
        return quaternion.to_matrix(self.update_quaternion(goal, dt))

    def update_quaternion(self, target: Quaternion, dt: float) -> Quaternion:
        """``update`` towards the quaternion ``target``; returns the new state as a quaternion."""
        if self._quat is None:
            self._quat = target
        ux, uy, uz = quaternion.offset(target, self._quat)
        if dt < 0.0:
            dt = 0.0
        vmax, amax = self._max_vel, self._max_acc
        wx, wy, wz = self._omega
        dx, wx = _step(0.0, wx, ux, vmax, amax, dt)
        dy, wy = _step(0.0, wy, uy, vmax, amax, dt)
        dz, wz = _step(0.0, wz, uz, vmax, amax, dt)
        self._omega = (wx, wy, wz)
        self._quat = quaternion.moved(self._quat, (dx, dy, dz))
        return self._quat
