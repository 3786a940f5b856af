"""Making and breaking contacts: rate-limited unloading, release, timeouts, push mode."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seiko.contact import ContactPhase
from seiko.feasibility import FeasibilityChecker
from seiko.preset import load_preset
from seiko.retargeter import Retargeter

DT = 0.002


def test_disabling_a_foot_ramps_its_force_releases_it_and_lifts_it(talos, step_checked):
    foot = talos.seiko.effectors["right_foot"]
    assert talos.request_contact("right_foot", "disable") is None
    assert talos.phase("right_foot") is ContactPhase.DISABLING
    forces, times, released = [], [], []

    def record(r):
        forces.append(foot.normal_force)
        times.append(r.time)

    for _ in range(int(12.0 / DT)):
        record(talos)
        step_checked(talos, DT)
        if talos.phase("right_foot") is ContactPhase.DISABLED and not released:
            released.append(talos.time)
    assert released, "the foot was never released"
    forces, times = np.array(forces), np.array(times)
    # Unloading runs at the configured 60 N/s rate limit (the middle of the ramp is linear).
    middle = (forces < 350) & (forces > 100)
    slope = np.polyfit(times[middle], forces[middle], 1)[0]
    assert slope == pytest.approx(-60.0, rel=0.02)
    assert np.max(np.abs(np.diff(forces))) <= 60.0 * DT + 1e-6
    assert foot.normal_force == 0.0 and not foot.enabled

    start, _ = talos.effector_pose("right_foot")
    talos.set_pose_target("right_foot", start + np.array([0.0, 0.0, 0.05]))
    reports = step_checked(talos, 3.0)
    assert talos.effector_pose("right_foot")[0][2] - start[2] == pytest.approx(0.05, abs=2e-3)
    # Standing on the left foot alone, with its CoP inside the allowed rectangle.
    for report in reports:
        (left,) = report.contacts
        assert left.name == "left_foot" and left.cop_ratio <= 1.0 + 1e-6


def test_the_quadruped_lifts_one_leg(step_checked):
    anymal = Retargeter(load_preset("anymal"))
    assert anymal.reset()
    assert anymal.request_contact("lf_foot", "disable") is None
    step_checked(anymal, 6.0)
    assert anymal.phase("lf_foot") is ContactPhase.DISABLED
    start, _ = anymal.effector_pose("lf_foot")
    anymal.set_pose_target("lf_foot", start + np.array([0.0, 0.0, 0.08]))
    step_checked(anymal, 4.0)
    assert anymal.effector_pose("lf_foot")[0][2] - start[2] > 0.07
    # The three stance feet carry the whole weight.
    assert sum(c.normal_force for c in anymal.seiko.contacts) == pytest.approx(anymal.robot.mass * 9.81, rel=1e-3)


def test_requests_that_make_no_sense_are_refused_with_a_reason(talos):
    assert "not in contact" in talos.request_contact("left_hand", "disable")
    assert "already in contact" in talos.request_contact("left_foot", "enable")
    assert "push mode needs" in talos.request_contact("left_hand", "push_on")
    assert talos.request_contact("right_foot", "disable") is None
    assert "already disabling" in talos.request_contact("right_foot", "disable")
    assert "while disabling" in talos.request_contact("right_foot", "enable")
    assert "only contact" in talos.request_contact("left_foot", "disable")
    with pytest.raises(KeyError):
        talos.request_contact("tail", "enable")
    with pytest.raises(ValueError):
        talos.request_contact("left_hand", "grab")


def test_a_disable_that_cannot_complete_times_out_and_keeps_the_contact(talos_preset, step_checked):
    """A Talos with 30 % of its joint torques stands on two feet but not on one: unloading a
    foot stalls where the stance leg's torques saturate, and the request is abandoned."""
    weak = dataclasses.replace(talos_preset, limits=dataclasses.replace(talos_preset.limits, torque_factor=0.3))
    talos = Retargeter(weak)
    assert talos.reset()
    # Shorter than the default (2 x the unloading time + 3 s) to keep the test quick.
    talos.switching.disable_timeout_factor = 0.5
    talos.switching.disable_timeout_margin = 1.0
    assert talos.request_contact("right_foot", "disable") is None
    events = []
    for _ in range(int(6.0 / DT)):
        result = talos.update(DT)
        assert result.ok
        events += result.events
    assert any("right_foot: disable timed out" in e and "cannot carry the load" in e for e in events), events
    assert talos.seiko.effectors["right_foot"].enabled
    assert talos.phase("right_foot") in (ContactPhase.ENABLING, ContactPhase.ENABLED)
    step_checked(talos, 2.0)  # and it goes on, feasible, with the contact kept


def test_a_disable_that_would_leave_a_line_of_support_is_refused(step_checked):
    """On three feet a quadruped can release none of them: two feet are a line."""
    anymal = Retargeter(load_preset("anymal"))
    anymal.reset()
    assert anymal.request_contact("lf_foot", "disable") is None
    # While it unloads, the support that will remain is the three others: none can go either.
    for foot in ("rf_foot", "lh_foot", "rh_foot"):
        reason = anymal.request_contact(foot, "disable")
        assert reason is not None and "line" in reason, reason
    step_checked(anymal, 4.0)
    assert anymal.phase("lf_foot") is ContactPhase.DISABLED
    for foot in ("rf_foot", "lh_foot", "rh_foot"):
        assert "line" in anymal.request_contact(foot, "disable")
        assert anymal.phase(foot) is ContactPhase.ENABLED
    assert len(anymal.seiko.contacts) == 3


def test_enabling_a_hand_loads_it_to_its_minimum_then_push_mode_raises_the_force(talos, step_checked):
    hand = talos.seiko.effectors["left_hand"]
    talos.set_pose_target("left_hand", np.array([0.45, 0.30, 1.0]))
    step_checked(talos, 4.0)
    assert talos.request_contact("left_hand", "enable") is None
    assert talos.phase("left_hand") is ContactPhase.ENABLING
    held_at = hand.target_position.copy()
    step_checked(talos, 2.0)
    assert talos.phase("left_hand") is ContactPhase.ENABLED
    assert hand.normal_force >= hand.spec.normal_force[0] - 1e-9  # (to the solver's rounding)
    assert np.linalg.norm(talos.effector_pose("left_hand")[0] - held_at) < 1e-4
    # Pushes against the wall (normal -x): the world force points along -x.
    assert talos.reference().effector("left_hand").wrench[0] < -9.0

    before = hand.normal_force
    assert talos.request_contact("left_hand", "push_on") is None
    step_checked(talos, 3.0, on_step=lambda r: r.set_normal_force_velocity("left_hand", 8.0))
    # The push target may run at most 5 N ahead of the force: the force rose by more than that.
    assert hand.normal_force > before + 10.0
    assert talos.request_contact("left_hand", "push_off") is None
    assert np.all(hand.wrench_target == 0.0)


@settings(max_examples=20, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(
    st.lists(
        st.tuples(st.sampled_from(["lf_foot", "rf_foot", "lh_foot", "rh_foot"]), st.sampled_from(["enable", "disable"]),
                  st.integers(1, 600)),
        min_size=1, max_size=8,
    )
)
def test_random_contact_commands_never_leave_a_quadruped_on_fewer_than_three_feet(go2_preset, commands):
    """Whatever the operator asks, in whatever order and timing: at least three feet hold the
    Go2 (and three will, once the unloading ones are gone), every state stays feasible — the CoM
    margin over the support included."""
    go2 = Retargeter(go2_preset, fade_in=0.2)
    assert go2.reset()
    checker = FeasibilityChecker(go2.robot, com_margin=go2_preset.support.com_margin)
    for foot, action, steps in commands:
        go2.request_contact(foot, action)  # refusals are expected; exceptions are not
        for _ in range(steps):
            result = go2.update(DT)
            assert result.ok, result.fault
            contacts = go2.seiko.contacts
            assert len(contacts) >= 3
            assert sum(not c.releasing for c in contacts) >= 3
            report = checker.check(go2.seiko.q, go2.seiko.tau, go2.contact_samples(), go2.base_wrench)
            assert report.feasible, f"after {commands}: {report.summary()}"
