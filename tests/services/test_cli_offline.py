"""``seiko retarget`` and ``seiko bench`` as a user runs them: real processes, real files."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

SCENARIO = """
robot = "anymal"
dt = 0.002
duration = 2.6

[[events]]
t = 2.1
contact = "lf_foot"
action = "disable"
"""


def seiko(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "seiko.services.cli", *args], capture_output=True, text=True, timeout=timeout
    )


def test_retarget_writes_the_log_contract_and_prints_a_summary(tmp_path):
    scenario = tmp_path / "lift.toml"
    scenario.write_text(SCENARIO)
    log = tmp_path / "out.npz"
    done = seiko("retarget", str(scenario), "--log", str(log))
    assert done.returncode == 0, done.stderr
    assert "steps               1300" in done.stdout and "infeasible: 0" in done.stdout
    assert "QP solve time" in done.stdout and "max torque ratio" in done.stdout
    data = np.load(log)
    assert data["t"].shape == (1300,) and data["q"].shape == (1300, 19) and data["tau"].shape == (1300, 12)
    for foot in ("lf_foot", "rf_foot", "lh_foot", "rh_foot"):
        assert data[f"wrench__{foot}"].shape == (1300, 3)
        assert data[f"enabled__{foot}"].dtype == bool and data[f"target__{foot}"].shape == (1300, 7)
    assert data["solve_time"].shape == (1300,) and np.all(data["solve_time"] > 0)
    meta = json.loads(str(data["meta"]))
    assert meta["preset"] == "anymal" and meta["root_joint"] == "free_flyer"
    assert len(meta["joint_names"]) == 12 and meta["effectors"]["lf_foot"]["contact"] == "point"
    assert len(meta["limits"]["torque"]) == 12 and meta["effectors"]["lf_foot"]["mu"] == 0.6
    # Unloading at 40 N/s from 2.1 s (after the fade-in): 20 N less at the end, not released.
    force = data["wrench__lf_foot"][:, 2]
    assert force[-1] == pytest.approx(force[1050] - 40.0 * 0.5, abs=0.5)
    assert data["enabled__lf_foot"][-1]


def test_retarget_rejects_a_bad_scenario_with_a_clear_error(tmp_path):
    scenario = tmp_path / "bad.toml"
    scenario.write_text(SCENARIO.replace('"lf_foot"', '"front_left"'))
    done = seiko("retarget", str(scenario))
    assert done.returncode == 2
    assert "line 8" in done.stderr and "unknown effector 'front_left'" in done.stderr


def test_bench_prints_json_per_configuration():
    done = seiko("bench", "--robot", "anymal", "--steps", "200", "--json")
    assert done.returncode == 0, done.stderr
    results = json.loads(done.stdout)
    assert list(results) == ["anymal_four_feet"]
    entry = results["anymal_four_feet"]
    assert entry["median_us"] > 0 and entry["p99_us"] >= entry["median_us"] and entry["failures"] == 0


def test_retarget_runs_a_bimanual_object_scenario(tmp_path):
    scenario = tmp_path / "carry.toml"
    scenario.write_text(
        'robot = "dual_panda"\nduration = 3.0\n'
        '[[events]]\nt = 0.2\neffector = "object"\noffset = [0.05, 0.0, 0.05]\n'
    )
    log = tmp_path / "carry.npz"
    done = seiko("retarget", str(scenario), "--log", str(log))
    assert done.returncode == 0, done.stdout + done.stderr
    assert "infeasible: 0" in done.stdout and "final target error  object" in done.stdout
    data = np.load(log)
    assert data["object__pose"].shape == (1500, 7) and data["wrench__left_hand"].shape == (1500, 6)
    moved = data["object__pose"][-1, :3] - data["object__pose"][0, :3]
    assert np.allclose(moved, [0.05, 0.0, 0.05], atol=0.01)
