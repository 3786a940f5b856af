"""Scenario files: parsing, validation errors that name the line and field, offline runs."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from seiko.contact import ContactAction
from seiko.offline import run_scenario
from seiko.preset import load_preset
from seiko.scenario import (
    ContactEvent,
    PoseEvent,
    ScenarioError,
    available_scenarios,
    load_scenario,
    parse_scenario,
    scenario_path,
)

EFFECTORS = ["left_foot", "right_foot", "left_hand", "right_hand"]
GOOD = """
robot = "talos"
dt = 0.002
duration = 1.0

[[events]]
t = 0.5
contact = "right_foot"
action = "disable"

[[events]]
t = 0.1
effector = "left_hand"
offset = [0.1, 0.0, 0.05]
"""


def test_a_valid_scenario_parses_into_sorted_events():
    scenario = parse_scenario(GOOD, effectors=EFFECTORS)
    assert (scenario.robot, scenario.dt, scenario.steps) == ("talos", 0.002, 500)
    first, second = scenario.events
    assert isinstance(first, PoseEvent) and first.offset == (0.1, 0.0, 0.05)
    assert isinstance(second, ContactEvent) and second.action is ContactAction.DISABLE


@pytest.mark.parametrize(
    "change, message",
    [
        (("duration = 1.0", "duration = 1.0\nspeed = 2"), "unknown field 'speed'"),
        (('action = "disable"', 'action = "lift"'), r"events\[0\] \(line 9\): field 'action'"),
        (('effector = "left_hand"', 'effector = "left_hnd"'), r"events\[1\] \(line 13\).*unknown effector 'left_hnd'"),
        (("offset = [0.1, 0.0, 0.05]", "offset = [0.1, 0.0]"), r"line 14.*'offset' must be 3 finite numbers"),
        (("offset = [0.1, 0.0, 0.05]", 'offset = [0.1, 0.0, 0.05]\nposition = [0, 0, 1]'), "exactly one"),
        (("t = 0.5", "t = -1"), "field 't'"),
        (("t = 0.5", "t = 0.5\ncolour = 1"), r"line 8.*unknown field 'colour'"),
        (("dt = 0.002", "dt = 0"), "field 'dt'"),
        (('robot = "talos"', "robot = 3"), "field 'robot'"),
        (('contact = "right_foot"\naction = "disable"', "offset = [1, 2, 3]"), "an event needs"),
    ],
)
def test_malformed_scenarios_name_the_line_and_field(change, message):
    old, new = change
    assert old in GOOD
    with pytest.raises(ScenarioError, match=message):
        parse_scenario(GOOD.replace(old, new, 1), effectors=EFFECTORS)


def test_the_shipped_example_scenario_parses():
    path = resources.files("seiko") / "scenarios" / "talos_reach_contact_lift.toml"
    scenario = load_scenario(str(path))
    assert scenario.robot == "talos" and len(scenario.events) == 5
    assert load_scenario("talos_reach_contact_lift") == scenario  # or by name


def test_an_unknown_scenario_name_lists_the_shipped_ones():
    with pytest.raises(FileNotFoundError, match=r"'nope'; shipped: \['go2_crawl', 'go2_step', .*'talos_lean_on_wall'"):
        load_scenario("nope")


TEST_SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
SCENARIOS = [*available_scenarios(), *sorted(str(p) for p in TEST_SCENARIOS.glob("*.toml"))]
_runs: dict[str, object] = {}


def offline_run(name: str):
    """Each scenario runs offline once per session: several tests read its log."""
    if name not in _runs:
        scenario = load_scenario(name)
        _runs[name] = (scenario, run_scenario(scenario, load_preset(scenario.robot)))
    return _runs[name]


@pytest.mark.parametrize("name", available_scenarios())
def test_every_shipped_scenario_runs_offline_feasibly_and_does_what_it_says(name):
    """No failed QP, no violation, and every contact switch it asks for completes."""
    scenario, run = offline_run(name)
    preset = load_preset(scenario.robot)
    parse_scenario(scenario_path(name).read_text(), effectors=preset.effector_names)  # names exist
    summary = run.summary
    assert summary.failed_steps == 0 and summary.infeasible_steps == 0
    happened = [text for _, text in summary.events]
    for event in scenario.events:
        if isinstance(event, ContactEvent):
            done = "contact enabled" if event.action is ContactAction.ENABLE else "contact released"
            assert f"{event.contact}: {done}" in happened, happened


@pytest.mark.parametrize("name", SCENARIOS, ids=lambda n: Path(n).stem)
def test_every_logged_contact_force_is_inside_coulombs_cone_with_the_safety_factor(name):
    """From the NPZ log alone, as an outside checker would: ‖f_t‖ <= mu_coulomb · f_n (the
    preset's friction safety factor times μ, given in the meta) for every enabled contact at
    every step, with the normal the log carries."""
    _, run = offline_run(name)
    arrays = run.arrays
    meta = json.loads(str(arrays["meta"]))
    checked = 0
    for effector, info in meta["effectors"].items():
        enabled = arrays[f"enabled__{effector}"]
        wrench, normal = arrays[f"wrench__{effector}"][enabled], arrays[f"normal__{effector}"][enabled]
        if info["contact"] == "plane":
            force = wrench[:, :3]  # local to the contact frame: the normal is z
            fn, ft = force[:, 2], np.linalg.norm(force[:, :2], axis=1)
        else:
            fn = np.einsum("ij,ij->i", wrench, normal)
            ft = np.linalg.norm(wrench - fn[:, None] * normal, axis=1)
        assert np.allclose(np.linalg.norm(normal, axis=1), 1.0)
        assert np.all(fn >= -1e-6), effector
        assert info["mu_coulomb"] == pytest.approx(info["mu"] * info["friction_safety"]) and info["friction_safety"] < 1.0
        excess = ft - info["mu_coulomb"] * fn
        assert np.all(excess <= 1e-6), f"{effector}: {excess.max():.3g} N beyond the cone"
        checked += int(enabled.sum())
    assert checked > 0


def test_lifting_two_feet_of_a_quadruped_is_refused_and_reported():
    _, run = offline_run(str(TEST_SCENARIOS / "go2_lift_two_feet.toml"))
    summary = run.summary
    events = [text for _, text in summary.events]
    refusals = [e for e in events if e.startswith("rejected disable lh_foot") and "line" in e]
    assert len(refusals) == 2, events
    assert "lf_foot: contact released" in events and "lf_foot: contact enabled" in events
    assert summary.infeasible_steps == 0 and summary.min_com_margin >= 0.02 - 2e-3
    enabled = np.array([run.arrays[f"enabled__{f}"] for f in ("lf_foot", "rf_foot", "lh_foot", "rh_foot")])
    assert enabled.sum(axis=0).min() == 3  # never fewer than three feet


def test_an_offline_run_logs_every_step_and_stays_feasible(talos_preset):
    scenario = parse_scenario(GOOD, effectors=EFFECTORS)
    run = run_scenario(scenario, talos_preset)
    arrays, summary = run.arrays, run.summary
    assert summary.steps == 500 and summary.failed_steps == 0 and summary.infeasible_steps == 0
    assert arrays["q"].shape == (500, 35) and arrays["tau"].shape == (500, 28)
    assert arrays["wrench__left_foot"].shape == (500, 6) and arrays["wrench__left_hand"].shape == (500, 3)
    assert arrays["target__left_hand"].shape == (500, 7)
    assert np.allclose(np.linalg.norm(arrays["target__left_hand"][:, 3:], axis=1), 1.0)
    # Disabling started at 0.5 s: the right foot unloads from then on, never faster than
    # 60 N/s (slower while the start-up fade-in still scales the rates).
    force = arrays["wrench__right_foot"][:, 2]
    start = arrays["t"].searchsorted(0.5)
    drops = -np.diff(force[start + 1 :])
    assert np.all(drops > 0.0) and np.all(drops <= 60.0 * 0.002 + 1e-9)
    assert arrays["enabled__right_foot"].all() and not arrays["enabled__left_hand"].any()
    assert any("disable right_foot" in e for _, e in summary.events)


def test_a_preset_file_named_by_a_scenario_is_found_next_to_the_scenario_from_any_directory(tmp_path, monkeypatch):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "arm.toml").write_text(
        'name = "arm"\n[model]\nurdf = "package://example-robot-data/robots/panda_description/urdf/panda.urdf"\n'
        'base = "fixed"\n[effectors.hand]\nframe = "panda_hand"\ncontact = "point"\n'
    )
    (tmp_path / "scenarios").mkdir()
    path = tmp_path / "scenarios" / "still.toml"
    path.write_text('robot = "../robots/arm.toml"\nduration = 0.1\n')
    monkeypatch.chdir(tmp_path / "robots")  # where a path relative to the working directory would miss
    scenario = load_scenario(path)
    assert Path(scenario.robot) == (tmp_path / "robots" / "arm.toml").resolve()
    assert run_scenario(scenario).summary.infeasible_steps == 0
    assert parse_scenario('robot = "talos"\nduration = 1.0\n', source=path).robot == "talos"  # a name stays a name


def _frame_positions(preset_name: str, q: np.ndarray, frame: str) -> np.ndarray:
    """World positions (N×3) of a frame along a logged trajectory."""
    robot = load_preset(preset_name).robot()
    frame_id = robot.frame_id(frame)
    positions = []
    for configuration in q:
        pin.framesForwardKinematics(robot.model, robot.data, configuration)
        positions.append(robot.data.oMf[frame_id].translation.copy())
    return np.array(positions)


def test_solo12_steps_two_feet_forward_on_three_feet_within_its_real_limits():
    """Each stepped foot goes up 4 cm and comes down 4 cm ahead; the others do not move; the
    CoM keeps its 15 mm inside three feet; torques stay within Solo12's 2.16 Nm (0.8 x 2.7 Nm)."""
    _, run = offline_run("solo12_step")
    arrays, summary = run.arrays, run.summary
    assert summary.failed_steps == summary.infeasible_steps == 0
    assert summary.target_errors.keys() == {"lf_foot", "rh_foot"} and max(summary.target_errors.values()) < 2e-3
    assert summary.max_contact_drift < 1e-6 and summary.min_com_margin >= 0.015 - 2e-3
    assert np.abs(arrays["tau"]).max() <= 0.8 * 2.7 + 1e-6
    feet = {"lf_foot": "FL_FOOT", "rh_foot": "HR_FOOT", "rf_foot": "FR_FOOT"}
    positions = {name: _frame_positions("solo12", arrays["q"][::25], frame) for name, frame in feet.items()}
    for stepped in ("lf_foot", "rh_foot"):
        path = positions[stepped]
        assert path[:, 2].max() - path[0, 2] > 0.038  # lifted
        assert path[-1] - path[0] == pytest.approx([0.04, 0.0, -0.005], abs=2e-3)  # 4 cm ahead, 5 mm into the ground
    assert np.ptp(positions["rf_foot"], axis=0).max() < 1e-6  # a stance foot stays put
    enabled = np.array([arrays[f"enabled__{f}"] for f in ("lf_foot", "rf_foot", "lh_foot", "rh_foot")])
    assert enabled.sum(axis=0).min() == 3


def test_tiago_rests_its_hand_on_the_table_and_the_table_carries_part_of_the_arm():
    _, run = offline_run("tiago_rest_on_table")
    arrays, summary = run.arrays, run.summary
    assert summary.failed_steps == summary.infeasible_steps == 0 and summary.target_errors["hand"] < 3e-3
    t, enabled = arrays["t"], arrays["enabled__hand"]
    held = enabled & (t > 6.0) & (t < 9.0)  # made (at 5.25 s) and not yet being released
    assert held.sum() > 1000 and summary.max_contact_drift < 1e-6
    force = arrays["wrench__hand"][held]
    assert np.all(force[:, 2] >= 5.0 - 1e-6) and np.all(force[:, 2] <= 100.0)  # the preset's bounds
    hand = _frame_positions("tiago", arrays["q"][held][::100], "arm_tool_link")
    assert np.allclose(hand, [0.70, 0.10, 0.495], atol=2e-3)  # where it was put down
    arm = arrays["tau"][:, 1:]  # the lift's force excluded, as in the preset's torque weights
    before = (arm[(t > 4.5) & (t < 5.0)] ** 2).sum(axis=1).mean()
    resting = (arm[held] ** 2).sum(axis=1).mean()
    assert resting < 0.8 * before  # SEIKO minimizes the arm's torques: the table takes some load
