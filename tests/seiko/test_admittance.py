"""Admittance: pushes on a free effector move it, up to where feasibility stops them."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.admittance import AdmittanceParams, admittance_velocity
from seiko.scenario import parse_scenario
from seiko.offline import run_scenario


def test_the_law_has_a_deadband_a_gain_and_a_limit():
    hand = AdmittanceParams.for_contact("point")
    assert np.allclose(admittance_velocity([9.0, 0, 0, 0, 0, 0], hand)[0], 0.0)
    v, w = admittance_velocity([0, 20.0, 0, 0, 0, 5.0], hand)
    assert np.allclose(v, [0, 0.003 * 10.0, 0]) and np.allclose(w, 0.0)
    v, _ = admittance_velocity([500.0, 0, 0, 0, 0, 0], hand)
    assert np.allclose(v, [0.1, 0, 0])
    foot = AdmittanceParams.for_contact("plane")
    _, w = admittance_velocity([0, 0, 0, 0, 0, 4.0], foot)
    assert np.allclose(w, [0, 0, 0.05 * (4.0 - 3.0)])
    _, w = admittance_velocity([0, 0, 0, 0, 0, 13.0], foot)
    assert np.allclose(w, [0, 0, 0.1])  # clamped


def test_a_20_newton_push_moves_the_hand_until_feasibility_stops_it(talos, step_checked):
    step_checked(talos, 2.0)  # past the fade-in
    start, _ = talos.effector_pose("left_hand")
    talos.set_external_wrench("left_hand", [20.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    reports = step_checked(talos, 4.0)
    moved = talos.effector_pose("left_hand")[0] - start
    # The admittance speed: 0.003 (m/s)/N beyond the 10 N deadband = 3 cm/s along the push.
    assert moved[0] == pytest.approx(0.03 * 4.0, rel=0.25) and abs(moved[1]) < 0.01
    reports += step_checked(talos, 36.0)
    assert max(r.max_torque_ratio for r in reports) <= 1.0 + 1e-6
    # It stopped at the boundary: pushing on does not move it any more.
    before = talos.effector_pose("left_hand")[0]
    step_checked(talos, 3.0)
    assert np.linalg.norm(talos.effector_pose("left_hand")[0] - before) < 5e-3
    assert any(name.startswith(("torque/", "position/", "left_foot/", "right_foot/")) for name in talos.active_constraints())
    # Releasing the push stops the motion (the target settles within its filter radius).
    talos.set_external_wrench("left_hand", None)
    released = talos.effector_pose("left_hand")[0]
    step_checked(talos, 2.0)
    settled = talos.effector_pose("left_hand")[0]
    step_checked(talos, 1.0)
    assert np.linalg.norm(settled - released) < 0.03
    assert np.linalg.norm(talos.effector_pose("left_hand")[0] - settled) < 1e-3


def test_contacts_do_not_yield(talos, step_checked):
    start, _ = talos.effector_pose("left_foot")
    talos.set_external_wrench("left_foot", [0.0, 200.0, 0.0, 0.0, 0.0, 10.0])
    step_checked(talos, 1.0)
    assert np.linalg.norm(talos.effector_pose("left_foot")[0] - start) < 1e-6


def test_a_scenario_push_event_is_applied_for_its_duration(talos_preset):
    scenario = parse_scenario(
        'robot = "talos"\nduration = 5.0\n'
        '[[events]]\nt = 2.0\neffector = "right_hand"\nwrench = [0.0, -25.0, 0.0, 0.0, 0.0, 0.0]\nduration = 2.0\n'
    )
    run = run_scenario(scenario, talos_preset)
    y = run.arrays["target__right_hand"][:, 1]
    t = run.arrays["t"]
    # Pushed toward -y at 0.003 x 15 N = 4.5 cm/s between 2 s and 4 s, still afterwards.
    assert y[t.searchsorted(4.0)] - y[t.searchsorted(2.0)] == pytest.approx(-0.09, abs=0.03)
    assert abs(y[-1] - y[t.searchsorted(4.3)]) < 0.01
    assert run.summary.infeasible_steps == 0


def test_a_push_adds_to_an_absolute_operator_command(talos, step_checked):
    step_checked(talos, 2.0)
    start, rotation = talos.effector_pose("right_hand")
    pushed = []

    def command_and_push(r):
        r.set_pose_target("right_hand", start, rotation)  # the operator holds the hand here
        r.set_external_wrench("right_hand", [0.0, 0.0, 30.0, 0.0, 0.0, 0.0])
        pushed.append(r.effector_pose("right_hand")[0][2] - start[2])

    step_checked(talos, 2.0, on_step=command_and_push)
    # 0.003 x 20 N = 6 cm/s upward although the operator streams the same absolute target.
    assert pushed[-1] == pytest.approx(0.06 * 2.0, rel=0.3)
    talos.set_external_wrench("right_hand", None)
    step_checked(talos, 2.0, on_step=lambda r: r.set_pose_target("right_hand", start, rotation))
    # The displacement stays: the push moved the reference, the operator's command rides on it.
    assert talos.effector_pose("right_hand")[0][2] - start[2] > 0.08
