"""The MuJoCo backend, driven directly (no Zenoh), as fast as the machine runs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from seiko.adapters.sim.mjcf import SimOptions
from seiko.adapters.sim.mujoco_backend import MujocoBackend, standing_backend
from seiko.contact import ContactPhase
from seiko.environment import Prop
from seiko.protocol import EffectorReference, Header, Kind, Reference

DT = 0.002  # s, one adapter tick (4 physics steps)
G = 9.81


def reference(backend: MujocoBackend, q: np.ndarray, tau: np.ndarray, phases: dict[str, ContactPhase]) -> Reference:
    nv = backend.model.nv
    effectors = [
        EffectorReference(name, phase, np.zeros(6), np.zeros(3), np.array([0.0, 0, 0, 1]))
        for name, phase in phases.items()
    ]
    return Reference(Header(Kind.REFERENCE, 1, 0.0, "test"), 0, 0.0, q, np.zeros(nv), tau, q[7:].copy(), effectors)


def run(backend: MujocoBackend, seconds: float):
    measurement = None
    for _ in range(int(round(seconds / DT))):
        measurement = backend.step(DT)
    return measurement


@pytest.fixture
def standing(talos_preset) -> MujocoBackend:
    return standing_backend(talos_preset)


def test_standing_still_on_the_static_torques_for_seconds(standing):
    q0 = standing.data.qpos.copy()
    start = standing.measure()
    end = run(standing, 4.0)
    assert standing.time == pytest.approx(4.0)
    assert abs(end.base_pose[2] - start.base_pose[2]) < 0.002  # sinks into the ground by < 2 mm
    assert np.max(np.abs(end.positions - start.positions)) < 0.003  # rad
    assert np.max(np.abs(end.velocities)) < 1e-3
    summary = standing.summary()["balance"]
    assert not summary["fell"] and not summary["slipped"]
    assert max(summary["slip_max"].values()) < 1e-3
    assert np.linalg.norm(standing.data.qpos[:2] - q0[:2]) < 0.002  # the base settles, the feet stay


def test_foot_wrenches_carry_the_weight_and_equal_the_contact_forces(standing, talos_robot):
    measurement = run(standing, 1.0)
    feet = measurement.wrenches["left_foot"] + measurement.wrenches["right_foot"]
    weight = talos_robot.mass * G
    assert feet[2] == pytest.approx(weight, rel=0.01)
    assert np.linalg.norm(feet[:2]) < 0.01 * weight
    assert np.allclose(measurement.wrenches["left_hand"], 0.0)
    # The same wrench from MuJoCo's per-contact API, moved to the sole frame origin.
    model, data = standing.model, standing.data
    left = standing.sim.effectors["left_foot"]
    origin = data.site_xpos[left.site]
    expected, local = np.zeros(6), np.zeros(6)
    for i in range(data.ncon):
        contact = data.contact[i]
        if left.geom not in contact.geom:
            continue
        mujoco.mj_contactForce(model, data, i, local)
        force = contact.frame.reshape(3, 3).T @ local[:3] * (1.0 if contact.geom[1] == left.geom else -1.0)
        expected += np.concatenate((force, np.cross(contact.pos - origin, force)))
    assert np.allclose(standing.effector_wrenches()["left_foot"], expected, atol=1e-6)
    # The centre of pressure lies under the sole.
    wrench = measurement.wrenches["left_foot"]
    cop = origin[:2] + np.array([-wrench[4], wrench[3]]) / wrench[2]
    assert np.all(np.abs(cop - origin[:2]) < [0.11, 0.07])


def test_a_pushed_hand_moves_and_its_wrench_is_measured(standing):
    run(standing, 0.2)
    start = standing.effector_frames()["left_hand"][0].copy()
    push = np.array([0.0, 0.0, 30.0, 0.0, 0.0, 0.0])  # N up, world
    standing.apply_external_wrench("left_hand", push, duration=0.5)
    during = run(standing, 0.4)
    assert np.allclose(during.wrenches["left_hand"], push, atol=1e-3)  # no contact on the hand: only the push
    moved = standing.effector_frames()["left_hand"][0] - start
    assert moved[2] > 0.005  # along the push: the joint servos give way (the arm is stiffer sideways)
    after = run(standing, 1.5)
    assert np.allclose(after.wrenches["left_hand"], 0.0, atol=1e-9)
    assert np.linalg.norm(standing.effector_frames()["left_hand"][0] - start) < 0.005  # the servos bring it back
    assert not standing.summary()["balance"]["fell"]


def test_props_collide(talos_preset):
    """A table under the left hand stops the hand pushed down onto it; without it, the hand sinks further."""
    def pushed_down(props: tuple[Prop, ...]) -> tuple[float, np.ndarray]:
        backend = standing_backend(talos_preset, props)
        hand = backend.effector_frames()["left_hand"][0].copy()
        backend.apply_external_wrench("left_hand", np.array([0.0, 0.0, -80.0, 0, 0, 0]), duration=1.0)
        measurement = run(backend, 0.8)
        return backend.effector_frames()["left_hand"][0][2] - hand[2], measurement.wrenches["left_hand"]

    free_drop, _ = pushed_down(())
    hand = np.array([0.164, 0.468, 0.665])  # m, the left hand frame at the initial configuration
    top = hand[2] - 0.005  # the table top, 5 mm under it
    table = Prop("table", (0.3, 0.3, top), (hand[0], hand[1], top / 2))
    stopped, wrench = pushed_down((table,))
    radius = SimOptions().point_radius
    assert free_drop < -0.012
    assert stopped == pytest.approx(-(0.005 - radius), abs=0.0015)  # the sphere rests on the table top
    assert -80.0 + 20.0 < wrench[2] < 0.0  # the table carries most of the push


def test_commands_are_tracked_and_hold_keeps_the_last(standing, talos):
    start = standing.measure()
    arm = standing.sim.joint_names.index("arm_right_4_joint")
    target = start.positions.copy()
    target[arm] -= 0.3
    q_reference = np.concatenate((start.base_pose[:3], start.base_pose[3:], target))
    phases = {"left_foot": ContactPhase.ENABLED, "right_foot": ContactPhase.ENABLED}
    tau = talos.seiko.tau.copy()  # the static torques of the standing posture
    for k in range(1, 501):  # ramp over 1 s
        positions = start.positions + (target - start.positions) * k / 500
        standing.command(positions, tau, reference(standing, q_reference, tau, phases))
        standing.step(DT)
    standing.hold()
    held = run(standing, 1.0)
    assert held.positions[arm] == pytest.approx(target[arm], abs=0.01)
    assert np.max(np.abs(held.velocities)) < 0.01


def test_contacts_follow_the_reference_phases(standing, talos):
    """Which effectors must not slip: the reference's contacts in any phase but DISABLED."""
    assert standing.contacts == {"left_foot", "right_foot"}  # the preset's defaults, before any reference
    start = standing.measure()
    q = np.concatenate((start.base_pose, start.positions))
    phases = {"left_foot": ContactPhase.ENABLED, "right_foot": ContactPhase.DISABLED, "left_hand": ContactPhase.ENABLING}
    standing.command(start.positions, talos.seiko.tau, reference(standing, q, talos.seiko.tau, phases))
    assert standing.contacts == {"left_foot", "left_hand"}


def test_external_wrench_arguments_are_checked(standing):
    with pytest.raises(KeyError, match="unknown effector"):
        standing.apply_external_wrench("tail", np.zeros(6), 1.0)
    with pytest.raises(ValueError, match="6-vector"):
        standing.apply_external_wrench("left_hand", np.zeros(3), 1.0)


def test_physics_runs_at_2_khz_with_substeps(talos_preset):
    backend = standing_backend(talos_preset, options=SimOptions(timestep=0.0005))
    backend.step(0.002)
    assert backend.time == pytest.approx(0.002)
    assert backend.model.opt.timestep == 0.0005


def test_in_real_time_late_ticks_catch_up_with_the_clock(talos_preset):
    now = [100.0]
    backend = standing_backend(talos_preset, clock=lambda: now[0])
    backend.step(DT)  # the first step sets the clock origin
    assert backend.time == 0.0
    for late in (0.002, 0.005, 0.0021):  # ticks on time, late, slightly late
        now[0] += late
        backend.step(DT)
    assert backend.time == pytest.approx(0.0091, abs=0.0005 / 2 + 1e-9)
    now[0] += 1.0  # a one-second stall: catch up 10 ticks' worth, drop the rest
    backend.step(DT)
    assert backend.time == pytest.approx(0.0091 + 10 * DT, abs=0.0003)
    assert backend.summary()["dropped_time"] == pytest.approx(1.0 - 10 * DT, abs=0.0003)
