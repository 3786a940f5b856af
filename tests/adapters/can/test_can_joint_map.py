"""Joint-map loading and validation: every error names the joint and the field."""

from __future__ import annotations

import textwrap

import pytest
from can_testlib import DEPLOY

from seiko.adapters.can.joint_map import JointMapError, load_joint_map, loads_joint_map

HEAD = """
[channels.can0]
interface = "virtual"
"""

MIT_JOINT = """
[[joints]]
name = "j1"
channel = "can0"
protocol = "mit"
can_id = 1
actuator = "dm4310"
position_limits = [-1.0, 1.0]
velocity_limit = 10.0
torque_limit = 5.0
kp = 20.0
kd = 0.5
"""


def load(text: str):
    return loads_joint_map(textwrap.dedent(text), source="test.toml")


def errors_of(text: str) -> str:
    with pytest.raises(JointMapError) as info:
        load(text)
    return str(info.value)


def test_deploy_examples_load():
    quad = load_joint_map(DEPLOY / "quadruped_go2_mit.toml")
    assert len(quad.joints) == 12 and quad.robot == "go2"
    assert set(quad.channels) == {"can0", "can1", "can2", "can3"}
    calf = quad.joints[quad.names.index("FR_calf_joint")]
    assert calf.firmware == "damiao" and calf.ranges.t_max == 54.0 and calf.transmission.gear_ratio == 1.5
    assert calf.transmission.direction == -1
    hip = quad.joints[0]
    assert hip.firmware == "cubemars" and hip.master_id == 0 and hip.kp == 30.0  # kp from [defaults]
    leg = load_joint_map(DEPLOY / "odrive_leg.toml")
    assert [j.protocol for j in leg.joints] == ["odrive", "odrive"]
    assert leg.driver.rate_hz == 500.0


def test_minimal_map_defaults():
    jm = load(HEAD + MIT_JOINT)
    j = jm.joints[0]
    assert j.damping_kd == 0.5  # defaults to kd
    assert j.max_torque_rate == 100.0  # 20 * torque_limit
    assert j.transmission.gear_ratio == 1.0 and j.transmission.direction == 1
    assert jm.channels["can0"].channel == "can0"


def test_unknown_keys_are_rejected_everywhere():
    text = HEAD.replace('interface = "virtual"', 'interface = "virtual"\nbitrate = 1') + MIT_JOINT.replace(
        "kd = 0.5", "kd = 0.5\nstiffness = 3\nranges = { t_mx = 3 }"
    )
    text = "colour = 1\n" + text
    msg = errors_of(text)
    assert "top level: unknown key 'colour'" in msg
    assert "channel 'can0': unknown key 'bitrate'" in msg
    assert "joint 'j1': unknown key 'stiffness'" in msg
    assert "joint 'j1': field 'ranges': unknown key(s) t_mx" in msg


def test_all_errors_reported_at_once_with_joint_and_field():
    text = HEAD + MIT_JOINT.replace("kd = 0.5", "kd = 0.5\ndirection = 0").replace("kp = 20.0", "kp = -1.0")
    msg = errors_of(text)
    assert "test.toml: joint 'j1': field 'direction': must be +1 or -1, got 0" in msg
    assert "joint 'j1': field 'kp': must be >= 0" in msg
    assert len(msg.splitlines()) == 2


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("velocity_limit = 10.0\n", "", "field 'velocity_limit': required"),
        ("torque_limit = 5.0", "torque_limit = true", "field 'torque_limit': must be a number, got True"),
        ("can_id = 1", "can_id = 1.0", "field 'can_id': must be an integer"),
        ("can_id = 1", "can_id = 0x800", "field 'can_id': must be in 0x0..0x7ff"),
        ("can_id = 1", "can_id = 0", "field 'can_id': MIT motor ids are 1..0x7ff"),
        ("[-1.0, 1.0]", "[1.0, -1.0]", "field 'position_limits': lower must be < upper"),
        ("[-1.0, 1.0]", "[-1.0, 1.0, 2.0]", "field 'position_limits': must be [lower, upper]"),
        ('actuator = "dm4310"', 'actuator = "dm9999"', "field 'actuator': must be one of ak10_9"),
        ('channel = "can0"', 'channel = "can7"', "field 'channel': no [channels.can7] table"),
        ('protocol = "mit"', 'protocol = "canopen"', "field 'protocol': must be one of mit, odrive"),
        ("kd = 0.5", "kd = 0.5\noffset = nan", "field 'offset': must be finite"),
        ("kd = 0.5", "kd = 0.0", "field 'damping_kd': required (> 0) when kd is 0"),
        # dm4310: V ±30 rad/s, T ±10 Nm, P ±12.5 rad at the motor
        ("velocity_limit = 10.0", "velocity_limit = 31.0", "field 'velocity_limit': 31 rad/s at the motor exceeds"),
        ("kd = 0.5", "kd = 0.5\ngear_ratio = 4.0", "field 'velocity_limit': 40 rad/s at the motor exceeds"),
        ("torque_limit = 5.0", "torque_limit = 11.0", "field 'torque_limit': 11 Nm at the motor exceeds"),
        ("kd = 0.5", "kd = 6.0", "field 'kd': 6 Nm·s/rad at the motor exceeds the actuator's 5"),
        (
            "[-1.0, 1.0]",
            "[-1.0, 13.0]",
            "field 'position_limits': [-1.0, 13.0] rad is [-1, 13] rad at the motor, outside the actuator's ±12.5",
        ),
        (
            "kd = 0.5",
            "kd = 0.5\noffset = -12.0",
            "field 'position_limits': [-1.0, 1.0] rad is [11, 13] rad at the motor",
        ),
        ('actuator = "dm4310"', "ranges = { p_max = 12.5 }", "field 'ranges': needs v_max, t_max"),
        ('actuator = "dm4310"', "ranges = { p_max = 12.5, v_max = 30.0, t_max = 10.0 }", "field 'firmware': required"),
    ],
)
def test_field_errors(old, new, expected):
    assert old in MIT_JOINT
    msg = errors_of(HEAD + MIT_JOINT.replace(old, new))
    assert expected in msg
    assert "joint 'j1'" in msg or "joints[0]" in msg


def test_explicit_ranges_and_overrides():
    jm = load(HEAD + MIT_JOINT.replace("kd = 0.5", "kd = 0.5\nranges = { t_max = 7.0 }"))
    assert jm.joints[0].ranges.t_max == 7.0 and jm.joints[0].ranges.v_max == 30.0
    text = MIT_JOINT.replace(
        'actuator = "dm4310"', 'ranges = { p_max = 12.5, v_max = 30.0, t_max = 10.0 }\nfirmware = "damiao"'
    )
    assert load(HEAD + text).joints[0].firmware == "damiao"


def test_duplicate_names_and_command_ids():
    second = MIT_JOINT.replace('name = "j1"', 'name = "j2"')
    msg = errors_of(HEAD + MIT_JOINT + second)
    assert "joint 'j1': field 'name': duplicate" not in msg
    assert "id 0x001 is used by 'j1' (command), 'j2' (command)" in msg
    msg = errors_of(HEAD + MIT_JOINT + MIT_JOINT.replace("can_id = 1", "can_id = 2"))
    assert "joint 'j1': field 'name': duplicate (also joints[0])" in msg


def test_reply_id_sharing_rules():
    # Damiao replies carry only the low nibble of the id: ids 0x01 and 0x11 collide on one master id.
    clash = MIT_JOINT.replace('name = "j1"', 'name = "j2"').replace("can_id = 1", "can_id = 0x11")
    msg = errors_of(HEAD + MIT_JOINT + clash)
    assert "joints 'j1' and 'j2' reply with the same motor id key 0x1" in msg
    ok = MIT_JOINT.replace('name = "j1"', 'name = "j2"').replace("can_id = 1", "can_id = 2")
    assert len(load(HEAD + MIT_JOINT + ok).joints) == 2  # same master id 0, keys 1 and 2
    ak = ok.replace('actuator = "dm4310"', 'actuator = "ak80_9"')
    assert "replies of different firmwares cannot share an id" in errors_of(HEAD + MIT_JOINT + ak)
    # a reply id that is another motor's command id
    echo = ok.replace("can_id = 2", "can_id = 2\nmaster_id = 1")
    assert "id 0x001 is used by 'j1' (command), 'j2' (reply)" in errors_of(HEAD + MIT_JOINT + echo)


ODRIVE_JOINT = """
[[joints]]
name = "o1"
channel = "can0"
protocol = "odrive"
can_id = 0
gear_ratio = 9.0
position_limits = [-1.0, 1.0]
velocity_limit = 10.0
torque_limit = 20.0
kp = 20.0
kd = 1.0
"""


def test_odrive_rules():
    assert load(HEAD + ODRIVE_JOINT).joints[0].protocol == "odrive"
    assert "field 'kd': must be > 0 when kp > 0" in errors_of(
        HEAD + ODRIVE_JOINT.replace("kd = 1.0", "kd = 0.0\ndamping_kd = 1.0")
    )
    assert "field 'master_id': only for protocol 'mit'" in errors_of(
        HEAD + ODRIVE_JOINT.replace("kd = 1.0", "kd = 1.0\nmaster_id = 3")
    )
    assert "field 'can_id': ODrive node ids are 0..0x3f" in errors_of(
        HEAD + ODRIVE_JOINT.replace("can_id = 0", "can_id = 64")
    )
    # 40 rad/s * 9 / 2 pi = 57 turn/s > 32.767
    assert "field 'velocity_limit': exceeds Set_Input_Pos's vel_ff range" in errors_of(
        HEAD + ODRIVE_JOINT.replace("velocity_limit = 10.0", "velocity_limit = 40.0")
    )
    # node 0 owns ids 0x000..0x01f: an MIT motor with id 5 collides (reported once, not 32 times)
    msg = errors_of(HEAD + ODRIVE_JOINT + MIT_JOINT.replace("can_id = 1", "can_id = 5\nmaster_id = 0x30"))
    assert "'o1' (ODrive node), 'j1' (command)" in msg
    assert len(msg.splitlines()) == 1


def test_driver_section_and_structure_errors():
    msg = errors_of("[driver]\nrate_hz = 0\nreply_time = 1\n" + HEAD + MIT_JOINT)
    assert "driver: field 'rate_hz': must be > 0" in msg
    assert "driver: unknown key 'reply_time'" in msg
    msg = errors_of("[driver]\nrate_hz = 100.0\nreply_timeout = 0.01\n" + HEAD + MIT_JOINT)
    assert "field 'reply_timeout': must be at least two loop periods (0.02 s)" in msg
    assert "joints: must be a non-empty array" in errors_of(HEAD)
    assert "channels: must be a non-empty table" in errors_of(MIT_JOINT)


def test_toml_syntax_error_names_the_file(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[[joints]\nname = 1\n")
    with pytest.raises(JointMapError, match="bad.toml"):
        load_joint_map(bad)
    with pytest.raises(JointMapError, match="No such file"):
        load_joint_map(tmp_path / "missing.toml")


def test_with_buses_rewrites_every_channel():
    jm = load_joint_map(DEPLOY / "quadruped_go2_mit.toml").with_buses("zenoh", "x-", connect=["tcp/127.0.0.1:1"])
    assert {c.interface for c in jm.channels.values()} == {"zenoh"}
    assert jm.channels["can2"].channel == "x-can2"
    assert jm.channels["can2"].options == {"connect": ["tcp/127.0.0.1:1"]}
