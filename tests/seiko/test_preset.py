"""Preset files: strict parsing with errors that name the field."""

from __future__ import annotations

import pytest

from seiko.preset import PresetError, load_preset, parse_preset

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
