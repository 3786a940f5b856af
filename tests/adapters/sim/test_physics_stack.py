"""The shipped scenarios in MuJoCo, through the robot service and the sim adapter over Zenoh.

SEIKO keeps the robot up: the base stays within 5 cm of the height the reference asks for and
the contacts that should stay do not slip more than 1 cm — as measured by the physics, in the
adapter's balance summary. The same commands through ``seiko robot --plain-ik`` make it fall:
Talos reaching 1 m beyond its feasible workspace, Go2 lifting a foot.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from harness import Process

from seiko.scenario import load_scenario, scenario_path
from services.compare import format_comparison

pytestmark = pytest.mark.integration
SCENARIO = scenario_path("talos_reach_contact_lift")
GO2_STEP = scenario_path("go2_step")


def physics_run(stack, *robot_args: str, scenario: Path = SCENARIO) -> tuple[dict, dict]:
    """The scenario through the stack on the MuJoCo backend: (simulation summary, robot summary)."""
    preset = load_scenario(scenario).robot
    adapter = Process.seiko(
        ["adapter", "sim", "--preset", preset, "--backend", "mujoco", "--scenario", str(scenario), "--rate", "500",
         "--stop-on-fall", "1.0", "--connect", stack.endpoint, "--summary", str(stack.tmp / "adapter.json")],
        stack.tmp / "adapter.log",
    )
    stack.processes.append(adapter)
    robot = stack.robot(*robot_args, preset=preset)
    stack.wait_ready(stack.client("watcher"))
    operator = stack.operator(scenario, "scripted")
    duration = load_scenario(scenario).duration
    assert stack.wait_until(lambda: not operator.alive() or not adapter.alive(), timeout=duration + 30, period=0.2)
    for process in (operator, robot, adapter):
        process.stop()
    sim = json.loads((stack.tmp / "adapter.json").read_text())["sim"]
    return sim, json.loads((stack.tmp / "robot.json").read_text())


def test_seiko_keeps_talos_up_through_the_demo(stack):
    sim, robot = physics_run(stack)
    balance = sim["balance"]
    print(format_comparison({"SEIKO": balance}))
    assert robot["faults"] == 0 and robot["infeasible"] == 0
    assert balance["sim_time"] > 25.0  # the whole script ran
    assert not balance["fell"] and balance["base_height_error_max"] < 0.05
    assert balance["slip_max"]["left_foot"] < 0.01 and balance["slip_max"]["right_foot"] < 0.01
    assert not balance["slipped"]


def test_the_same_commands_through_plain_ik_make_it_fall(stack):
    """Plain IK leans the robot into the 1 m reach with nothing keeping its balance: it falls
    (and the adapter stops a second later, so this run is short)."""
    sim, _ = physics_run(stack, "--plain-ik")
    balance = sim["balance"]
    print(format_comparison({"plain IK": balance}))
    assert balance["fell"] and balance["base_height_error_max"] > 0.05


def test_seiko_keeps_go2_on_three_feet_through_a_step(stack):
    sim, robot = physics_run(stack, scenario=GO2_STEP)
    balance = sim["balance"]
    print(format_comparison({"SEIKO": balance}))
    assert robot["faults"] == 0 and robot["infeasible"] == 0
    assert balance["sim_time"] > load_scenario(GO2_STEP).duration  # the whole script ran
    assert not balance["fell"] and not balance["slipped"]


def test_the_same_step_through_plain_ik_tips_go2_over(stack):
    """Plain IK lifts the foot without moving the body over the other three: it tips over."""
    sim, _ = physics_run(stack, "--plain-ik", scenario=GO2_STEP)
    balance = sim["balance"]
    print(format_comparison({"plain IK": balance}))
    assert balance["fell"] and balance["base_height_error_max"] > 0.05
