"""``seiko preset check`` and a robot of one's own, as a user runs them: real processes, real files."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from seiko.preset import available_presets
from seiko.robot import example_robot_data_share

ROBOTS = example_robot_data_share() / "example-robot-data" / "robots"


def seiko(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "seiko.services.cli", *args], capture_output=True, text=True, timeout=300, cwd=cwd
    )


def test_preset_check_passes_on_every_shipped_preset():
    for name in available_presets():
        done = seiko("preset", "check", name)
        assert done.returncode == 0, f"{name}: {done.stderr}"
        assert f"preset {name}" in done.stdout and "static equilibrium found" in done.stdout, done.stdout
        assert "Traceback" not in done.stderr


def test_a_robot_without_a_preset_runs_from_a_preset_written_in_another_folder(tmp_path):
    """The ODRI finger (example-robot-data finger_edu, no shipped preset) as a user brings it: its
    URDF in a package folder of their own, a preset and a scenario beside it, run from elsewhere."""
    package = tmp_path / "robots" / "my_finger" / "urdf"
    package.mkdir(parents=True)
    shutil.copy(ROBOTS / "finger_edu_description" / "robots" / "finger_edu.urdf", package / "finger.urdf")
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "finger.toml").write_text(
        'name = "finger"\n'
        "[model]\n"
        'urdf = "package://my_finger/urdf/finger.urdf"\n'
        'package_dirs = ["../robots"]\n'
        'base = "fixed"\n'
        "[model.posture]\n"
        "finger_upper_to_middle_joint = 0.6\n"
        "finger_middle_to_lower_joint = -1.2\n"
        "[effectors.tip]\n"
        'frame = "finger_tip_link"\n'
        'contact = "point"\n'
        "weight_orientation = 0.0\n"  # three joints: the fingertip's position only
    )
    (tmp_path / "scenarios").mkdir()
    scenario = tmp_path / "scenarios" / "reach.toml"
    scenario.write_text('robot = "../presets/finger.toml"\nduration = 3.0\n'
                        '[[events]]\nt = 0.5\neffector = "tip"\noffset = [0.0, 0.03, 0.03]\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    done = seiko("retarget", str(scenario), cwd=elsewhere)
    assert done.returncode == 0, done.stderr
    assert "on finger" in done.stdout and "infeasible: 0" in done.stdout
    error_mm = float(done.stdout.split("final target error  tip:")[1].split("mm")[0])
    assert error_mm < 10.0  # 4.2 cm asked for
    check = seiko("preset", "check", "../presets/finger.toml", cwd=elsewhere)
    assert check.returncode == 0, check.stderr
    assert f"model     {package / 'finger.urdf'}" in check.stdout
    warnings = [line for line in check.stdout.splitlines() if line.startswith("warning: ")]
    assert len(warnings) == 2, check.stdout
    assert warnings[0].startswith("warning: placeholder velocity limits on 3 joint(s): finger_base_to_upper_joint 1000 rad/s")
    assert warnings[1].startswith("warning: placeholder torque limits on 3 joint(s)")


def test_a_robot_with_continuous_joints_runs_them_locked_with_a_warning(tmp_path):
    """Tiago's wheels once were a traceback from ``seiko retarget``."""
    preset = tmp_path / "tiago.toml"
    preset.write_text('name = "tiago"\n[model]\n'
                      'urdf = "package://example-robot-data/robots/tiago_description/robots/tiago_no_hand.urdf"\n'
                      'base = "fixed"\n[model.posture]\narm_1_joint = 0.5\ntorso_lift_joint = 0.1\n'
                      '[effectors.hand]\nframe = "arm_tool_link"\ncontact = "point"\n')
    scenario = tmp_path / "reach.toml"
    scenario.write_text('robot = "tiago.toml"\nduration = 1.0\n[[events]]\nt = 0.1\neffector = "hand"\noffset = [0.0, 0.0, 0.05]\n')
    done = seiko("retarget", str(scenario))
    assert done.returncode == 0, done.stderr
    assert "joint 'wheel_left_joint' is continuous (no position range): locked at 0.000 rad" in done.stderr
    assert "Traceback" not in done.stderr


GOOD = ('name = "arm"\n[model]\nurdf = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"\n'
        'base = "fixed"\n[effectors.hand]\nframe = "panda_hand"\ncontact = "point"\n')
BROKEN_URDF = ('<robot name="r"><link name="a"/><link name="b"/>'
               '<joint name="j" type="revolute"><parent link="a"/><child link="b"/></joint></robot>')


@pytest.mark.parametrize(
    "change, message",
    [
        (('name = "arm"', 'name = "arm'), "arm.toml: Illegal character"),  # not TOML
        (('base = "fixed"', 'base = "fixed"\nlocked_joints = ["panda_joint9"]'), "model: unknown joint 'panda_joint9'"),
        (('"panda_hand"', '"panda_hnad"'), "effectors.hand.frame: unknown frame 'panda_hnad'"),
        (("package://example-robot-data/robots/panda_description/urdf/panda.urdf", "panda.urdf"), "no such file"),
        (("package://example-robot-data/robots/panda_description/urdf/panda.urdf", "broken.urdf"),
         "broken.urdf: The XML stream does not contain a valid URDF model. (Joint [j] is of type REVOLUTE but it does not specify limits)"),
        (('base = "fixed"', 'base = "fixed"\n[limits.joints.panda_joint9]\ntorque = 10.0\n[model.posture]'),
         "model: unknown joint 'panda_joint9'"),
    ],
)
def test_a_broken_preset_is_one_line_and_exit_2_from_check_and_retarget(tmp_path, change, message):
    old, new = change
    assert old in GOOD
    (tmp_path / "arm.toml").write_text(GOOD.replace(old, new, 1))
    (tmp_path / "broken.urdf").write_text(BROKEN_URDF)
    scenario = tmp_path / "still.toml"
    scenario.write_text('robot = "arm.toml"\nduration = 0.1\n')
    for done, command in ((seiko("preset", "check", str(tmp_path / "arm.toml")), "preset check"),
                          (seiko("retarget", str(scenario)), "retarget")):
        assert done.returncode == 2, done.stdout + done.stderr
        lines = done.stderr.strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"seiko {command}: "), done.stderr
        assert message in lines[0]


def test_a_robot_that_cannot_stand_is_a_warning_for_check_and_one_line_for_retarget(tmp_path):
    """Four point feet each asked at least the default 10 N cannot hold Solo12's 24.5 N."""
    preset = tmp_path / "solo12.toml"
    preset.write_text('name = "solo12"\n[model]\n'
                      'urdf = "package://example-robot-data/robots/solo_description/robots/solo12.urdf"\n'
                      'srdf = "package://example-robot-data/robots/solo_description/srdf/solo.srdf"\n'
                      'posture = "standing"\n[effector_defaults]\ncontact = "point"\nenabled = true\nnormal = [0.0, 0.0, 1.0]\n'
                      + "".join(f'[effectors.{name}]\nframe = "{frame}"\n' for name, frame in
                                (("lf_foot", "FL_FOOT"), ("rf_foot", "FR_FOOT"), ("lh_foot", "HL_FOOT"), ("rh_foot", "HR_FOOT"))))
    check = seiko("preset", "check", str(preset))
    assert check.returncode == 0 and "warning: no static equilibrium in the default posture" in check.stdout
    scenario = tmp_path / "stand.toml"
    scenario.write_text('robot = "solo12.toml"\nduration = 0.1\n')
    done = seiko("retarget", str(scenario))
    assert done.returncode == 2 and done.stderr.strip().splitlines() == [
        f"seiko retarget: {preset}: cannot start in the default posture: static inverse dynamics failed: infeasible"
    ]
