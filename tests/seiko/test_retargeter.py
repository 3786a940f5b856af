"""The command pipeline around the QP: fade-in, ahead positions, clutch, command handling."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.retargeter import Retargeter

DT = 0.002


def test_fade_in_ramps_the_motion_up_over_two_seconds(talos):
    start, _ = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + np.array([0.0, 0.0, 0.3]))
    talos.update(DT)
    assert np.all(talos.seiko.v == 0.0)  # fade ratio 0 on the first step
    ratios = []
    for _ in range(int(2.5 / DT)):
        talos.update(DT)
        ratios.append(talos.fade_ratio)
    assert ratios[int(1.0 / DT)] == pytest.approx(0.5, abs=0.01)
    assert ratios[-1] == 1.0


def test_ahead_positions_extrapolate_six_milliseconds(talos):
    start, _ = talos.effector_pose("right_hand")
    talos.set_pose_target("right_hand", start + np.array([0.1, 0.0, 0.1]))
    for _ in range(1500):
        talos.update(DT)
    reference = talos.reference()
    joints = reference.q[7:]
    assert np.linalg.norm(reference.v[6:]) > 1e-3
    assert np.allclose(reference.joint_positions_ahead, joints + 0.006 * reference.v[6:])


def test_clutch_moves_the_target_by_the_tracker_displacement(talos, step_checked):
    hand_start, rotation = talos.effector_pose("left_hand")
    tracker = np.array([5.0, 5.0, 5.0])  # wherever the VR tracker happens to be
    talos.set_pose_target("left_hand", tracker, rotation, relative=True, clutch=False)
    step_checked(talos, 0.5)
    talos.set_pose_target("left_hand", tracker + [0.3, 0.0, 0.0], rotation, relative=True, clutch=False)
    step_checked(talos, 1.0)
    assert np.linalg.norm(talos.effector_pose("left_hand")[0] - hand_start) < 2e-3  # released: no motion
    talos.set_pose_target("left_hand", tracker + [0.3, 0.0, 0.0], rotation, relative=True, clutch=True)
    step_checked(talos, 0.2)
    talos.set_pose_target("left_hand", tracker + [0.3, 0.0, 0.08], rotation, relative=True, clutch=True)
    step_checked(talos, 4.0)
    moved = talos.effector_pose("left_hand")[0] - hand_start
    # Within the posture trade-off of a few mm (posture weight vs hand weight).
    assert moved[2] == pytest.approx(0.08, abs=1e-2) and abs(moved[0]) < 5e-3


def test_pose_commands_do_not_move_a_contact(talos, step_checked):
    start, _ = talos.effector_pose("left_foot")
    talos.set_pose_target("left_foot", start + np.array([0.0, 0.0, 0.2]))
    step_checked(talos, 1.0)
    assert np.linalg.norm(talos.effector_pose("left_foot")[0] - start) < 1e-6


def test_unknown_effectors_raise(talos):
    with pytest.raises(KeyError, match="left_hand"):
        talos.set_pose_target("left_hnd", np.zeros(3))
    with pytest.raises(KeyError):
        talos.set_velocity_command("tail", np.zeros(3))


def test_velocity_commands_move_the_target_and_stop_with_the_command(talos, step_checked):
    start, _ = talos.effector_pose("right_hand")
    step_checked(talos, 2.0)  # past the fade-in
    step_checked(talos, 1.0, on_step=lambda r: r.set_velocity_command("right_hand", [0.0, 0.0, 0.05]))
    risen = talos.effector_pose("right_hand")[0][2] - start[2]
    assert 0.02 < risen < 0.06
    step_checked(talos, 2.0)
    settled = talos.effector_pose("right_hand")[0][2] - start[2]
    step_checked(talos, 1.0)
    assert abs(talos.effector_pose("right_hand")[0][2] - start[2] - settled) < 1e-3


def test_reset_from_measured_joints_clamps_them_into_the_limits(talos_preset, talos_robot):
    retargeter = Retargeter(talos_preset, robot=talos_robot)
    joints = talos_robot.q_default[7:].copy()
    i = talos_robot.joint_index("arm_left_4_joint")
    joints[i] = talos_robot.limits.position_upper[i] + 0.3
    assert retargeter.reset(joints)
    assert retargeter.seiko.q[7 + i] == talos_robot.limits.position_upper[i]
    with pytest.raises(ValueError):
        retargeter.reset(joints[:-1])


def test_freezing_holds_a_robot_resting_on_a_feasibility_boundary_still(talos):
    """The hand rests where balance and torque limits stop a reach 1 m beyond it, short of its
    target: freezing holds that target, so nothing moves (holding the hand's pose instead would
    release the pull and let the posture task move the robot on its own)."""
    start, _ = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + np.array([0.0, 0.8, 0.6]))
    resting = talos.seiko.q.copy()
    for _ in range(40):  # until it has come to rest (about 15 s)
        for _ in range(int(0.5 / DT)):
            assert talos.update(DT).ok
        moved, resting = np.abs(talos.seiko.q - resting).max(), talos.seiko.q.copy()
        if moved < 1e-5:
            break
    assert moved < 1e-5
    hand, _ = talos.effector_pose("left_hand")
    assert np.linalg.norm(talos.seiko.effectors["left_hand"].target_position - hand) > 0.02  # short of its target (clamped near it)
    talos.freeze()
    for _ in range(int(1.5 / DT)):
        assert talos.update(DT).ok
    assert np.abs(talos.seiko.q - resting).max() < 1e-4


def test_a_payload_on_the_base_is_ramped_into_the_equilibrium(talos, step_checked):
    """A known 100 N load on the base (world -z): the feet take it over at the preset's 20 N/s,
    every state in equilibrium with the wrench it was solved for, then carry m g + 100 N."""
    weight = talos.robot.mass * 9.81
    feet = [talos.seiko.effectors[name] for name in ("left_foot", "right_foot")]
    step_checked(talos, 2.0)  # past the start-up fade-in, which slows every change down
    assert sum(f.normal_force for f in feet) == pytest.approx(weight, rel=1e-5)
    assert talos.set_base_wrench(np.array([0.0, 0.0, -100.0, 0.0, 0.0, 0.0])) is None
    loads = []
    step_checked(talos, 1.0, on_step=lambda r: loads.append(r.base_wrench[2]))
    # 20 N/s: after 1 s a fifth of the load is in the equilibrium, no more.
    assert -loads[-1] == pytest.approx(20.0, abs=0.1)
    assert np.max(np.abs(np.diff(loads))) <= 20.0 * DT + 1e-9
    step_checked(talos, 4.5)
    assert talos.base_wrench[2] == -100.0
    assert sum(f.normal_force for f in feet) == pytest.approx(weight + 100.0, rel=1e-3)
    assert talos.reference().base_wrench[2] == -100.0


def test_absurd_base_wrenches_are_refused(talos):
    assert "finite" in talos.set_base_wrench(np.array([np.nan, 0, 0, 0, 0, 0]))
    assert "beyond" in talos.set_base_wrench(np.array([0, 0, -1e6, 0, 0, 0]))
    assert "6 finite" in talos.set_base_wrench(np.zeros(5))
    assert np.all(talos.base_wrench_command == 0.0)


def test_a_foot_carrying_the_robot_at_a_touchdown_is_a_measurement_not_a_fault(talos):
    weight = talos.seiko.mass * 9.81
    landing = np.array([0.0, 0.0, 2.0 * weight, 0.0, 0.1 * 2.0 * weight, 0.0])  # twice the weight, CoP at the toe
    assert talos.set_external_wrench("left_foot", landing) is None
    assert np.array_equal(talos.external_wrenches["left_foot"], landing)
    assert "beyond" in talos.set_external_wrench("left_foot", np.array([0.0, 0.0, 4.0 * weight, 0.0, 0.0, 0.0]))
    assert not talos.external_wrenches["left_foot"].any()


def test_an_orientation_that_is_not_a_rotation_is_refused(talos):
    position, rotation = talos.effector_pose("left_hand")
    tilt = np.array([[1.0, 0.0, 0.0], [0.0, np.cos(0.3), -np.sin(0.3)], [0.0, np.sin(0.3), np.cos(0.3)]])
    within = rotation @ tilt + 2e-7  # R Rᵀ off I by at most 2·2e-7·√3 < 1e-6: still a rotation
    assert talos.set_pose_target("left_hand", position, within) is None
    before = talos.commands["left_hand"]
    for bad in (
        -rotation,  # a rotation and a reflection: det -1
        rotation[:, [1, 0, 2]],  # two axes swapped: det -1
        rotation * 1.001,  # not unit
        rotation + 1e-4,  # not orthogonal
        np.where(np.eye(3) > 0, np.nan, rotation),
        np.eye(4),
    ):
        assert "not a rotation" in talos.set_pose_target("left_hand", position, bad)
        assert talos.commands["left_hand"] is before  # nothing stored


def test_a_pose_command_for_a_contact_is_refused_and_never_acts_later(step_checked):
    """Go2: a +10 cm target sent while the foot is a contact must not lift it by itself once
    the contact is released (it used to be stored and executed: 9.8 cm)."""
    from seiko.preset import load_preset

    go2 = Retargeter(load_preset("go2"))
    assert go2.reset()
    start, _ = go2.effector_pose("rf_foot")
    reason = go2.set_pose_target("rf_foot", start + np.array([0.0, 0.0, 0.10]))
    assert reason is not None and "contact" in reason
    assert go2.request_contact("rf_foot", "disable") is None
    # Still a contact while it unloads: refused too.
    assert go2.set_pose_target("rf_foot", start + np.array([0.0, 0.0, 0.10])) is not None
    step_checked(go2, 3.0)
    assert not go2.seiko.effectors["rf_foot"].enabled
    step_checked(go2, 2.0)
    # Where it was released, within the posture trade-off of a free foot (2 mm), not 10 cm up.
    assert np.linalg.norm(go2.effector_pose("rf_foot")[0] - start) < 5e-3
    # Now free, it takes commands.
    assert go2.set_pose_target("rf_foot", start + np.array([0.0, 0.0, 0.05])) is None
    step_checked(go2, 2.0)
    assert go2.effector_pose("rf_foot")[0][2] - start[2] == pytest.approx(0.05, abs=5e-3)
