"""The MuJoCo model compiled from the preset's URDF agrees with the Pinocchio (SEIKO) model."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from seiko.adapters.sim.mjcf import SimModel, build_model
from seiko.environment import Prop
from seiko.preset import load_preset, parse_preset
from seiko.retargeter import initial_configuration


@pytest.fixture(scope="module")
def talos_sim(talos_preset, talos_robot) -> SimModel:
    wall = Prop("wall", (0.1, 1.6, 2.0), (0.5, 0.3, 1.0), friction=0.9)
    return build_model(talos_preset, talos_robot, (wall,))


def test_joints_match_the_pinocchio_order_limits_and_efforts(talos_sim, talos_robot):
    model, pinocchio = talos_sim.model, talos_robot.model
    assert talos_sim.joint_names == talos_robot.joint_names
    for i, name in enumerate(talos_robot.joint_names):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        assert model.jnt_qposadr[jid] == talos_sim.qpos[i] and model.jnt_dofadr[jid] == talos_sim.dof[i]
        joint = pinocchio.joints[pinocchio.getJointId(name)]
        lower, upper = pinocchio.lowerPositionLimit[joint.idx_q], pinocchio.upperPositionLimit[joint.idx_q]
        assert model.jnt_limited[jid] and np.allclose(model.jnt_range[jid], [lower, upper])
        effort = pinocchio.effortLimit[joint.idx_v]
        assert model.jnt_actfrclimited[jid] and np.allclose(model.jnt_actfrcrange[jid], [-effort, effort])
    # a free joint for the floating base, the 28 actuated joints, nothing else (locked ones fixed)
    assert model.njnt == 1 + talos_robot.nj and model.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    assert model.nq == talos_robot.nq and model.nv == talos_robot.nv
    for locked in ("gripper_left_joint", "head_1_joint"):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, locked) == -1


def test_total_mass_matches(talos_sim, talos_robot):
    assert abs(talos_sim.model.body_subtreemass[0] - talos_robot.mass) < 0.01 * talos_robot.mass


def test_frames_match_at_the_initial_configuration(talos_sim, talos_preset, talos_robot):
    """Every URDF link and every effector frame, within 1 mm (and 1e-6 in rotation)."""
    q = initial_configuration(talos_robot, talos_preset)
    data = mujoco.MjData(talos_sim.model)
    data.qpos[:] = talos_sim.qpos_of(q)
    mujoco.mj_kinematics(talos_sim.model, data)
    pdata = talos_robot.model.createData()
    pin.framesForwardKinematics(talos_robot.model, pdata, q)
    checked = 0
    for fid, frame in enumerate(talos_robot.model.frames):
        body = mujoco.mj_name2id(talos_sim.model, mujoco.mjtObj.mjOBJ_BODY, frame.name)
        if frame.type != pin.FrameType.BODY or body < 0:
            continue
        assert np.linalg.norm(data.xpos[body] - pdata.oMf[fid].translation) < 1e-3, frame.name
        assert np.allclose(data.xmat[body].reshape(3, 3), pdata.oMf[fid].rotation, atol=1e-6), frame.name
        checked += 1
    assert checked > 50
    for effector in talos_preset.effectors:
        site = talos_sim.effectors[effector.name].site
        expected = pdata.oMf[talos_robot.frame_id(effector.frame)]
        assert np.linalg.norm(data.site_xpos[site] - expected.translation) < 1e-3, effector.name
        assert np.allclose(data.site_xmat[site].reshape(3, 3), expected.rotation, atol=1e-6), effector.name


def test_collision_only_at_the_effectors_and_the_world(talos_sim, talos_preset):
    model = talos_sim.model
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)}
    assert names == {e.name for e in talos_preset.effectors} | {"ground", "prop/wall"}
    sole = model.geom(talos_sim.effectors["left_foot"].geom)
    assert sole.type == mujoco.mjtGeom.mjGEOM_BOX
    # the Talos sole (ankle collision mesh): 0.21 x 0.13 m, its bottom face on the sole frame
    assert np.allclose(2 * sole.size[:2], [0.213, 0.134], atol=0.005)
    assert np.isclose(sole.pos[2] - sole.size[2], 0.0)
    hand = model.geom(talos_sim.effectors["left_hand"].geom)
    assert hand.type == mujoco.mjtGeom.mjGEOM_SPHERE and np.allclose(hand.pos, 0.0) and hand.size[0] <= 0.005
    wall = model.geom("prop/wall")
    assert np.allclose(wall.size, [0.05, 0.8, 1.0]) and np.allclose(wall.pos, [0.5, 0.3, 1.0])
    assert wall.friction[0] == 0.9 and sole.friction[0] == talos_preset.effector("left_foot").friction
    assert model.body_subtreemass[talos_sim.effectors["left_foot"].body] == 0.0  # collision only


def test_a_fixed_base_robot_stays_welded_to_the_world():
    preset = parse_preset(
        'name = "ur5"\n[model]\nurdf = "package://example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"\n'
        'base = "fixed"\n[effectors.tool]\nframe = "tool0"\ncontact = "point"\n'
    )
    robot = preset.robot()
    sim = build_model(preset, robot)
    assert sim.base_qpos is None and sim.model.nq == robot.nq == 6
    assert all(sim.model.jnt_type == mujoco.mjtJoint.mjJNT_HINGE)
    q = pin.randomConfiguration(robot.model)
    data = mujoco.MjData(sim.model)
    data.qpos[:] = sim.qpos_of(q)
    mujoco.mj_kinematics(sim.model, data)
    pdata = robot.model.createData()
    pin.framesForwardKinematics(robot.model, pdata, q)
    tool = pdata.oMf[robot.frame_id("tool0")].translation
    assert np.linalg.norm(data.site_xpos[sim.effectors["tool"].site] - tool) < 1e-3


def test_a_second_preset_compiles_with_its_feet():
    """G1: sole frames are extra frames on the ankle links; its soles are four small spheres."""
    preset = load_preset("g1")
    sim = build_model(preset)
    sole = sim.model.geom(sim.effectors["left_foot"].geom)
    assert np.allclose(2 * sole.size[:2], [0.18, 0.07], atol=0.01)
