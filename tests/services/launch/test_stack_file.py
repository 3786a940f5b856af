"""Stack files: the shipped ones parse, paths are relative to the file, every mistake is one
clean line (``seiko up`` answers it with exit code 2)."""

from __future__ import annotations

from pathlib import Path

import pytest

from seiko.services import cli
from seiko.services.launch.stack_file import (
    CanAdapterSection,
    MonitorSection,
    SimAdapterSection,
    StackFileError,
    available_stacks,
    load_stack,
    parse_stack,
)

REPO = Path(__file__).resolve().parents[3]
MINIMAL = """
[robot]
preset = "talos"
[adapter]
kind = "sim"
backend = "kinematic"
[operator]
input = "none"
"""


def test_every_shipped_stack_parses_and_the_demo_names_its_backend():
    assert {"demo", "talos_keyboard"} <= set(available_stacks())
    for name in available_stacks():
        load_stack(name)
    demo = load_stack("demo")
    assert demo.adapter == SimAdapterSection("mujoco", 500.0)
    assert demo.operator.input == "scenario" and demo.operator.scenario_path.name == "talos_reach_contact_lift.toml"
    assert demo.monitor == MonitorSection() and not demo.monitor.enabled
    # No hidden default: the sim backend is required in a stack file.
    with pytest.raises(StackFileError, match=r"adapter\.backend: missing"):
        parse_stack(MINIMAL.replace('backend = "kinematic"\n', ""), Path("x.toml"))


def test_the_defaults():
    stack = parse_stack(MINIMAL, Path("x.toml"))
    assert (stack.robot.id, stack.robot.rate, stack.port) == ("robot", 500.0, None)
    assert stack.adapter.rate is None  # seiko adapter's own
    assert (stack.operator.name, stack.operator.rate, stack.operator.scenario) == ("operator", 100.0, None)


def test_paths_are_relative_to_the_stack_file(tmp_path):
    (tmp_path / "scripts").mkdir()
    (tmp_path / "scripts" / "short.toml").write_text('robot = "talos"\nduration = 1.0\n')
    stack_file = tmp_path / "stack.toml"
    stack_file.write_text(MINIMAL.replace('"none"', '"scenario:scripts/short.toml"') + '[monitor]\nsave = "out/run.rrd"\n')
    stack = load_stack(stack_file)
    assert stack.operator.scenario_path == tmp_path / "scripts" / "short.toml"
    assert stack.operator.scenario.duration == 1.0
    assert stack.monitor.save == tmp_path / "out" / "run.rrd" and stack.monitor.enabled


def test_the_can_emulator_stack_reaches_the_joint_map_beside_it():
    stack = load_stack(REPO / "deploy" / "stacks" / "go2_can_emulator.toml")
    assert isinstance(stack.adapter, CanAdapterSection)
    assert stack.adapter.emulator and stack.adapter.interface == "zenoh"
    assert stack.adapter.map.resolve() == REPO / "deploy" / "can" / "quadruped_go2_mit.toml"
    assert stack.operator.scenario.robot == "go2"


BAD = {
    "unknown table": ("[robots]\n" + MINIMAL, "robots: unknown table (allowed: robot, network, adapter, operator, monitor)"),
    "typo'd key": (MINIMAL.replace("backend", "backnd"), "adapter.backnd: unknown key"),
    "bad backend": (MINIMAL.replace('"kinematic"', '"physx"'), "adapter.backend: expected one of mujoco, kinematic, got 'physx'"),
    "missing table": (MINIMAL.replace("[operator]\ninput = \"none\"\n", ""), "operator: missing table"),
    "not a table": ('robot = "talos"\n', "robot: expected a table [robot], got 'talos'"),
    "bad port": (MINIMAL + "[network]\nport = 99999\n", 'network.port: expected a port (1-65535) or "free", got 99999'),
    "bad rate": (MINIMAL.replace('preset = "talos"', 'preset = "talos"\nrate = -5'), "robot.rate: expected a positive number, got -5"),
    "unknown preset": (MINIMAL.replace('"talos"', '"tallos"'), "robot.preset: no shipped preset or preset file 'tallos'"),
    "bad input": (MINIMAL.replace('"none"', '"joystick"'), "operator.input: expected one of scenario:FILE, keyboard, gamepad, none, got 'joystick'"),
    "missing scenario": (MINIMAL.replace('"none"', '"scenario:nope.toml"'), "nope.toml: no such file or directory"),
    "unknown shipped scenario": (MINIMAL.replace('"none"', '"scenario:nope"'), "operator.input: no scenario file or shipped scenario 'nope'"),
    "another robot's scenario": (MINIMAL.replace('"none"', '"scenario:go2_step"'), "operator.input: the scenario is for 'go2', the robot is 'talos'"),
    "syntax": (MINIMAL + "[monitor\n", "stack.toml: "),
    "emulator off zenoh": (
        MINIMAL.replace('kind = "sim"\nbackend = "kinematic"', f'kind = "can"\nmap = "{REPO}/deploy/can/quadruped_go2_mit.toml"\n'
                        'emulator = true\ninterface = "socketcan"').replace('"talos"', '"go2"'),
        'adapter.interface: the emulator is reached over CAN-over-Zenoh',
    ),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_a_bad_stack_file_is_one_clean_line_and_exit_code_2(case, tmp_path, capsys):
    text, expected = BAD[case]
    path = tmp_path / "stack.toml"
    path.write_text(text)
    assert cli.main(["up", str(path)]) == 2
    out, err = capsys.readouterr()
    assert out == ""
    assert err.startswith(f"seiko up: {path}: ") and err.count("\n") == 1, err
    assert expected in err


def test_an_unknown_stack_name_lists_the_shipped_ones(capsys):
    assert cli.main(["up", "demoo"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("seiko up: demoo: no such stack file or shipped stack (shipped: demo, ") and err.count("\n") == 1


def test_a_keyboard_stack_needs_a_terminal(capsys):
    """Under pytest stdin is no terminal: refused before anything starts."""
    assert cli.main(["up", "talos_keyboard"]) == 2
    err = capsys.readouterr().err
    assert err.endswith("operator.input: keyboard needs a terminal (stdin and stdout)\n") and err.count("\n") == 1
