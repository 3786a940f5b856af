"""The preset report: the model summary, and warnings for data that loads but is wrong."""

from __future__ import annotations

import pytest

from seiko.preset import PresetError, available_presets, load_preset, parse_preset
from seiko.preset_check import check_preset

# Solo12 as a new user first writes it: the URDF's limits as they are.
BARE_SOLO12 = """
name = "solo12"
[model]
urdf = "package://example-robot-data/robots/solo_description/robots/solo12.urdf"
srdf = "package://example-robot-data/robots/solo_description/srdf/solo.srdf"
posture = "standing"
[effector_defaults]
contact = "point"
enabled = true
normal = [0.0, 0.0, 1.0]
normal_force = [1.0, 25.0]
weight_orientation = 0.0
[effectors.lf_foot]
frame = "FL_FOOT"
[effectors.rf_foot]
frame = "FR_FOOT"
[effectors.lh_foot]
frame = "HL_FOOT"
[effectors.rh_foot]
frame = "HR_FOOT"
"""

# ANYmal B's URDF gives every joint ±3π, kept as it is (we have no better data): the one warning
# a shipped preset has, and a true one — its runs have no effective position limits.
KNOWN_WARNINGS = {"anymal": ["revolute position limits beyond a full turn (no effective range) on 12 joint(s)"]}


@pytest.mark.parametrize("name", available_presets())
def test_every_shipped_preset_stands_in_equilibrium_with_no_unexplained_warning(name):
    report = check_preset(load_preset(name))
    assert any("static equilibrium found" in line for line in report.summary), report.lines()
    expected = KNOWN_WARNINGS.get(name, [])
    assert len(report.warnings) == len(expected), report.warnings
    for warning, start in zip(report.warnings, expected):
        assert warning.startswith(start)


def test_the_summary_lists_joints_with_enforced_limits_locked_joints_and_effectors():
    lines = check_preset(load_preset("solo12")).lines()
    text = "\n".join(lines)
    assert "floating; nq 19, nv 18, 12 actuated joints; mass 2.50 kg" in text
    knee = next(line for line in lines if line.strip().startswith("FL_KFE"))
    assert knee.split()[1:] == ["*", "[", "-3.350,", "3.350]", "rad", "24.000", "rad/s", "2.160", "Nm"]
    assert "lf_foot: frame FL_FOOT on joint FL_KFE, point (normal [0, 0, 1]), mu 0.6 x 0.9" in text
    assert "normal forces lf_foot 6.1 N, rf_foot 6.1 N, lh_foot 6.1 N, rh_foot 6.1 N" in text
    assert lines[-1] == "no warnings"
    tiago = "\n".join(check_preset(load_preset("tiago")).lines())
    assert "locked    wheel_left_joint (at 0.000), wheel_right_joint (at 0.000), head_1_joint" in tiago
    assert "torso_lift_joint   [   0.052,    0.298] m" in tiago  # a prismatic joint, in metres


def test_placeholder_limits_are_warned_about_per_kind():
    warnings = check_preset(parse_preset(BARE_SOLO12)).warnings
    assert len(warnings) == 3, warnings
    position, velocity, torque = warnings
    assert position.startswith("revolute position limits beyond a full turn (no effective range) on 12 joint(s): "
                               "FL_HAA [-10, 10]")
    assert velocity.startswith("placeholder velocity limits on 12 joint(s): FL_HAA 1000 rad/s")
    assert torque.startswith("placeholder torque limits on 12 joint(s): FL_HAA 1000 Nm")
    assert all(w.endswith("give the robot's real ones in [limits.joints]") for w in warnings)


def test_overriding_the_placeholders_silences_their_warnings():
    text = BARE_SOLO12 + '[limits.joints."*"]\nposition = [-3.0, 3.0]\nvelocity = 80.0\ntorque = 2.7\n'
    assert check_preset(parse_preset(text)).warnings == []


def test_an_effector_frame_far_from_the_robot_is_warned_about():
    """A tool frame 1.3 m below the base, where 0.13 m was meant: it is 1.1 m below the feet."""
    text = BARE_SOLO12.replace('[effectors.lf_foot]\nframe = "FL_FOOT"', '[effectors.lf_foot]\nframe = "FL_FOOT"\n'
                               '[effectors.tool]\nframe = "tool"\nenabled = false')
    text = text.replace('posture = "standing"\n', 'posture = "standing"\n[[model.frames]]\nname = "tool"\n'
                        'parent = "base_link"\ntranslation = [0.0, 0.0, -1.3]\n')
    warnings = check_preset(parse_preset(text)).warnings
    far = [w for w in warnings if w.startswith("effector tool")]
    assert len(far) == 1 and "is 1.10 m" in far[0] and "from the robot's collision geometry" in far[0], warnings


def test_a_standing_without_equilibrium_is_warned_about_and_why():
    """Four feet each pushing at least 10 N cannot hold a 24.5 N robot."""
    warnings = check_preset(parse_preset(BARE_SOLO12.replace("[1.0, 25.0]", "[10.0, 25.0]"))).warnings
    assert any(w.startswith("the default contacts' minimum normal forces add up to 40.0 N, more than the robot's weight (24.5 N)")
               for w in warnings), warnings
    assert any(w.startswith("no static equilibrium in the default posture on lf_foot, rf_foot, lh_foot, rh_foot")
               for w in warnings), warnings


def test_a_default_posture_outside_the_limits_is_warned_about():
    text = BARE_SOLO12 + '[limits.joints."*_KFE"]\nposition = [-1.0, 1.0]\n'
    warnings = check_preset(parse_preset(text)).warnings
    assert any(w.startswith("the default posture is outside the enforced limits (clamped at start): FL_KFE -1.600 not in "
                            "[-1.000, 1.000]") for w in warnings), warnings


def test_a_wrench_bound_below_what_a_foot_carries_in_single_support_is_warned_about():
    text = BARE_SOLO12 + "[external_wrench]\nmax_force = 40.0\n"  # Solo12 weighs 25 N
    warnings = check_preset(parse_preset(text)).warnings
    assert any(w.startswith("external_wrench.max_force (40 N) is below twice the robot's weight (25 N)") for w in warnings), warnings
    assert not any("max_force" in w for w in check_preset(parse_preset(BARE_SOLO12)).warnings)


def test_continuous_joints_locked_automatically_are_warned_about():
    text = ('name = "tiago"\n[model]\nurdf = "package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf"\n'
            'base = "fixed"\n[effectors.hand]\nframe = "arm_tool_link"\ncontact = "point"\n')
    report = check_preset(parse_preset(text))
    assert [w for w in report.warnings if "continuous" in w] == [
        f"joint {name} is continuous (no position range): locked at 0.000 rad; give it a position range in "
        f"[limits.joints.{name}] to actuate it" for name in ("wheel_right_joint", "wheel_left_joint")
    ]


def test_a_preset_whose_robot_cannot_be_built_raises_rather_than_warns():
    with pytest.raises(PresetError, match="effectors.lf_foot.frame: unknown frame 'FL_FOT'"):
        check_preset(parse_preset(BARE_SOLO12.replace('"FL_FOOT"', '"FL_FOT"')))


def test_point_feet_without_a_normal_take_their_tilted_frame_z_and_that_is_warned_about():
    """Solo12's foot frames are its lower legs' (46 deg from vertical standing): without
    ``normal = [0, 0, 1]`` the feet would stand on four slopes."""
    report = check_preset(parse_preset(BARE_SOLO12.replace("normal = [0.0, 0.0, 1.0]\n", "")))
    tilted = [w for w in report.warnings if "deg from vertical" in w]
    assert tilted == [
        f"effector {foot}: a contact at start, its frame's z (the point normal) is 46 deg from vertical: not flat "
        "ground; give it normal = [0, 0, 1]" for foot in ("lf_foot", "rf_foot", "lh_foot", "rh_foot")
    ]
