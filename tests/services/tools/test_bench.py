"""``seiko bench``: every robot it offers runs; ``--e2e`` runs its three processes and reports figures."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

pytestmark = pytest.mark.integration


def test_the_end_to_end_benchmark_reports_latency_and_jitter():
    done = subprocess.run(
        [sys.executable, "-m", "seiko.services.cli", "bench", "--e2e", "--seconds", "3", "--json"],
        capture_output=True, text=True, timeout=120,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    result = json.loads(done.stdout)
    print(f"\ne2e (3 s): latency p50 {result['latency_p50_ms']:.2f} ms, p99 {result['latency_p99_ms']:.2f} ms, "
          f"jitter p99 {result['jitter_p99_us']:.0f} us")
    # The operator streams at 100 Hz: about 250 commands after the script's first event.
    assert result["commands"] > 150 and result["faults"] == 0
    assert 0.0 < result["latency_p50_ms"] <= result["latency_p99_ms"]
    assert result["ticks"] > 0 and result["step_p50_us"] > 0.0


def test_every_robot_bench_offers_runs():
    """``seiko bench --robot go2`` was offered and failed: a robot without a configuration of its
    own is timed as its preset stands."""
    from seiko.services.tools.bench import configurations, run

    assert [c.robot for c in configurations(["talos"])] == ["talos", "talos"]
    results = run(["go2"], steps=20)
    assert list(results) == ["go2_preset"]
    assert results["go2_preset"]["failures"] == 0 and results["go2_preset"]["median_us"] > 0


def test_configurations_take_their_timed_steps_in_turns(monkeypatch):
    """Turns, so that a slow stretch of the machine is shared by every configuration: with 3 turns
    of 20 steps the two Talos configurations alternate 6-7 steps at a time, 20 each in all."""
    from seiko.services.tools import bench

    order = []
    run_steps = bench.TimedConfig.run

    def recording(self, steps, timed=True):
        if timed:
            order.append((self.config.name, steps))
        run_steps(self, steps, timed)

    monkeypatch.setattr(bench.TimedConfig, "run", recording)
    results = bench.run(["talos"], steps=20, rounds=3)
    two, four = "talos_feet_hands_tracked", "talos_feet_hands_points"
    assert order == [(two, 6), (four, 6), (two, 7), (four, 7), (two, 7), (four, 7)]
    assert results[two]["steps"] == results[four]["steps"] == 20
    assert results[two]["failures"] == results[four]["failures"] == 0
