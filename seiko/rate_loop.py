"""Fixed-rate loops with deadline accounting, for the processes that step at a fixed period.

``RateLoop.wait()`` sleeps until the next deadline: ``time.sleep`` until shortly before it (the
OS wakes threads late by tens to hundreds of microseconds), then spins — yielding the GIL on
every turn, so that the process's other threads (Zenoh callbacks) are not held up by the spin. A tick that ends after
its deadline is an *overrun*: it is counted, and the schedule restarts from now instead of
firing a burst of late ticks to catch up.
"""

from __future__ import annotations

import time
from collections import deque

import numpy as np

SPIN = 0.0003  # s before the deadline at which sleeping stops and spinning starts


class RateLoop:
    def __init__(self, rate_hz: float, window: int = 1000) -> None:
        if rate_hz <= 0:
            raise ValueError("rate must be positive")
        self.period = 1.0 / rate_hz
        self.ticks = 0
        self.overruns = 0
        self.periods: deque[float] = deque(maxlen=window)
        self._deadline = time.perf_counter() + self.period
        self._last_start: float | None = None

    def wait(self) -> float:
        """Block until the next tick; returns the time it starts (``perf_counter``)."""
        now = time.perf_counter()
        if now > self._deadline:
            self.overruns += 1
            self._deadline = now
        else:
            remaining = self._deadline - now
            if remaining > SPIN:
                time.sleep(remaining - SPIN)
            while time.perf_counter() < self._deadline:
                time.sleep(0)
        start = time.perf_counter()
        if self._last_start is not None:
            self.periods.append(start - self._last_start)
        self._last_start = start
        self._deadline += self.period
        self.ticks += 1
        return start

    def jitter_p99(self) -> float:
        """p99 of |period − nominal| over the window (s)."""
        if not self.periods:
            return 0.0
        return float(np.percentile(np.abs(np.asarray(self.periods) - self.period), 99))


def percentiles(samples, quantiles=(50, 99)) -> list[float]:
    values = np.asarray(samples, dtype=float)
    if values.size == 0:
        return [float("nan")] * len(quantiles)
    return [float(np.percentile(values, q)) for q in quantiles]
