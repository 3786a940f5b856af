"""Touchdown: a free effector pressing on a surface goes no deeper, and the admittance no
longer pushes it off along the normal."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.touchdown import PRELOAD_DEPTH, RELEASE_DISTANCE, detect

DT = 0.002
UP = np.array([0.0, 0.0, 1.0])


def test_a_touchdown_is_a_push_along_the_normal_beyond_the_threshold():
    at = np.array([0.1, 0.2, 0.05])
    assert detect(np.array([0.0, 0.0, 29.0, 0, 0, 0]), UP, 30.0, at) is None
    assert detect(np.array([80.0, 0.0, 10.0, 0, 0, 0]), UP, 30.0, at) is None  # sideways: not onto a surface
    touchdown = detect(np.array([5.0, 0.0, 45.0, 0, 0, 0]), UP, 30.0, at)
    assert touchdown is not None and touchdown.force == 45.0
    # The target may not go deeper than a light press behind the plane; along it, anything goes.
    assert touchdown.clamp(np.array([0.3, 0.2, -0.10]))[2] == pytest.approx(0.05 - PRELOAD_DEPTH)
    assert np.allclose(touchdown.clamp(np.array([0.3, 0.1, 0.052])), [0.3, 0.1, 0.052])
    assert np.allclose(touchdown.tangential(np.array([0.1, 0.2, 0.3])), [0.1, 0.2, 0.0])
    assert not touchdown.left(at + [0.0, 0.0, RELEASE_DISTANCE * 0.9])
    assert touchdown.left(at + [0.0, 0.0, RELEASE_DISTANCE * 1.1])


def test_a_lifted_foot_lowered_into_the_floor_stops_on_it(talos, step_checked):
    """The operator aims the free foot 3 cm into the floor; the (simulated) sole measures the
    floor's push once it is back on it: from then on the foot goes no deeper than the press
    depth, and the admittance does not lift it off."""
    assert talos.request_contact("right_foot", "disable") is None
    step_checked(talos, 9.0)
    start, _ = talos.effector_pose("right_foot")
    floor = start[2]
    assert talos.set_pose_target("right_foot", start + [0.0, 0.0, 0.05]) is None
    step_checked(talos, 2.0)

    def floor_push(r):
        position, _ = r.effector_pose("right_foot")
        depth = floor - position[2]
        # A stiff floor: 100 N per mm once the sole is on it.
        r.set_external_wrench("right_foot", np.array([0, 0, 1e5 * depth, 0, 0, 0]) if depth > 0 else None)

    assert talos.set_pose_target("right_foot", start + [0.0, 0.0, -0.03]) is None
    events = []
    for _ in range(int(3.0 / DT)):
        floor_push(talos)
        events += talos.update(DT).events
    assert any("right_foot: touchdown" in e for e in events), events
    depth = floor - talos.effector_pose("right_foot")[0][2]
    assert 0.0 < depth <= PRELOAD_DEPTH + 1e-3  # it pressed, lightly, not the 3 cm asked
    # A contact made there clears it.
    assert talos.request_contact("right_foot", "enable") is None
    assert "right_foot" not in talos.touchdowns


def test_without_a_measured_push_nothing_changes(talos, step_checked):
    start, _ = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + [0.0, 0.0, -0.1])
    step_checked(talos, 3.0)
    assert talos.effector_pose("left_hand")[0][2] == pytest.approx(start[2] - 0.1, abs=0.01)
    assert not talos.touchdowns
