"""Linear blend filter."""

import numpy as np
import pytest

from seiko.filters import FilterInterpolation


def test_passthrough_without_a_blend():
    filt = FilterInterpolation()
    assert filt.value is None
    assert filt.update(3.0, 0.01) == 3.0
    filt.reset(0.0, 0.0)
    assert filt.update(4.0, 0.01) == 4.0


@pytest.mark.parametrize("duration, dt", [(2.0, 0.002), (0.5, 0.03), (1.0, 0.25)])
def test_blend_closed_form(duration, dt):
    start = np.array([1.0, -1.0, 2.0])
    filt = FilterInterpolation()
    filt.reset(start, duration)
    rng = np.random.default_rng(1)
    for k in range(1, int(1.5 * duration / dt)):
        u = rng.normal(size=3)
        alpha = max(duration - k * dt, 0.0) / duration
        np.testing.assert_allclose(filt.update(u, dt), alpha * start + (1 - alpha) * u, atol=1e-12)
    assert filt.remaining == 0.0
    np.testing.assert_array_equal(filt.update(u, dt), u)


def test_blend_restarts_on_reset():
    filt = FilterInterpolation()
    filt.reset(0.0, 1.0)
    for _ in range(10):
        filt.update(10.0, 0.1)
    filt.reset(5.0, 1.0)
    assert filt.update(0.0, 0.5) == pytest.approx(2.5)
