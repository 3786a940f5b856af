"""Preset files: strict parsing with errors that name the field."""

from __future__ import annotations

import shutil

import numpy as np
import pytest

from seiko.preset import PresetError, load_preset, parse_preset
from seiko.robot import JointLimitOverride, example_robot_data_share

MINIMAL = """
name = "arm"
[model]
urdf = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"
base = "fixed"
[effectors.hand]
frame = "panda_hand"
contact = "point"
"""


def test_a_minimal_user_preset_builds_its_robot(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(MINIMAL)
    preset = load_preset(path)
    assert preset.effector_names == ["hand"] and not preset.floating_base
    assert preset.robot().nj == 9


@pytest.mark.parametrize(
    "text, message",
    [
        ("mystery = 1\n" + MINIMAL, "unknown field mystery"),
        (MINIMAL.replace('contact = "point"', 'contact = "point"\nfrction = 0.5'), "effectors.hand.frction"),
        (MINIMAL.replace('contact = "point"', 'contact = "line"'), "effectors.hand.contact"),
        (MINIMAL.replace('base = "fixed"', 'base = "wheeled"'), "model.base"),
        (MINIMAL.replace('name = "arm"\n', ""), "name"),
        (MINIMAL + "\n[limits]\ntorque_factr = 0.5\n", "limits.torque_factr"),
    ],
)
def test_malformed_presets_name_the_field(text, message):
    with pytest.raises(PresetError, match=message):
        parse_preset(text)


def test_misspelled_effector_frame_raises_when_the_robot_is_built():
    preset = parse_preset(MINIMAL.replace('"panda_hand"', '"panda_hnad"'))
    with pytest.raises(PresetError, match="effectors.hand.frame.*panda_hand"):
        preset.robot()


def test_unknown_preset_name_lists_the_available_ones():
    with pytest.raises(KeyError, match="talos"):
        load_preset("talso")


def test_talos_preset_carries_the_reference_parameters(talos_preset):
    foot = talos_preset.effector("left_foot")
    hand = talos_preset.effector("left_hand")
    assert foot.contact == "plane" and hand.contact == "point"
    assert foot.cop_half_size == (0.04, 0.03) and foot.normal_force == (100.0, 1000.0)
    assert foot.force_rate == 60.0 and hand.force_rate == 10.0 and foot.friction == 0.6
    assert talos_preset.limits.torque_factor == 0.65 and talos_preset.limits.velocity_factor == 0.2
    assert talos_preset.weights.torque_per_joint["arm_left_1_joint"] == 0.005


SOLO12 = """
name = "quadruped"
[model]
urdf = "package://example-robot-data/robots/solo_description/robots/solo12.urdf"
[limits]
torque_factor = 0.5
[limits.joints."*_KFE"]
position = [-3.4, 3.4]
velocity = 80
torque = 2.7
[effectors.lf_foot]
frame = "FL_FOOT"
contact = "point"
"""


def test_per_joint_limit_overrides_are_parsed_and_reach_the_model():
    preset = parse_preset(SOLO12)
    assert preset.limits.joints["*_KFE"] == JointLimitOverride((-3.4, 3.4), 80.0, 2.7)
    robot = preset.robot()
    knee, hip = robot.joint_index("HR_KFE"), robot.joint_index("HR_HAA")
    assert robot.limits.torque[knee] == pytest.approx(1.35) and robot.limits.torque[hip] == pytest.approx(500.0)
    assert robot.limits.position_lower[knee] == -3.4 and robot.limits.velocity[knee] == 80.0


@pytest.mark.parametrize(
    "change, message",
    [
        (("position = [-3.4, 3.4]", "position = [-3.4]"), r"limits.joints.\*_KFE.position must be \[lower, upper\]"),
        (("position = [-3.4, 3.4]", "position = [3.4, -3.4]"), "with lower < upper"),
        (("velocity = 80", "velocity = -80"), r"limits.joints.\*_KFE.velocity must be a positive number"),
        (("torque = 2.7", 'torque = "2.7"'), r"limits.joints.\*_KFE.torque must be a positive number"),
        (("torque = 2.7", "effort = 2.7"), r"unknown field limits.joints.\*_KFE.effort"),
        (('[limits.joints."*_KFE"]', '[limits.joints]\n"*_KFE" = 2.7\n[limits.joints."*_HAA"]'), r"limits.joints.\*_KFE must be a table"),
    ],
)
def test_malformed_limit_overrides_name_the_field(change, message):
    old, new = change
    assert old in SOLO12
    with pytest.raises(PresetError, match=message):
        parse_preset(SOLO12.replace(old, new, 1))


def test_an_override_for_no_joint_fails_when_the_robot_is_built_and_names_the_file(tmp_path):
    path = tmp_path / "quadruped.toml"
    path.write_text(SOLO12.replace('"*_KFE"', '"*_KNEE"'))
    with pytest.raises(PresetError, match=rf"{path}: model: unknown joint '\*_KNEE'"):
        load_preset(path).robot()


def test_paths_resolve_against_the_preset_file_wherever_it_is_loaded_from(tmp_path, monkeypatch):
    """The URDF next to the preset (a relative path), a package folder relative to it too."""
    share = example_robot_data_share() / "example-robot-data" / "robots" / "solo_description"
    (tmp_path / "robots" / "my_solo").mkdir(parents=True)
    shutil.copy(share / "robots" / "solo12.urdf", tmp_path / "robots" / "my_solo" / "solo.urdf")
    shutil.copy(share / "srdf" / "solo.srdf", tmp_path / "robots" / "solo.srdf")
    (tmp_path / "presets").mkdir()
    text = SOLO12.replace("package://example-robot-data/robots/solo_description/robots/solo12.urdf", "package://my_solo/solo.urdf")
    text = text.replace("[model]\n", '[model]\npackage_dirs = ["../robots"]\nsrdf = "../robots/solo.srdf"\nposture = "standing"\n')
    (tmp_path / "presets" / "quadruped.toml").write_text(text)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    preset = load_preset("../presets/quadruped.toml")
    assert preset.package_dirs == ((tmp_path / "robots").resolve(),)
    assert preset.srdf == str((tmp_path / "robots" / "solo.srdf").resolve())
    robot = preset.robot()
    assert robot.urdf_path == (tmp_path / "robots" / "my_solo" / "solo.urdf").resolve()
    assert robot.q_default[robot.nq_base + robot.joint_index("FL_KFE")] == -1.6  # the SRDF's standing


def test_a_missing_file_or_package_in_a_preset_is_a_preset_error(tmp_path):
    path = tmp_path / "arm.toml"
    path.write_text(MINIMAL.replace("package://example-robot-data/robots/panda_description/urdf/panda.urdf", "panda.urdf"))
    with pytest.raises(PresetError, match=rf"{path}: no such file: {tmp_path / 'panda.urdf'}"):
        load_preset(path)
    path.write_text(MINIMAL.replace("example-robot-data/robots/panda_description", "my_panda"))
    with pytest.raises(PresetError, match=r"model: cannot resolve 'package://my_panda/urdf/panda.urdf'"):
        load_preset(path).robot()


def test_solo12_and_tiago_carry_their_real_limits():
    solo = load_preset("solo12").robot()
    assert np.allclose(solo.model.effortLimit[6:], 2.7) and np.allclose(solo.model.velocityLimit[6:], 80.0)
    assert np.allclose(solo.limits.torque, 0.8 * 2.7) and np.allclose(solo.limits.velocity, 24.0)
    assert solo.limits.position_upper[solo.joint_index("FR_HFE")] == pytest.approx(1.65)
    tiago = load_preset("tiago").robot()
    assert not tiago.floating_base and tiago.auto_locked == () and "wheel_left_joint" in tiago.locked_positions
    assert tiago.joint_names[:2] == ["torso_lift_joint", "arm_1_joint"] and tiago.nj == 8
