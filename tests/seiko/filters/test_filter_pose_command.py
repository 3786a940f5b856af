"""Clutch processing and the full pose-command filter."""

import math
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given
from hypothesis import strategies as st

from seiko.filters import FilterPoseCommand, PoseCommandProcessing, PoseFilterParams, yaw_split

DT = 0.002
ZERO = np.zeros(3)
EX, EY, EZ = np.eye(3)


def rot(v):
    return pin.exp3(np.asarray(v, dtype=float))


def rz(angle):
    return rot([0.0, 0.0, angle])


def angle_between(R, C):
    return float(np.linalg.norm(pin.log3(R @ C.T)))


P0 = np.array([0.4, -0.2, 0.9])
R0 = rot([0.1, -0.3, 0.7])


def make_filter(**overrides):
    return FilterPoseCommand(replace(PoseFilterParams(), **overrides), P0, R0)


# --- yaw split and clutch processing ------------------------------------------------------------


@given(st.lists(st.floats(-3.0, 3.0), min_size=3, max_size=3))
def test_yaw_split_is_exact_and_yaw_only(v):
    R = rot(v)
    r_yaw, r_rp = yaw_split(R)
    np.testing.assert_allclose(r_yaw @ r_rp, R, atol=1e-14)
    np.testing.assert_allclose(r_yaw[2], EZ, atol=0.0)
    assert abs(r_rp[1, 0]) < 1e-12 and r_rp[0, 0] >= -1e-12  # no yaw left


def test_yaw_split_at_gimbal_lock_still_recomposes():
    R = rz(0.4) @ rot([0.0, math.pi / 2, 0.0]) @ rot([0.3, 0.0, 0.0])
    r_yaw, r_rp = yaw_split(R)
    np.testing.assert_allclose(r_yaw @ r_rp, R, atol=1e-14)


def test_processing_released_is_zero_motion():
    proc = PoseCommandProcessing(scaling_lin=2.0)
    for k in range(5):
        pos, R = proc.update(False, np.full(3, k), rot([k, 0.0, 1.0]))
        assert np.all(pos == 0.0) and np.all(R == np.eye(3))
    assert not proc.is_integrating


def test_processing_held_gives_the_heading_aligned_displacement():
    heading = 0.5 * math.pi
    offset_R = rz(heading) @ rot([0.0, 0.3, 0.0]) @ rot([0.2, 0.0, 0.0])
    offset_p = np.array([1.0, 2.0, 3.0])
    proc = PoseCommandProcessing(scaling_lin=2.0)
    proc.update(False, offset_p, offset_R)
    world_step = np.array([0.0, 0.01, 0.02])
    world_turn = np.array([0.1, -0.2, 0.3])
    pos, R = proc.update(True, offset_p + world_step, rot(world_turn) @ offset_R)
    # Forward for an operator facing +y is +x for the robot.
    np.testing.assert_allclose(pos, 2.0 * rz(-heading) @ world_step, atol=1e-15)
    np.testing.assert_allclose(pos, [0.02, 0.0, 0.04], atol=1e-15)
    np.testing.assert_allclose(pin.log3(R), rz(-heading) @ world_turn, atol=1e-12)
    assert proc.is_integrating
    # The offset stays frozen while held.
    pos, R = proc.update(True, offset_p, offset_R)
    np.testing.assert_allclose(pos, ZERO, atol=1e-15)
    np.testing.assert_allclose(R, np.eye(3), atol=1e-15)


# --- relative (clutch) mode ---------------------------------------------------------------------


def test_no_motion_while_the_clutch_is_released():
    filt = make_filter()
    rng = np.random.default_rng(0)
    for _ in range(500):
        p, R = filt.update(DT, False, rng.normal(size=3), rot(rng.normal(size=3)), ZERO, ZERO, P0, R0)
        np.testing.assert_array_equal(p, P0)
        np.testing.assert_allclose(R, R0, atol=1e-15)


def test_first_update_after_reset_takes_the_tracker_offset():
    filt = make_filter()
    filt.update(DT, True, np.array([5.0, 5.0, 5.0]), rot([2.0, 0.0, 0.0]), ZERO, ZERO, P0, R0)
    target_p, target_R = filt.target
    np.testing.assert_allclose(target_p, P0, atol=1e-15)
    np.testing.assert_allclose(target_R, R0, atol=1e-15)


def hold_and_move(filt, raw_p0, raw_R0, step, turn, steps, center=(P0, R0)):
    """Press at (raw_p0, raw_R0), then move the tracker linearly to +step / +turn (world)."""
    filt.update(DT, False, raw_p0, raw_R0, ZERO, ZERO, *center)
    for k in range(1, steps + 1):
        s = k / steps
        out = filt.update(DT, True, raw_p0 + s * step, rot(s * turn) @ raw_R0, ZERO, ZERO, *center)
    return out


def test_displacement_follows_the_tracker_while_held():
    filt = make_filter()
    heading = 1.0
    raw_p0, raw_R0 = np.array([2.0, 1.0, 1.0]), rz(heading)
    step, turn = np.array([0.01, -0.015, 0.005]), np.array([0.0, 0.1, -0.05])
    hold_and_move(filt, raw_p0, raw_R0, step, turn, steps=100)
    target_p, target_R = filt.target
    np.testing.assert_allclose(target_p, P0 + rz(-heading) @ step, atol=1e-14)
    np.testing.assert_allclose(target_R, rot(rz(-heading) @ turn) @ R0, atol=1e-14)
    # Holding still, the filtered output converges onto the target and stops.
    for _ in range(2000):
        p, R = filt.update(DT, True, raw_p0 + step, rot(turn) @ raw_R0, ZERO, ZERO, P0, R0)
    np.testing.assert_allclose(p, target_p, atol=1e-12)
    assert angle_between(R, target_R) < 1e-10
    assert np.all(filt.velocity[0] == 0.0) and np.all(filt.velocity[1] == 0.0)


def test_anchor_is_reclamped_on_release():
    filt = make_filter()
    step, turn = 0.1 * EX, 0.5 * EZ
    hold_and_move(filt, ZERO, np.eye(3), step, turn, steps=50)
    np.testing.assert_allclose(filt.target[0], P0 + step, atol=1e-14)
    # Release: the unreachable part of the command is dropped, the anchor lands on the spheres.
    filt.update(DT, False, step, rot(turn), ZERO, ZERO, P0, R0)
    anchor_p, anchor_R = filt.anchor
    np.testing.assert_allclose(anchor_p, P0 + 0.03 * EX, atol=1e-14)
    np.testing.assert_allclose(pin.log3(anchor_R @ R0.T), 0.2 * EZ, atol=1e-12)
    # While released, the tracker moves freely without moving the target.
    for k in range(20):
        filt.update(DT, False, np.full(3, k), rot([0.0, k, 0.0]), ZERO, ZERO, P0, R0)
        np.testing.assert_allclose(filt.target[0], anchor_p, atol=1e-15)
    # A second press-and-move adds to the new anchor.
    hold_and_move(filt, ZERO, np.eye(3), -0.01 * EY, ZERO, steps=10)
    np.testing.assert_allclose(filt.target[0], P0 + 0.03 * EX - 0.01 * EY, atol=1e-14)


def test_anchor_inside_the_spheres_is_kept_on_release():
    filt = make_filter()
    hold_and_move(filt, ZERO, np.eye(3), 0.01 * EY, 0.05 * EX, steps=10)
    filt.update(DT, False, ZERO, np.eye(3), ZERO, ZERO, P0, R0)
    np.testing.assert_allclose(filt.anchor[0], P0 + 0.01 * EY, atol=1e-15)
    np.testing.assert_allclose(pin.log3(filt.anchor[1] @ R0.T), 0.05 * EX, atol=1e-12)


def test_velocity_command_moves_the_anchor_and_stops_at_the_sphere():
    filt = make_filter()
    v_lin, v_ang = 0.1 * EX, 0.5 * EZ
    for k in range(1, 1001):
        filt.update(DT, False, ZERO, np.eye(3), v_lin, v_ang, P0, R0)
        anchor_p, anchor_R = filt.anchor
        np.testing.assert_allclose(anchor_p, P0 + min(0.1 * k * DT, 0.03) * EX, atol=1e-12)
        np.testing.assert_allclose(pin.log3(anchor_R @ R0.T), min(0.5 * k * DT, 0.2) * EZ, atol=1e-12)
    p, R = filt.value
    np.testing.assert_allclose(p, P0 + 0.03 * EX, atol=1e-9)
    assert angle_between(R, R0) == pytest.approx(0.2, abs=1e-9)


def test_velocity_command_is_integrated_at_speed_when_the_robot_follows():
    filt = make_filter()
    center_p, center_R = P0, R0
    v = 0.05
    positions = []
    for k in range(1, 1501):
        center_p, center_R = filt.update(DT, False, ZERO, np.eye(3), v * EX, ZERO, center_p, center_R)
        positions.append(center_p)
        # The robot keeps up, so the sphere never clamps the anchor.
        np.testing.assert_allclose(filt.anchor[0], P0 + v * k * DT * EX, atol=1e-12)
    speed = (positions[-1][0] - positions[-501][0]) / (500 * DT)
    assert speed == pytest.approx(v, rel=1e-6)


def test_velocity_command_does_not_wind_up_when_the_robot_saturates():
    """The robot cannot go beyond x = 0.5; ten seconds of pushing further must not be stored."""
    filt = FilterPoseCommand(PoseFilterParams(), np.array([0.3, 0.0, 0.0]), np.eye(3))
    center = np.array([0.3, 0.0, 0.0])
    for _ in range(5000):
        out, _ = filt.update(DT, False, ZERO, np.eye(3), 0.1 * EX, ZERO, center, np.eye(3))
        center = np.minimum(out, 0.5)
        assert np.linalg.norm(filt.anchor[0] - center) <= 0.03 + 1e-12
    assert out[0] == pytest.approx(0.53, abs=1e-6)
    for _ in range(500):
        out, _ = filt.update(DT, False, ZERO, np.eye(3), -0.1 * EX, ZERO, center, np.eye(3))
        center = np.minimum(out, 0.5)
    assert out[0] < 0.5


def test_local_frame_rotates_commands_by_the_center_orientation():
    center_R = rz(0.5 * math.pi)
    filt = FilterPoseCommand(PoseFilterParams(is_local_frame=True), P0, center_R)
    for _ in range(50):
        filt.update(DT, False, ZERO, np.eye(3), 0.1 * EX, 0.5 * EX, P0, center_R)
    anchor_p, anchor_R = filt.anchor
    np.testing.assert_allclose(anchor_p, P0 + 0.01 * EY, atol=1e-12)
    np.testing.assert_allclose(pin.log3(anchor_R @ center_R.T), 0.05 * EY, atol=1e-12)
    # Clutch displacements are also expressed in the center frame, rotations on the right.
    hold_and_move(filt, ZERO, np.eye(3), 0.01 * EX, 0.1 * EX, steps=10, center=(P0, center_R))
    target_p, target_R = filt.target
    np.testing.assert_allclose(target_p, anchor_p + 0.01 * EY, atol=1e-12)
    np.testing.assert_allclose(target_R, anchor_R @ rot(0.1 * EX), atol=1e-12)


def test_reset_every_cycle_then_release_starts_from_the_last_pose():
    filt = make_filter()
    for k in range(100):
        pose = (P0 + 0.001 * k * EX, rot([0.0, 0.0, 0.01 * k]) @ R0)
        filt.reset(*pose)
    for _ in range(10):
        p, R = filt.update(DT, False, np.full(3, 3.0), rot([1.0, 0, 0]), ZERO, ZERO, *pose)
        np.testing.assert_array_equal(p, pose[0])
        np.testing.assert_allclose(R, pose[1], atol=1e-15)


# --- absolute mode ------------------------------------------------------------------------------


def test_absolute_target_beyond_the_radius_is_clamped_around_the_center():
    filt = make_filter(use_raw_vr_pose=False)
    raw_p = P0 + np.array([1.0, 0.5, -0.2])
    raw_R = rot([0.0, 1.0, 0.0]) @ R0
    for _ in range(2000):
        p, R = filt.update(DT, False, raw_p, raw_R, 0.3 * EX, ZERO, P0, R0)
    unit = (raw_p - P0) / np.linalg.norm(raw_p - P0)
    np.testing.assert_allclose(filt.target[0], P0 + 0.03 * unit, atol=1e-14)
    np.testing.assert_allclose(pin.log3(filt.target[1] @ R0.T), [0.0, 0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(p, P0 + 0.03 * unit, atol=1e-12)
    assert angle_between(R, R0) == pytest.approx(0.2, abs=1e-10)


def test_absolute_target_within_the_radius_is_tracked_exactly():
    filt = make_filter(use_raw_vr_pose=False)
    raw_p, raw_R = P0 + 0.02 * EY, rot([0.1, 0.0, 0.0]) @ R0
    for _ in range(2000):
        p, R = filt.update(DT, False, raw_p, raw_R, ZERO, ZERO, P0, R0)
    np.testing.assert_allclose(p, raw_p, atol=1e-12)
    assert angle_between(R, raw_R) < 1e-10


def test_unreachable_absolute_target_saturates_gracefully():
    """A target 1 m beyond a workspace of radius 0.5 m: the command stays 3 cm ahead of the
    robot, which stops at the boundary, and the output is rate limited throughout."""
    filt = FilterPoseCommand(PoseFilterParams(use_raw_vr_pose=False), ZERO, np.eye(3))
    center = ZERO
    raw = np.array([1.5, 0.0, 0.0])
    prev = ZERO
    for k in range(6000):
        if k == 4000:
            raw = np.array([0.2, 0.0, 0.0])
        out, _ = filt.update(DT, False, raw, np.eye(3), ZERO, ZERO, center, np.eye(3))
        assert np.linalg.norm(filt.target[0] - center) <= 0.03 + 1e-12
        assert np.all(np.abs(out - prev) <= 0.2 * DT + 1e-12)
        assert np.linalg.norm(out) <= 0.53 + 1e-9
        if k == 3999:
            np.testing.assert_allclose(out, [0.53, 0.0, 0.0], atol=1e-6)
        prev = out
        # The robot tracks the command perfectly inside its workspace and stops at its edge.
        center = out * min(1.0, 0.5 / max(np.linalg.norm(out), 1e-12))
    np.testing.assert_allclose(out, raw, atol=1e-9)


def test_switching_from_absolute_to_relative_mode_continues_from_the_target():
    filt = make_filter(use_raw_vr_pose=False)
    for _ in range(100):
        filt.update(DT, False, P0 + 0.01 * EZ, R0, ZERO, ZERO, P0, R0)
    last_target = filt.target
    filt.params = replace(filt.params, use_raw_vr_pose=True)
    filt.update(DT, True, np.array([9.0, 9.0, 9.0]), rot([1.0, 2.0, 0.0]), ZERO, ZERO, P0, R0)
    np.testing.assert_allclose(filt.target[0], last_target[0], atol=1e-15)
    np.testing.assert_allclose(filt.target[1], last_target[1], atol=1e-15)


# --- parameters ---------------------------------------------------------------------------------


def test_defaults_are_the_talos_values():
    p = PoseFilterParams()
    assert (p.use_raw_vr_pose, p.is_local_frame, p.scaling_lin) == (True, False, 1.0)
    assert (p.clamp_radius_lin, p.clamp_radius_ang, p.cutoff_freq) == (0.03, 0.2, 2.0)
    assert (p.max_vel_lin, p.max_acc_lin, p.max_vel_ang, p.max_acc_ang) == (0.2, 2.0, 1.0, 3.0)


@pytest.mark.parametrize(
    "field, value",
    [("clamp_radius_lin", -0.1), ("cutoff_freq", 0.0), ("max_acc_ang", math.inf), ("scaling_lin", math.nan)],
)
def test_invalid_params_are_rejected(field, value):
    with pytest.raises(ValueError):
        PoseFilterParams(**{field: value})


def test_changing_params_updates_the_limits():
    filt = make_filter(use_raw_vr_pose=False)
    filt.params = replace(filt.params, max_vel_lin=0.01, clamp_radius_lin=1.0)
    prev = P0
    for _ in range(200):
        p, _ = filt.update(DT, False, P0 + 0.5 * EX, R0, ZERO, ZERO, P0, R0)
        assert np.all(np.abs(p - prev) <= 0.01 * DT + 1e-15)
        prev = p


def test_outputs_are_new_arrays_that_cannot_change_the_filter():
    filt = make_filter()
    outputs = filt.update(DT, True, P0 + 0.01 * EX, rot([0.0, 0.1, 0.0]) @ R0, 0.1 * EX, 0.1 * EZ, P0, R0)

    def state():
        return (*filt.value, *filt.anchor, *filt.target, *filt.velocity)

    before = [array.copy() for array in state()]
    for array in (*outputs, *state()):
        array[...] = 7.0
    for array, expected in zip(state(), before, strict=True):
        np.testing.assert_array_equal(array, expected)


@pytest.mark.parametrize(
    "argument, bad",
    [(2, np.zeros(2)), (3, np.eye(4)), (4, [0.0, 0.0]), (7, np.zeros((3, 1))), (6, "fast")],
)
def test_a_malformed_input_raises_and_leaves_the_filter_as_it_was(argument, bad):
    filt = make_filter()
    args = [DT, True, P0 + 0.01 * EX, rz(0.1) @ R0, 0.1 * EY, ZERO, P0, R0]
    for _ in range(20):
        filt.update(*args)
    before = (filt.anchor, filt.target, filt.value, filt.velocity)
    args[argument] = bad
    with pytest.raises((ValueError, TypeError)):
        filt.update(*args)
    after = (filt.anchor, filt.target, filt.value, filt.velocity)
    for pose_before, pose_after in zip(before, after):
        for part_before, part_after in zip(pose_before, pose_after):
            np.testing.assert_array_equal(part_after, part_before)


def test_update_accepts_any_real_array_like():
    """Lists, integer arrays and strided views give the result of the float64 arrays they equal."""
    reference, other = make_filter(), make_filter()
    R = rz(0.2) @ R0
    strided = np.zeros((3, 6))
    strided[:, ::2] = R
    for k in range(30):
        p, R_out = reference.update(DT, k > 3, P0 + [0.0, 0.0, 0.01], R, np.array([0.0, 1.0, 0.0]), ZERO, P0, R0)
        q, S_out = other.update(DT, k > 3, list(P0 + [0.0, 0.0, 0.01]), strided[:, ::2], np.array([0, 1, 0]), [0, 0, 0], P0, R0)
        np.testing.assert_array_equal(q, p)
        np.testing.assert_array_equal(S_out, R_out)


def test_a_nan_period_gives_a_non_finite_output_not_the_unfiltered_target():
    """The retargeter refuses a non-finite target and restarts the filter; a NaN dt must not
    instead pass the target through without its velocity and acceleration limits."""
    filt = make_filter(use_raw_vr_pose=False, clamp_radius_lin=1.0)
    p, R = filt.update(math.nan, False, P0 + 0.5 * EX, R0, ZERO, ZERO, P0, R0)
    assert not np.all(np.isfinite(p))
