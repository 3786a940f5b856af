"""Scenario files: parsing, validation errors that name the line and field, offline runs."""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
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
