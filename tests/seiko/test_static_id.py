"""Static inverse dynamics at reset: the contact forces carry the robot's weight."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.feasibility import FeasibilityChecker
from seiko.preset import load_preset
from seiko.retargeter import Retargeter

GRAVITY = 9.81


@pytest.mark.parametrize("name", ["talos", "g1", "anymal"])
def test_normal_forces_sum_to_the_weight(name):
    retargeter = Retargeter(load_preset(name))
    assert retargeter.reset()
    robot = retargeter.robot
    contacts = retargeter.seiko.contacts
    assert contacts, "the preset has default contacts"
    # Flat ground: every contact normal is the world z axis, so Σ f_z = m g.
    total = sum(c.normal_force for c in contacts)
    weight = robot.mass * GRAVITY
    assert abs(total - weight) <= 0.005 * weight
    report = FeasibilityChecker(robot).check(retargeter.seiko.q, retargeter.seiko.tau, retargeter.contact_samples())
    assert report.feasible, report.summary()
    assert report.base_residual < 1e-6
    for c in contacts:
        assert c.normal_force >= c.spec.normal_force[0] - 1e-6


def test_talos_shares_its_weight_between_the_feet(talos):
    left, right = (talos.seiko.effectors[n].normal_force for n in ("left_foot", "right_foot"))
    assert 0.4 < left / (left + right) < 0.6


def test_contacts_start_on_the_ground_around_the_origin(talos):
    feet = [talos.effector_pose(n)[0] for n in ("left_foot", "right_foot")]
    assert np.allclose(np.mean(feet, axis=0), 0.0, atol=1e-9)
