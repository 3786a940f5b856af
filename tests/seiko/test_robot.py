"""Loading robot models from example-robot-data and user URDFs."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.preset import available_presets, load_preset
from seiko.robot import FrameSpec, LimitSpec, Robot, example_robot_data_share, resolve_uri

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
