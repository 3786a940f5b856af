"""The fixed-rate loop and the phase alignment of its ticks to a periodic input."""

from __future__ import annotations

import subprocess
import sys
import textwrap
import time

import numpy as np
import pytest

from seiko.rate_loop import PhaseAligner, RateLoop, percentile

PERIOD = 0.002


def test_an_input_at_a_fixed_phase_ends_up_just_before_a_tick():
    aligner = PhaseAligner(PERIOD, margin=0.0002, max_shift=0.00002)
    phase = 0.0  # the ticks' offset, moved by the aligner
    arrival_phase = 0.0007  # inputs arrive 0.7 ms after a tick: they wait 1.3 ms
    leads, shifts = [], []
    for tick in range(2000):
        if tick % 5 == 0:  # a 100 Hz input on a 500 Hz loop
            lead = (phase - arrival_phase) % PERIOD
            aligner.observe(lead)
            leads.append(lead)
        step = aligner.shift()
        shifts.append(step)
        phase += step
    assert abs(leads[0] - 0.0013) < 1e-9
    assert abs(leads[-1] - 0.0002) < 2e-5  # locked: it waits only the margin
    assert max(abs(s) for s in shifts) <= 0.00002 + 1e-12  # never more than 20 µs per tick


def test_an_input_without_a_fixed_phase_keeps_the_shifts_bounded():
    aligner = PhaseAligner(PERIOD)
    rng = np.random.default_rng(0)
    total = 0.0
    for tick in range(5000):
        if tick % 3 == 0:
            aligner.observe(rng.uniform(0, PERIOD))
        step = aligner.shift()
        assert abs(step) <= aligner.max_shift + 1e-12
        total += step
    assert abs(total) < 5000 * aligner.max_shift


@pytest.mark.parametrize("size", [1, 2, 7, 1000])
@pytest.mark.parametrize("q", [0, 50, 99, 100])
def test_percentile_is_numpys(size: int, q: float):
    values = np.random.default_rng(size).normal(size=size)
    assert percentile(values, q) == pytest.approx(np.percentile(values, q), rel=1e-12, abs=1e-15)


def test_the_period_window_keeps_the_newest_periods_in_order_and_their_jitter():
    loop = RateLoop(500, window=4)
    assert loop.last_period == 0.0 and loop.periods.size == 0 and loop.jitter_p99() == 0.0
    for period in (0.0021, 0.0019, 0.0030):
        loop.record_period(period)
    np.testing.assert_array_equal(loop.periods, [0.0021, 0.0019, 0.0030])
    for period in (0.0020, 0.0022, 0.0018):
        loop.record_period(period)
    # Full window: the two oldest dropped, the rest oldest first.
    np.testing.assert_array_equal(loop.periods, [0.0030, 0.0020, 0.0022, 0.0018])
    assert loop.last_period == 0.0018
    assert loop.jitter_p99() == pytest.approx(np.percentile([0.0010, 0.0, 0.0002, 0.0002], 99))


def test_the_loop_keeps_its_rate_and_counts_overruns_without_losing_its_grid():
    loop = RateLoop(500)
    starts = [loop.wait() for _ in range(50)]
    assert abs(np.median(np.diff(starts)) - PERIOD) < 2e-4
    grid, overruns = loop._deadline, loop.overruns
    time.sleep(0.0071)  # a tick that takes 3.5 periods
    late = loop.wait()
    assert loop.overruns >= overruns + 1  # (a loaded machine may add its own)
    # Back on the grid: the next deadline is a whole number of periods after the old one,
    # and at least half a period after the late tick (no burst of catch-up ticks).
    periods = (loop._deadline - grid) / PERIOD
    assert abs(periods - round(periods)) < 1e-6 and loop._deadline - late >= 0.5 * PERIOD


def test_wait_polls_while_it_sleeps():
    loop = RateLoop(100)
    calls = []
    loop.wait(poll=lambda: calls.append(time.perf_counter()), poll_every=0.001)
    loop.wait(poll=lambda: calls.append(time.perf_counter()), poll_every=0.001)
    assert len(calls) >= 5  # about every millisecond of a 10 ms period


def test_without_spin_the_loop_sleeps_to_its_deadline_and_never_starts_a_tick_early():
    loop = RateLoop(500, spin=0.0)
    for _ in range(20):
        deadline = loop._deadline
        assert loop.wait() >= deadline
    with pytest.raises(ValueError, match="spin"):
        RateLoop(500, spin=PERIOD)


def test_freeze_heap_takes_what_lives_out_of_the_collector_and_still_collects_new_cycles():
    """In a process of its own: a frozen heap stays frozen for the rest of the process."""
    child = textwrap.dedent(
        """
        import gc
        from seiko.rate_loop import freeze_heap
        kept = [object() for _ in range(1000)]
        doomed = []
        doomed.append(doomed)
        del doomed
        freeze_heap()
        assert gc.get_freeze_count() > 1000
        tracked = {id(o) for o in gc.get_objects()}
        assert id(kept) not in tracked
        cycle = []
        cycle.append(cycle)
        del cycle
        assert gc.collect() >= 1
        print("ok")
        """
    )
    result = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "ok"
