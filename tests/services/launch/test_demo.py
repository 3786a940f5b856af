"""``seiko demo`` end to end (a short script), and Zenoh JSON5 configuration files."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.integration
DEPLOY = Path(__file__).resolve().parents[3] / "deploy" / "zenoh"


def test_the_demo_runs_the_stack_and_prints_its_summary(tmp_path):
    scenario = tmp_path / "short.toml"
    scenario.write_text(
        'robot = "talos"\nduration = 5.0\n'
        '[[events]]\nt = 0.5\neffector = "left_hand"\noffset = [1.0, 0.4, 0.3]\n'
        '[[events]]\nt = 3.0\ncontact = "right_foot"\naction = "disable"\n'
    )
    done = subprocess.run(
        [sys.executable, "-m", "seiko.services.cli", "demo", "--scenario", str(scenario)],
        capture_output=True, text=True, timeout=180,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    out = done.stdout
    for row in ("control steps", "QP solve time", "end-to-end latency", "worst torque ratio", "faults"):
        assert row in out, out
    faults = next(line for line in out.splitlines() if line.strip().startswith("faults"))
    assert faults.split()[-1] == "0"
    steps = int(next(line for line in out.splitlines() if "control steps" in line).split()[2])
    assert steps > 2000  # ~5 s at 500 Hz after start-up


def test_a_zenoh_json5_file_configures_the_robot(stack):
    """`--zenoh-config` (with `--listen` still overriding its endpoint) works for the service."""
    robot = stack.robot("--zenoh-config", str(DEPLOY / "robot-loopback.json5"))
    client = stack.client("alice")
    status = stack.wait_ready(client)
    assert status.state in ("frozen", "running") and robot.alive()
