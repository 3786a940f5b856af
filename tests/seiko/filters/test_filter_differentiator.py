"""Windowed finite-difference differentiator."""

import numpy as np
import pytest

from seiko.filters import FilterDifferentiator, lowpass_alpha

# Binary fractions keep sample times exact, so window boundaries are not rounding-dependent.
DT = 1.0 / 64.0
WINDOW = 4.0 / 64.0
NO_FILTER = 1e9  # α = 0


def test_ramp_gives_its_slope_from_the_first_sample():
    filt = FilterDifferentiator(WINDOW, cutoff_freq=2.0)
    filt.reset(np.array([1.0, 2.0]))
    for k in range(1, 200):
        d = filt.update(np.array([1.0 + 3.0 * k * DT, 2.0 - 0.5 * k * DT]), DT)
        np.testing.assert_allclose(d, [3.0, -0.5], atol=1e-12)


def test_quadratic_gives_the_difference_over_the_window():
    filt = FilterDifferentiator(WINDOW, cutoff_freq=NO_FILTER)
    filt.reset(0.0)
    for k in range(1, 100):
        t = k * DT
        d = filt.update(t * t, DT)
        # Newest sample at least WINDOW old; before that, the reset sample at t = 0.
        expected = 2.0 * t - WINDOW if t >= WINDOW else t
        assert d == pytest.approx(expected, abs=1e-12)


def test_short_history_uses_the_oldest_kept_sample():
    filt = FilterDifferentiator(time_delta=1.0, cutoff_freq=NO_FILTER, history_size=2)
    filt.reset(0.0)
    for k in range(1, 20):
        t = k * DT
        d = filt.update(t * t, DT)
    # Only the two previous samples are kept: difference over 2·DT.
    assert d == pytest.approx(((19 * DT) ** 2 - (17 * DT) ** 2) / (2 * DT), abs=1e-12)


def test_output_is_lowpassed():
    cutoff = 2.0
    alpha = lowpass_alpha(cutoff, DT)
    filt = FilterDifferentiator(WINDOW, cutoff)
    filt.reset(0.0)
    x = 0.0
    for k in range(1, 100):
        # Slope 0 for the first 10 samples, then 1: the filtered value is a lowpassed step.
        x += DT * (k > 10)
        d = filt.update(x, DT)
    # The raw difference reaches 1 once the whole window lies on the slope.
    raw = [min(max((k - 10) * DT, 0.0), WINDOW) / WINDOW for k in range(1, 100)]
    y = raw[0]
    for r in raw[1:]:
        y = alpha * y + (1 - alpha) * r
    assert d == pytest.approx(y, abs=1e-12)


def test_first_update_without_reset_takes_the_sample_as_history():
    filt = FilterDifferentiator(WINDOW, cutoff_freq=NO_FILTER)
    assert filt.value is None
    assert filt.update(5.0, DT) == 0.0
    assert filt.update(6.0, DT) == pytest.approx(1.0 / (2 * DT))


def test_invalid_arguments_are_rejected():
    with pytest.raises(ValueError):
        FilterDifferentiator(0.0, 1.0)
    with pytest.raises(ValueError):
        FilterDifferentiator(0.1, 1.0, history_size=0)
