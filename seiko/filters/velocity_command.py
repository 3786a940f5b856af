"""Integration of a velocity command into a bounded, smooth position command (seiko_algorithm.md §6.5).

Used for the push-mode normal-force command: the operator sends a force *rate*, the filter
turns it into a force target that never runs more than ``clamp_radius`` ahead of the current
force state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from seiko.filters.bang_bang import FilterBangBangAcc
from seiko.filters.lowpass import LowPass


@dataclass(frozen=True)
class VelCommandParams:
    """Parameters of ``FilterVelCommand``; the defaults are the push-mode normal force (§5.1, N)."""

    clamp_radius: float = 5.0  # N
    cutoff_freq: float = 2.0  # Hz
    max_vel: float = 10.0  # N/s
    max_acc: float = 100.0  # N/s²

    def __post_init__(self) -> None:
        if not 0.0 <= self.clamp_radius < math.inf:
            raise ValueError(f"clamp_radius must be non-negative and finite, got {self.clamp_radius}")
        for name in ("cutoff_freq", "max_vel", "max_acc"):
            if not 0.0 < getattr(self, name) < math.inf:
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name)}")


def _as_value(x):
    return np.array(x, dtype=float) if np.ndim(x) else float(x)


class FilterVelCommand:
    """``target ← clip(target + dt·vel, state ± r)``, then output = bang-bang(lowpass(target)).

    Works on floats or arrays (the clamp is then per component). On the first update after
    construction or ``reset()``, the target and both filter states start at ``state``. For a
    constant state the output stays within ``state ± r`` as well: the lowpass of values in that
    interval stays in it, and the bang-bang filter never overshoots a bounded input.
    """

    def __init__(self, params: VelCommandParams = VelCommandParams()) -> None:
        self._lowpass = LowPass(params.cutoff_freq)
        self._bang_bang = FilterBangBangAcc(params.max_vel, params.max_acc)
        self.params = params
        self._target = None

    @property
    def params(self) -> VelCommandParams:
        return self._params

    @params.setter
    def params(self, params: VelCommandParams) -> None:
        self._params = params
        self._lowpass.cutoff_hz = params.cutoff_freq
        self._bang_bang.max_vel, self._bang_bang.max_acc = params.max_vel, params.max_acc

    @property
    def target(self):
        """The clamped, unfiltered target (a copy), or None before the first update."""
        return None if self._target is None else _as_value(self._target)

    @property
    def value(self):
        """The filtered command, or None before the first update."""
        return self._bang_bang.value if self._target is not None else None

    def reset(self) -> None:
        """Restart from the state given to the next ``update``."""
        self._target = None

    def update(self, dt: float, vel, state):
        """Integrate ``vel`` over ``dt`` around the current ``state``; return the filtered command."""
        state = _as_value(state)
        if self._target is None:
            self._target = state
            self._lowpass.reset(state)
            self._bang_bang.reset(state)
        radius = self._params.clamp_radius
        moved = self._target + dt * np.asarray(vel, dtype=float)
        self._target = _as_value(np.clip(moved, state - radius, state + radius))
        return self._bang_bang.update(self._lowpass.update(self._target, dt), dt)
