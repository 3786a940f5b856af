"""Fixtures of the QP-block tests (tests/seiko/tasks, tests/seiko/limits)."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.retargeter import Retargeter

DT = 0.002


@pytest.fixture
def moving(talos_preset, talos_robot) -> Retargeter:
    """Talos mid-motion — its left hand reaching, its right foot unloading — with its next QP
    prepared: every kind of block is in it (free-effector poses, contacts, the support polygons
    of all the feet and of the left foot alone, the CoM pulled over the latter)."""
    talos = Retargeter(talos_preset, robot=talos_robot, fade_in=0.2)
    assert talos.reset()
    start, _ = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + np.array([0.3, 0.1, 0.2]))
    assert talos.request_contact("right_foot", "disable") is None
    for _ in range(300):
        assert talos.update(DT).ok
    talos.seiko.prepare(DT)
    return talos
