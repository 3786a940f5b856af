"""Fixed-rate loops with deadline accounting, for the processes that step at a fixed period.

``RateLoop.wait()`` sleeps until the next deadline: ``time.sleep`` until ``spin`` seconds before
it (the OS wakes threads late by tens to hundreds of microseconds: p50 64 µs, p99 290 µs under
SCHED_FIFO on the 2-core build VM), then spins — yielding the GIL on every turn, so that the
process's other threads (Zenoh callbacks) are not held up by the spin. The spin buys low jitter
with CPU (``spin`` × rate of a core: 15 % at 0.3 ms and 500 Hz), and only on a core of its own:
under SCHED_FIFO it also keeps the machine's other threads — the network's that deliver the
commands — off that core. So the default is 0 (sleep to the deadline): on the 2-core build VM,
six demo pairs gave an end-to-end p99 of 1.5–3.6 ms without the spin against 3.2–5.2 ms with
0.3 ms of it, loop jitter p99 ≤ 0.16 ms either way. A tick that ends after
its deadline is an *overrun*: it is counted and the late tick runs at once, but instead of
firing a burst of late ticks to catch up, the next tick goes back to the schedule's grid (the
first grid point at least half a period away), so the loop keeps its phase. While sleeping, ``wait`` can call a ``poll`` function
every ``poll_every`` seconds, to timestamp inputs as they arrive.

``PhaseAligner`` moves the ticks, a few microseconds at a time, so that a periodic input (the
operator's commands) arrives just before a tick instead of at a random point of the period:
the wait for the next tick, up to a whole period, drops out of the input-to-output latency.

``freeze_heap`` keeps the garbage collector's pauses out of the ticks: the objects a process
made at start (the robot model, the solver, the session) are moved out of its reach.
"""

from __future__ import annotations

import gc
import logging
import os
import time
from collections.abc import Callable

import numpy as np

log = logging.getLogger(__name__)

SPIN = 0.0  # s before the deadline at which sleeping stops and spinning starts (default: none)


class RateLoop:
    def __init__(self, rate_hz: float, window: int = 1000, spin: float = SPIN) -> None:
        if rate_hz <= 0:
            raise ValueError("rate must be positive")
        if not 0.0 <= spin < 1.0 / rate_hz:
            raise ValueError("spin must be in [0, period)")
        self.period = 1.0 / rate_hz
        self.spin = spin
        self.ticks = 0
        self.overruns = 0
        # The last ``window`` periods in a ring: the status reads their p99 at 20 Hz, in a tick
        # (np.percentile over a deque of 1000 floats: ~110 µs quiet; ``percentile`` of an array: ~8).
        self._periods = np.zeros(window)
        self._recorded = 0
        self._deadline = time.perf_counter() + self.period
        self._last_start: float | None = None

    def wait(self, poll: Callable[[], None] | None = None, poll_every: float = 0.00025) -> float:
        """Block until the next tick; returns the time it starts (``perf_counter``)."""
        now = time.perf_counter()
        late = now > self._deadline
        if late:
            self.overruns += 1
        else:
            spin = self.spin
            if poll is None:
                if self._deadline - now > spin:
                    time.sleep(self._deadline - now - spin)
            else:
                while (remaining := self._deadline - time.perf_counter()) > spin:
                    time.sleep(min(poll_every, remaining - spin))
                    poll()
            while time.perf_counter() < self._deadline:
                time.sleep(0)
            if poll is not None:
                poll()
        start = time.perf_counter()
        if self._last_start is not None:
            self.record_period(start - self._last_start)
        self._last_start = start
        self._deadline += self.period
        if late:
            missed = np.ceil((start + 0.5 * self.period - self._deadline) / self.period)
            self._deadline += max(0.0, missed) * self.period
        self.ticks += 1
        return start

    def mark(self) -> float:
        """Count a tick that something else triggered (lock-step: the simulator's state), now."""
        start = time.perf_counter()
        if self._last_start is not None:
            self.record_period(start - self._last_start)
        self._last_start = start
        self.ticks += 1
        return start

    def shift(self, delta: float) -> None:
        """Move every future tick by ``delta`` seconds (later when positive)."""
        self._deadline += delta

    def record_period(self, period: float) -> None:
        """One more measured period (s), the oldest of a full window dropped."""
        self._periods[self._recorded % self._periods.size] = period
        self._recorded += 1

    @property
    def periods(self) -> np.ndarray:
        """The measured periods of the window (s), oldest first."""
        size = self._periods.size
        if self._recorded <= size:
            return self._periods[: self._recorded].copy()
        return np.roll(self._periods, -(self._recorded % size))

    @property
    def last_period(self) -> float:
        """The newest measured period (s); 0 before the second tick."""
        return float(self._periods[(self._recorded - 1) % self._periods.size]) if self._recorded else 0.0

    def jitter_p99(self) -> float:
        """p99 of |period − nominal| over the window (s)."""
        count = min(self._recorded, self._periods.size)
        if not count:
            return 0.0
        return percentile(np.abs(self._periods[:count] - self.period), 99)


class PhaseAligner:
    """Locks a loop's tick phase to a periodic input.

    ``observe(lead)`` takes, for each input, ``lead`` = the time from its arrival to the tick
    that consumed it (in [0, period)). The aim is ``lead = margin``: the input arrives just
    before a tick. The phase error ``lead − margin``, wrapped into (−period/2, period/2] (the
    nearest tick is the one to aim at), is low-passed; ``shift()`` returns how much to move the
    ticks this time, at most ``max_shift`` — so that the period changes by microseconds, not by
    a jump — and counts the move as done. An input whose period is not a multiple of the loop's
    has no fixed phase: the shifts then average out and stay bounded.
    """

    def __init__(self, period: float, margin: float = 0.0002, gain: float = 0.3, max_shift: float = 0.00002) -> None:
        self.period, self.margin, self.gain, self.max_shift = period, margin, gain, max_shift
        self.error: float | None = None

    def observe(self, lead: float) -> None:
        error = (lead - self.margin + self.period / 2) % self.period - self.period / 2
        self.error = error if self.error is None else (1.0 - self.gain) * self.error + self.gain * error

    def shift(self) -> float:
        """Seconds to move the next ticks by (negative: earlier)."""
        if self.error is None:
            return 0.0
        step = float(np.clip(-self.error, -self.max_shift, self.max_shift))
        # Moving the ticks later by ``step`` makes every lead ``step`` longer.
        self.error += step
        return step


def percentile(values: np.ndarray, q: float) -> float:
    """``np.percentile(values, q)`` (linear interpolation) by a partial sort around the two
    neighbouring ranks: ~10× faster on a loop's window of 1000 samples."""
    position = q / 100.0 * (values.size - 1)
    low = int(position)
    high = min(low + 1, values.size - 1)
    ranked = np.partition(values, (low, high))
    return float(ranked[low] + (position - low) * (ranked[high] - ranked[low]))


def percentiles(samples, quantiles=(50, 99)) -> list[float]:
    values = np.asarray(samples, dtype=float)
    if values.size == 0:
        return [float("nan")] * len(quantiles)
    return [float(np.percentile(values, q)) for q in quantiles]


def freeze_heap() -> None:
    """Collect once, then exempt every object alive now from later collections (``gc.freeze``).

    Call it when a loop's process has made what it keeps. A full collection traverses every
    tracked object: ~30,000 in a process with Talos loaded, 4-19 ms on the 2-core build VM (quiet
    to loaded), i.e. two to ten missed 2 ms ticks. Frozen, the loop's collections see only what was
    made since, which the loop mostly frees by reference counting: they stay under 0.1 ms."""
    gc.collect()
    gc.freeze()


def realtime_priority(priority: int, loop: str) -> str:
    """Run the calling thread under SCHED_FIFO at ``priority`` (1..99); says what happened.

    A fixed-rate loop under SCHED_FIFO preempts every normally scheduled thread of the machine,
    so a busy machine delays its ticks by microseconds instead of milliseconds. Needs
    CAP_SYS_NICE (root, ``setcap cap_sys_nice+ep``, or a systemd unit's CPUSchedulingPolicy);
    refused, the loop runs at normal priority and the returned text says why."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
    except (PermissionError, OSError, AttributeError) as error:
        log.info("%s at normal priority (SCHED_FIFO %d refused: %s)", loop, priority, error)
        return f"{loop} at normal priority (real-time priority refused: {error})"
    log.info("%s thread at SCHED_FIFO priority %d", loop, priority)
    return f"{loop} at real-time priority {priority} (SCHED_FIFO)"
