"""The scenarios in MuJoCo, through the robot service and the sim adapter over Zenoh.

Measured by the physics, in the adapter's balance summary: SEIKO keeps the robot up — the base
within 5 cm of the height the reference asks for — and the contacts that should hold do not
slip. The same commands through ``seiko robot --plain-ik`` make Talos fall.

The balance tests run in lock-step (``--lockstep``: one physics tick per reference, the robot
service ticking once per simulated state), so that they measure balance whatever the machine's
load; one demo run stays in real time, the way ``seiko demo`` runs it.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from seiko.scenario import load_scenario, scenario_path
from seiko.services.launch.compare import format_comparison, run_physics

pytestmark = pytest.mark.integration
DEMO = scenario_path("talos_reach_contact_lift")
TEST_SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


def physics_run(tmp_path: Path, scenario: Path, *robot_args: str, lockstep: bool = True) -> tuple[dict, dict]:
    """The scenario through the stack on the MuJoCo backend, as ``seiko compare`` runs it:
    (the balance summary of the simulation, the robot service's summary)."""
    script = load_scenario(scenario)
    run = run_physics(scenario, script.robot, script.duration, list(robot_args), tmp_path / "run", lockstep)
    assert run is not None, "the run broke (its logs' tails are printed above)"
    print(format_comparison({"plain IK" if robot_args else "SEIKO": run.balance}))
    return run.balance, run.robot


def assert_stays_up(balance: dict, robot: dict, scenario: Path, slip: float) -> None:
    assert robot["faults"] == 0 and robot["infeasible"] == 0
    script = load_scenario(scenario)
    # The whole script ran, on the robot's clock (its ticks), which the operator plays it on.
    assert robot["ticks"] * script.dt > script.duration
    assert not balance["fell"] and balance["base_height_error_max"] < 0.05
    worst = max(balance["slip_max"].items(), key=lambda item: item[1])
    assert worst[1] < slip, f"{worst[0]} slipped {worst[1] * 1e3:.1f} mm"


def test_seiko_keeps_talos_up_through_the_demo_and_the_wall_hand_holds(tmp_path):
    """The demo's script: the wall hand slips under 1 mm, the feet under 0.5 mm."""
    balance, robot = physics_run(tmp_path, DEMO)
    assert_stays_up(balance, robot, DEMO, slip=0.01)
    assert balance["slip_max"]["left_hand"] < 1e-3
    assert balance["slip_max"]["left_foot"] < 5e-4 and balance["slip_max"]["right_foot"] < 5e-4


def test_in_real_time_too_seiko_keeps_talos_up_through_the_demo(tmp_path):
    """As ``seiko demo`` runs it: the physics and the robot service each on the clock. A loaded
    machine makes the robot service late (overruns); that slows SEIKO's motion, the scenario
    (on the robot's clock) with it, and it must never make the robot fall."""
    balance, robot = physics_run(tmp_path, DEMO, lockstep=False)
    assert_stays_up(balance, robot, DEMO, slip=0.01)


def test_the_same_commands_through_plain_ik_make_it_fall(tmp_path):
    """Plain IK leans the robot into the 1 m reach with nothing keeping its balance: it falls
    (and the adapter stops a second later, so this run is short)."""
    balance, _ = physics_run(tmp_path, DEMO, "--plain-ik")
    assert balance["fell"] and balance["base_height_error_max"] > 0.05


def test_seiko_steps_talos_up_onto_a_platform(tmp_path):
    """The swing foot is aimed a centimetre into the platform: the touchdown stops it there."""
    scenario = scenario_path("talos_step_up")
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.005)


def test_seiko_keeps_talos_up_leaning_on_a_wall(tmp_path):
    scenario = scenario_path("talos_lean_on_wall")
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.005)


def test_seiko_keeps_go2_on_three_feet_through_a_step(tmp_path):
    scenario = scenario_path("go2_step")
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.005)


def test_seiko_walks_go2_through_a_crawl(tmp_path):
    """All four feet stepped forward in turn, never fewer than three on the ground."""
    scenario = scenario_path("go2_crawl")
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.005)


def test_go2_refuses_to_lift_two_feet_and_stays_up(tmp_path):
    scenario = TEST_SCENARIOS / "go2_lift_two_feet.toml"
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.005)
    refusals = {reason: n for reason, n in robot["rejected"].items() if "lh_foot" in reason and "line" in reason}
    assert sum(refusals.values()) == 2, robot["rejected"]


def test_seiko_steps_solo12_forward_on_three_feet(tmp_path):
    """A 2.5 kg robot with 2.7 Nm joints: two feet stepped 4 cm forward, touching down on the
    ground they were aimed 5 mm into; the feet in contact slip under 4 mm (measured: ~1.5)."""
    scenario = scenario_path("solo12_step")
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.004)
    operator = (tmp_path / "run" / "operator.log").read_text()
    for foot in ("lf_foot", "rh_foot"):
        assert f"{foot}: contact released" in operator and f"{foot}: contact enabled" in operator
        assert f"{foot}: touchdown" in operator  # the swing foot met the physical ground


def test_seiko_rests_tiagos_hand_on_a_table_and_it_holds(tmp_path):
    """The base is bolted: what can fail is the hand. It reaches the table in the physics (a
    touchdown), holds there while the contact is made and released, and does not slide."""
    scenario = scenario_path("tiago_rest_on_table")
    balance, robot = physics_run(tmp_path, scenario)
    assert_stays_up(balance, robot, scenario, slip=0.001)
    assert "hand" in balance["slip_max"]  # the contact was watched
    operator = (tmp_path / "run" / "operator.log").read_text()
    touched = operator.index("hand: touchdown")
    assert touched < operator.index("hand: contact enabled") < operator.index("hand: contact released")
