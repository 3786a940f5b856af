"""The shipped scenarios in MuJoCo, through the robot service and the sim adapter over Zenoh.

SEIKO keeps the robot up: the base stays within 5 cm of the height the reference asks for and
the contacts that should stay do not slip more than 1 cm — as measured by the physics, in the
adapter's balance summary. The same commands through ``seiko robot --plain-ik`` make it fall:
Talos reaching 1 m beyond its feasible workspace, Go2 lifting a foot.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from seiko.scenario import load_scenario, scenario_path
from services.compare import format_comparison, run_physics

pytestmark = pytest.mark.integration
SCENARIO = scenario_path("talos_reach_contact_lift")
GO2_STEP = scenario_path("go2_step")


def physics_run(tmp_path: Path, *robot_args: str, scenario: Path = SCENARIO) -> tuple[dict, dict]:
    """The scenario through the stack on the MuJoCo backend, as ``seiko compare`` runs it:
    (simulation summary, robot service summary)."""
    script = load_scenario(scenario)
    run = run_physics(scenario, script.robot, script.duration, list(robot_args), tmp_path / "run")
    assert run is not None, "the run broke (its logs' tails are printed above)"
    return run.sim, run.robot


def test_seiko_keeps_talos_up_through_the_demo(tmp_path):
    sim, robot = physics_run(tmp_path)
    balance = sim["balance"]
    print(format_comparison({"SEIKO": balance}))
    assert robot["faults"] == 0 and robot["infeasible"] == 0
    assert balance["sim_time"] > 25.0  # the whole script ran
    assert not balance["fell"] and balance["base_height_error_max"] < 0.05
    assert balance["slip_max"]["left_foot"] < 0.01 and balance["slip_max"]["right_foot"] < 0.01
    assert not balance["slipped"]


def test_the_same_commands_through_plain_ik_make_it_fall(tmp_path):
    """Plain IK leans the robot into the 1 m reach with nothing keeping its balance: it falls
    (and the adapter stops a second later, so this run is short)."""
    sim, _ = physics_run(tmp_path, "--plain-ik")
    balance = sim["balance"]
    print(format_comparison({"plain IK": balance}))
    assert balance["fell"] and balance["base_height_error_max"] > 0.05


def test_seiko_keeps_go2_on_three_feet_through_a_step(tmp_path):
    sim, robot = physics_run(tmp_path, scenario=GO2_STEP)
    balance = sim["balance"]
    print(format_comparison({"SEIKO": balance}))
    assert robot["faults"] == 0 and robot["infeasible"] == 0
    assert balance["sim_time"] > load_scenario(GO2_STEP).duration  # the whole script ran
    assert not balance["fell"] and not balance["slipped"]


def test_the_same_step_through_plain_ik_tips_go2_over(tmp_path):
    """Plain IK lifts the foot without moving the body over the other three: it tips over."""
    sim, _ = physics_run(tmp_path, "--plain-ik", scenario=GO2_STEP)
    balance = sim["balance"]
    print(format_comparison({"plain IK": balance}))
    assert balance["fell"] and balance["base_height_error_max"] > 0.05
