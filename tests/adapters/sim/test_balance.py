"""Balance figures: base height and tilt errors, falls, contact slip tangent to the surface."""

from __future__ import annotations

import math

import numpy as np
import pytest

from seiko.adapters.sim.balance import BalanceLimits, BalanceMonitor, balance_rows

UPRIGHT = np.array([0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0])


def frames(foot=(0.0, 0.1, 0.0), hand=(0.45, 0.3, 1.0)) -> dict:
    return {"foot": (np.array(foot, dtype=float), np.eye(3)), "hand": (np.array(hand, dtype=float), np.eye(3))}


def test_slip_is_the_tangential_displacement_since_the_contact_began():
    monitor = BalanceMonitor({"foot": None, "hand": (-1.0, 0.0, 0.0)})
    monitor.update(0.0, UPRIGHT, UPRIGHT, frames(), {"foot", "hand"})
    # the foot sinks 3 mm (normal: not a slip) and slides 4 mm; the hand is pressed 5 mm into
    # its wall (along its normal -x) and slides 2 mm down it
    monitor.update(0.1, UPRIGHT, UPRIGHT, frames((0.004, 0.1, -0.003), (0.455, 0.3, 0.998)), {"foot", "hand"})
    assert monitor.slip["foot"] == pytest.approx(0.004)
    assert monitor.slip["hand"] == pytest.approx(0.002)
    assert not monitor.slipped and not monitor.fell


def test_a_contact_released_and_made_again_slips_from_its_new_place():
    monitor = BalanceMonitor({"foot": None, "hand": None})
    monitor.update(0.0, UPRIGHT, UPRIGHT, frames(), {"foot"})
    monitor.update(0.1, UPRIGHT, UPRIGHT, frames((0.3, 0.1, 0.05)), set())  # lifted and moved: not a contact
    monitor.update(0.2, UPRIGHT, UPRIGHT, frames((0.3, 0.1, 0.0)), {"foot"})
    monitor.update(0.3, UPRIGHT, UPRIGHT, frames((0.302, 0.1, 0.0)), {"foot"})
    assert monitor.slip["foot"] == pytest.approx(0.002)


def test_a_fall_is_a_base_height_error_beyond_the_limit():
    monitor = BalanceMonitor({"foot": None, "hand": None}, BalanceLimits(base_height=0.05, slip=0.01))
    tilted = UPRIGHT.copy()
    tilted[2] = 0.96
    angle = math.radians(20.0)
    tilted[3:] = [math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2)]
    monitor.update(1.0, tilted, UPRIGHT, frames(), {"foot"})
    assert not monitor.fell and monitor.base_tilt_error == pytest.approx(20.0)
    tilted[2] = 0.90
    monitor.update(1.5, tilted, UPRIGHT, frames((0.02, 0.1, 0.0)), {"foot"})
    monitor.update(2.0, tilted, UPRIGHT, frames((0.02, 0.1, 0.0)), {"foot"})
    summary = monitor.summary()
    assert summary["fell"] and summary["fall_time"] == 1.5
    assert summary["base_height_error_max"] == pytest.approx(0.10)
    assert summary["slipped"] and summary["slip_max"]["foot"] == pytest.approx(0.02)
    rows = dict(balance_rows(summary))
    assert rows["physics: fell"].startswith("YES, at 1.5 s")
