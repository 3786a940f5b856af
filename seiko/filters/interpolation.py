"""Linear blend from a start value to a live input (seiko_algorithm.md §6.6, §10.2).

Used to fade in a new command source (e.g. the controller's joint command) instead of jumping.
"""

from __future__ import annotations

import numpy as np


def _copy(value):
    return np.array(value, dtype=float) if np.ndim(value) else float(value)


class FilterInterpolation:
    """After ``reset(start, T)``, the k-th ``update(u, dt)`` returns::

        α·start + (1 − α)·u,   α = max(T − k·dt, 0) / T

    so the output goes linearly from ``start`` to following the input over ``T`` seconds.
    Without a blend in progress (never reset, ``T ≤ 0``, or blend finished) it returns the input.
    """

    def __init__(self) -> None:
        self._start = None
        self._duration = 0.0
        self._remaining = 0.0
        self._value = None

    @property
    def value(self):
        """The last output, or None before the first update."""
        return self._value

    @property
    def remaining(self) -> float:
        """Time left in the blend (s)."""
        return self._remaining

    def reset(self, start, duration: float) -> None:
        """Start a blend of ``duration`` seconds from ``start``."""
        self._start = _copy(start)
        self._duration = float(duration)
        self._remaining = max(self._duration, 0.0)

    def update(self, u, dt: float):
        """Advance the blend by ``dt`` and return the blended value."""
        self._remaining = max(self._remaining - dt, 0.0)
        if self._remaining > 0.0:
            alpha = self._remaining / self._duration
            self._value = alpha * self._start + (1.0 - alpha) * np.asarray(u, dtype=float)
            if not np.ndim(self._value):
                self._value = float(self._value)
        else:
            self._value = _copy(u)
        return self._value
