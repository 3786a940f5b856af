"""Lowpassed finite-difference differentiator over a time window (seiko_algorithm.md §6.6).

Differencing over ``time_delta`` rather than one cycle divides the sensor noise by
``time_delta / dt`` before the lowpass; used for the D term of the force controller (§10.2).
"""

from __future__ import annotations

from collections import deque
from itertools import islice

import numpy as np

from seiko.filters.lowpass import LowPass


class FilterDifferentiator:
    """``d = (x_0 − x_i) / (t_0 − t_i)``, then output = lowpass(d).

    ``x_0`` is the newest sample and ``x_i`` the newest past sample at least ``time_delta``
    older, or the oldest one kept if the ``history_size`` past samples do not span
    ``time_delta`` (e.g. just after a reset, which counts as a sample of the given value at
    t = 0). Sample times are the running sum of the ``dt`` passed to ``update``.
    """

    def __init__(self, time_delta: float, cutoff_freq: float, history_size: int = 100) -> None:
        if not time_delta > 0.0:
            raise ValueError(f"time_delta must be positive, got {time_delta}")
        if history_size < 1:
            raise ValueError(f"history_size must be at least 1, got {history_size}")
        self.time_delta = float(time_delta)
        self._lowpass = LowPass(cutoff_freq)
        self._history: deque[tuple[float, np.ndarray | float]] = deque(maxlen=history_size + 1)
        self._time = 0.0

    @property
    def value(self):
        """The filtered derivative, or None before the first difference."""
        return self._lowpass.value

    def reset(self, value=None) -> None:
        """Forget the history (and the filtered derivative); ``value`` becomes the sample at t = 0."""
        self._history.clear()
        self._time = 0.0
        self._lowpass.reset()
        if value is not None:
            self._history.append((0.0, np.array(value, dtype=float) if np.ndim(value) else float(value)))

    def update(self, x, dt: float):
        """Add the sample ``x`` taken ``dt`` after the previous one; return the filtered derivative."""
        x = np.array(x, dtype=float) if np.ndim(x) else float(x)
        if not self._history:
            self.reset(x)
        self._time += dt
        self._history.append((self._time, x))
        past_time, past_x = self._history[0]
        for t, value in islice(reversed(self._history), 1, None):
            if self._time - t >= self.time_delta:
                past_time, past_x = t, value
                break
        elapsed = self._time - past_time
        if elapsed > 0.0:
            self._lowpass.update((x - past_x) / elapsed, dt)
        return self._lowpass.value
