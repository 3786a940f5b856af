"""Loading robot models from example-robot-data and user URDFs."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from seiko.preset import available_presets, load_preset
from seiko.robot import (
    FrameSpec,
    JointLimitOverride,
    LimitSpec,
    ModelError,
    Robot,
    example_robot_data_share,
    resolve_uri,
)

PANDA = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"


def test_shipped_presets_load_real_models():
    assert {"talos", "g1", "anymal"} <= set(available_presets())
    sizes = {}
    for name in ("talos", "g1", "anymal"):
        robot = load_preset(name).robot()
        sizes[name] = (robot.nq, robot.nv, robot.nj)
        assert robot.floating_base and robot.nq == robot.nj + 7 and robot.nv == robot.nj + 6
        assert robot.mass > 20.0
    # Talos without head and grippers; G1 29 DoF; ANYmal 12.
    assert sizes == {"talos": (35, 34, 28), "g1": (36, 35, 29), "anymal": (19, 18, 12)}


def test_misspelled_frame_raises_with_a_suggestion(talos_robot):
    with pytest.raises(KeyError, match="left_sole_link"):
        talos_robot.frame_id("left_sole_lnik")


def test_locked_joints_keep_the_posture_of_the_others(talos_robot):
    full = Robot(
        "package://example-robot-data/robots/talos_data/robots/talos_reduced.urdf",
        srdf="package://example-robot-data/robots/talos_data/srdf/talos.srdf",
        posture="half_sitting",
    )
    assert full.nj == talos_robot.nj + 4
    for name in talos_robot.joint_names:
        value = talos_robot.q_default[talos_robot.nq_base + talos_robot.joint_index(name)]
        assert value == full.q_default[full.nq_base + full.joint_index(name)]


def test_fixed_base_from_a_file_path_with_an_extra_frame():
    path = resolve_uri(PANDA)
    assert path.is_file() and example_robot_data_share() in path.parents
    robot = Robot(str(path), floating_base=False, frames=(FrameSpec("tool", "panda_hand", (0.0, 0.0, 0.1)),))
    assert (robot.nq, robot.nv, robot.nv_base) == (robot.nj, robot.nj, 0)
    hand, tool = robot.frame_id("panda_hand"), robot.frame_id("tool")
    import pinocchio as pin

    pin.framesForwardKinematics(robot.model, robot.data, robot.q_default)
    offset = robot.data.oMf[hand].actInv(robot.data.oMf[tool]).translation
    assert np.allclose(offset, [0.0, 0.0, 0.1])


def test_limits_apply_margins_and_factors():
    fingers = {"panda_finger_joint1": 0.0, "panda_finger_joint2": 0.0}
    spec = LimitSpec(0.1, {"panda_joint4": 0.5, **fingers}, velocity_factor=0.2, torque_factor=0.5)
    robot = Robot(PANDA, floating_base=False, limit_spec=spec)
    raw = Robot(PANDA, floating_base=False)
    i = robot.joint_index("panda_joint4")
    assert np.isclose(robot.limits.position_lower[i], raw.limits.position_lower[i] + 0.05)
    assert np.isclose(robot.limits.position_upper[0], raw.limits.position_upper[0] - 0.1)
    assert np.allclose(robot.limits.velocity, 0.2 * raw.limits.velocity)
    assert np.allclose(robot.limits.torque, 0.5 * raw.limits.torque)


def test_a_margin_larger_than_the_range_is_an_error():
    with pytest.raises(ValueError, match="panda_finger_joint1"):
        Robot(PANDA, floating_base=False, limit_spec=LimitSpec(position_margin=0.1))


def test_unknown_package_and_joint_names_raise():
    with pytest.raises(FileNotFoundError):
        resolve_uri("package://no_such_package/robot.urdf")
    with pytest.raises(KeyError, match="unknown joint"):
        Robot(PANDA, floating_base=False, limit_spec=LimitSpec(position_margin_factors={"panda_joint9": 1.0}))


TIAGO = "package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf"
SOLO12 = "package://example-robot-data/robots/solo_description/robots/solo12.urdf"


def test_continuous_joints_are_locked_at_their_posture_angle_with_a_warning(caplog):
    """Tiago's wheels are continuous (nq = 2): they cannot be SEIKO joints, so they are locked."""
    robot = Robot(TIAGO, floating_base=False, posture={"wheel_left_joint": 0.5})
    assert robot.auto_locked == ("wheel_right_joint", "wheel_left_joint")
    assert "wheel_left_joint" not in robot.joint_names and robot.nj == 10 and robot.nq == robot.nv == 10
    assert robot.locked_positions == pytest.approx({"wheel_right_joint": 0.0, "wheel_left_joint": 0.5})
    warned = [r.getMessage() for r in caplog.records if r.levelname == "WARNING"]
    assert any("'wheel_left_joint' is continuous" in m and "locked at 0.500 rad" in m for m in warned), warned


def test_a_continuous_joint_given_a_position_range_is_an_actuated_revolute_joint():
    spec = LimitSpec(position_margin=0.1, joints={"wheel_left_joint": JointLimitOverride(position=(-3.0, 3.0))})
    robot = Robot(TIAGO, floating_base=False, limit_spec=spec, posture={"wheel_left_joint": 0.5})
    assert robot.auto_locked == ("wheel_right_joint",) and "wheel_left_joint" in robot.joint_names
    i = robot.joint_index("wheel_left_joint")
    assert (robot.limits.position_lower[i], robot.limits.position_upper[i]) == pytest.approx((-2.9, 2.9))
    assert robot.q_default[i] == 0.5 and robot.nq == robot.nv == 11
    assert robot.limits.torque[i] == 6.0  # the URDF's effort is kept


def test_limit_overrides_replace_the_urdf_limits_and_margins_and_factors_apply_to_them():
    """Solo12's URDF says ±10 rad, 1000 rad/s, 1000 Nm on every joint: patterns set real ones,
    in order (a later entry wins for the fields it gives)."""
    spec = LimitSpec(
        position_margin=0.05, velocity_factor=0.5, torque_factor=0.8,
        joints={"*": JointLimitOverride((-1.2, 1.2), 80.0, 2.7), "*_KFE": JointLimitOverride(position=(-3.4, 3.4))},
    )
    robot = Robot(SOLO12, limit_spec=spec)
    knee, hip = robot.joint_index("FL_KFE"), robot.joint_index("FL_HAA")
    assert set(robot.overridden) == set(robot.joint_names)
    assert robot.limits.position_upper[knee] == pytest.approx(3.35) and robot.limits.position_upper[hip] == pytest.approx(1.15)
    assert np.allclose(robot.limits.velocity, 40.0) and np.allclose(robot.limits.torque, 2.16)
    # The model itself carries the real limits: adapters clamp to them, MuJoCo's joints have them.
    joint = robot.model.joints[robot.model.getJointId("FL_KFE")]
    assert robot.model.effortLimit[joint.idx_v] == 2.7 and robot.model.upperPositionLimit[joint.idx_q] == 3.4


def test_an_override_that_matches_no_joint_is_an_error():
    with pytest.raises(KeyError, match="unknown joint 'FL_KNEE'.*limit overrides"):
        Robot(SOLO12, limit_spec=LimitSpec(joints={"FL_KNEE": JointLimitOverride(torque=2.7)}))


@pytest.mark.parametrize(
    "xml, message",
    [
        ('<robot name="r"><link name="a"/><link name="b"/><joint name="j" type="revolute">'
         '<parent link="a"/><child link="b"/></joint></robot>', "j.*does not specify limits"),
        ('<robot name="r"><link name="a"></robot>', "not an XML document: mismatched tag: line 1"),
    ],
)
def test_a_broken_urdf_is_one_model_error_that_says_why(xml, message, tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text(xml)
    with pytest.raises(ModelError, match=message) as raised:
        Robot(str(path), floating_base=False)
    assert str(path) in str(raised.value) and "\n" not in str(raised.value)


def test_package_uris_resolve_in_the_callers_folders_first_and_relative_meshes_next_to_the_urdf(tmp_path):
    """A user's own robot package, outside example-robot-data, with a mesh path relative to its URDF."""
    share = example_robot_data_share() / "example-robot-data" / "robots" / "finger_edu_description"
    package = tmp_path / "packages" / "my_finger"
    (package / "meshes").mkdir(parents=True)
    shutil.copy(share / "meshes" / "upper_link.stl", package / "meshes")
    urdf = (share / "robots" / "finger_edu.urdf").read_text()
    urdf = urdf.replace("package://example-robot-data/robots/finger_edu_description/meshes/upper_link.stl", "meshes/upper_link.stl")
    (package / "finger.urdf").write_text(urdf)
    with pytest.raises(FileNotFoundError):
        resolve_uri("package://my_finger/finger.urdf")
    robot = Robot("package://my_finger/finger.urdf", floating_base=False, package_dirs=(tmp_path / "packages",), with_visuals=True)
    assert robot.urdf_path == package / "finger.urdf" and robot.nj == 3
    meshes = {Path(g.meshPath) for g in robot.visual_model.geometryObjects}
    assert package / "meshes" / "upper_link.stl" in meshes
