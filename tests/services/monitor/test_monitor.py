"""``seiko monitor`` against a real robot service, adapter and operator over Zenoh: the recording it
saves, read back with Rerun's own reader."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from seiko.preset import load_preset
from seiko.protocol import EffectorCommand, PoseMode
from seiko.services.monitor.scene import FORCE_SCALE
from test_dashboard import read_recording

pytestmark = pytest.mark.integration

TALOS = load_preset("talos")


def start_monitor(stack, *args: str) -> tuple[subprocess.Popen, Path]:
    log = stack.tmp / "monitor.log"
    process = subprocess.Popen(
        [sys.executable, "-m", "seiko.services.cli", "monitor", "--connect", stack.endpoint, *args],
        stdout=open(log, "w"), stderr=subprocess.STDOUT, start_new_session=True,
        env={**os.environ, "PYTHONUNBUFFERED": "1"},
    )
    return process, log


def test_the_monitor_records_a_live_robot(stack):
    stack.robot()
    stack.adapter()
    client = stack.client("alice")
    status = stack.wait_ready(client)
    rrd, summary_path = stack.tmp / "live.rrd", stack.tmp / "monitor.json"
    monitor, log = start_monitor(stack, "--save", str(rrd), "--summary", str(summary_path), "--name", "dash")
    try:
        assert stack.wait_until(lambda: "monitoring seiko/robot" in log.read_text(), timeout=30.0), log.read_text()
        assert client.acquire(timeout=5.0)
        start = status.effector("left_hand")
        target = start.position + np.array([0.10, 0.0, 0.10])
        command = EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, target, start.orientation)
        ticks_before, wall_before = client.latest_status().ticks, time.monotonic()
        # Four seconds of the robot's own time (its ticks), however fast this machine runs it.
        assert stack.wait_until(
            lambda: client.send_effectors([command]) or client.latest_status().ticks - ticks_before >= 2000,
            timeout=60.0, period=0.01,
        )
        ticks = client.latest_status().ticks - ticks_before
        period = (time.monotonic() - wall_before) / ticks  # the robot's mean tick period in this run
        monitor.send_signal(signal.SIGINT)
        assert monitor.wait(20) == 0, log.read_text()
    finally:
        if monitor.poll() is None:
            monitor.kill()
            monitor.wait()

    summary = json.loads(summary_path.read_text())
    print(f"\nmonitor: {summary['references']} references ({summary['references_missed']} missed) over {ticks} robot ticks, "
          f"{summary['references_plotted']} plotted, {summary['references_stale']} stale; "
          f"lag p50/p99/max: scene {summary['scene_lag_ms']} ms, plots {summary['plot_lag_ms']} ms")
    # It took in what the robot published while it watched: the network may drop a few
    # references under load (that key drops rather than blocks the robot; the monitor counts
    # the gaps). The monitor itself drops what waited too long (newest wins): how many depends
    # on the CPU it gets (a quarter of them beside another xdist worker), so that count is only
    # accounted for, not bounded; what it drew is checked in the recording below.
    # (The monitor's count may end a little short of the robot's: the last references were on
    # their way when it stopped.)
    received = summary["references"] + summary["references_missed"] + summary["references_dropped"]
    assert received >= 0.9 * ticks
    assert summary["references_dropped"] + summary["references_stale"] < summary["references"] + summary["references_dropped"]
    assert summary["references_missed"] <= 0.5 * ticks
    # Newest wins: what it sends is at most MAX_BACKLOG + a plot batch (100 ms) + a step old
    # after it arrived, by design; a slow step shows as stale references, not as a growing lag.
    # The lag counts from the robot's stamp, so it includes the delivery, which a monitor
    # starved beside another xdist worker does not control (p99 1.0 s seen): under 1 s at p50,
    # 2 s at p99.
    for lag in (summary["scene_lag_ms"], summary["plot_lag_ms"]):
        assert lag[0] < 1000.0 and lag[1] < 2000.0, summary
    assert summary["references_plotted"] + summary["references_stale"] <= summary["references"]
    recording = read_recording(rrd)
    robot = TALOS.robot(with_visuals=True)
    assert recording.blueprints == 1 and not Path(f"{rrd}.optimizing").exists()

    # The reference posture moves the hand; the measured ghost is drawn too.
    hand = np.array(recording.column("/world/robot/arm_left_7_link_0", "Transform3D:translation"))[:, 0]
    assert np.linalg.norm(hand[-1] - hand[0]) > 0.05
    assert "/world/measured/arm_left_7_link_0" in recording.rows
    ghost = np.array(recording.column("/world/measured/arm_left_7_link_0", "Transform3D:translation"))[:, 0]
    assert np.linalg.norm(ghost[-1] - hand[-1]) < 0.01  # the kinematic adapter tracks the reference

    # Operator's raw target, the filtered target that reached it, the achieved pose near it.
    raw = np.array(recording.column("/world/targets/left_hand/raw", "Transform3D:translation"))[:, 0]
    assert np.allclose(raw[-1], target, atol=1e-6)
    filtered = np.array(recording.column("/world/targets/left_hand/filtered", "Transform3D:translation"))[:, 0]
    assert np.linalg.norm(filtered[-1] - target) < 0.02
    achieved = np.array(recording.column("/world/targets/left_hand/achieved", "Transform3D:translation"))[:, 0]
    assert np.linalg.norm(achieved[-1] - target) < np.linalg.norm(achieved[0] - target) - 0.05

    # Scalars decimated to --plot-sample-rate (100 Hz) on the robot's clock: 10 ms apart, or as
    # late as its ticks came on this machine in this run (stale stretches skipped: a quarter of
    # the samples kept is what a starved monitor still does).
    times = recording.times("/plots/torque/max")
    assert len(times) == summary["references_plotted"] and len(times) > 0.25 * ticks * 0.002 / 0.01
    assert 0.0098 < np.median(np.diff(times)) < 0.0102 + 1.1 * period
    ratios = np.array(recording.column("/plots/torque/joints", "Scalars:scalars"))
    assert ratios.shape == (len(times), robot.nj) and np.allclose(
        np.array(recording.column("/plots/torque/max", "Scalars:scalars"))[:, 0], ratios.max(axis=1)
    )
    normal = np.array(recording.column("/plots/forces/normal", "Scalars:scalars"))
    feet = [TALOS.effector_names.index(name) for name in ("left_foot", "right_foot")]
    assert np.allclose(normal[:, feet].sum(axis=1), robot.mass * 9.81, rtol=0.01)  # the feet carry the robot
    latency = np.array(recording.column("/plots/latency/end_to_end_ms", "Scalars:scalars"))[:, 0]
    assert len(latency) > 100 and 0.0 < np.median(latency) < 100.0
    assert len(recording.times("/plots/timing/solve_us")) > 40  # status, ~20 Hz

    # Contact force arrows carry the robot's weight. (The scene shows the newest reference, the
    # plots a decimated subset: they need not share a stamp.)
    for i in (0, -1):
        vectors = np.array(recording.column("/world/contacts/forces", "Arrows3D:vectors")[i])
        assert vectors.shape == (2, 3)
        assert vectors[:, 2].sum() / FORCE_SCALE == pytest.approx(robot.mass * 9.81, rel=0.01)

    # Robot state, lease and liveliness in the lanes and the log.
    assert ["running"] in recording.column("/states/robot", "StateChange:state")
    assert ["alice"] in recording.column("/states/lease", "StateChange:state")
    assert ["alice"] in recording.column("/states/leases/left_hand", "StateChange:state")  # per effector
    texts = [t[0] for t in recording.column("/log", "TextLog:text")]
    assert any(text == "monitor/dash up" for text in texts), texts
    assert any("operator/alice up" in text for text in texts), texts
    assert any(text.startswith("lease holder") and text.endswith("alice") for text in texts), texts


def listening_addresses(port: int) -> set[str]:
    """IPv4 addresses listening on ``port`` (from /proc/net/tcp; state 0A is LISTEN)."""
    addresses = set()
    for line in Path("/proc/net/tcp").read_text().splitlines()[1:]:
        local, state = line.split()[1], line.split()[3]
        address, port_hex = local.split(":")
        if state == "0A" and int(port_hex, 16) == port:
            addresses.add(".".join(str(int(address[i : i + 2], 16)) for i in (6, 4, 2, 0)))
    return addresses


def test_serve_starts_a_loopback_web_viewer_and_stops_it(stack):
    monitor, log = start_monitor(stack, "--serve", "--grpc-port", "0", "--web-port", "0", "--info-timeout", "4")
    try:
        assert stack.wait_until(lambda: "native viewer" in log.read_text(), timeout=20.0), log.read_text()
        lines = log.read_text().splitlines()
        web = next(line.split()[-1] for line in lines if line.startswith("web viewer:"))
        grpc = next(line.split()[-1] for line in lines if line.startswith("native viewer:"))
        web_port, grpc_port = int(web.split(":")[2].split("/")[0]), int(grpc.split(":")[2].split("/")[0])
        assert listening_addresses(web_port) == {"127.0.0.1"} and listening_addresses(grpc_port) == {"127.0.0.1"}
        with urllib.request.urlopen(web, timeout=5) as reply:
            assert reply.status == 200
        assert monitor.wait(20) == 1  # no robot answered within --info-timeout
    finally:
        if monitor.poll() is None:
            monitor.kill()
            monitor.wait()
    assert "no robot answered" in log.read_text()
    assert stack.wait_until(lambda: not listening_addresses(web_port) and not listening_addresses(grpc_port), timeout=5.0)
