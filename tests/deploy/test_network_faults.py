"""Operator and robot on two hosts (network namespaces), with a faulty network between them.

Each test deploys the secured setup of ``docs/deploy.md`` on the lab's hosts
(``lab_deployment.Deployment``) and injects faults with the relay in between. What the
operator's host receives is checked reference by reference; what the robot's host sees is read
from its own recorder, which the faults do not touch.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from deploy_stack import Credentials, Received, sweep_scenario, wait_for
from harness import contact_samples
from lab_deployment import OPERATOR, Deployment, Run
from netns_lab import Lab
from seiko.feasibility import FeasibilityChecker
from seiko.preset import load_preset
from seiko.retargeter import Retargeter

pytestmark = pytest.mark.integration

TALOS = load_preset("talos")
RATE = 500.0  # Hz, the robot service's default
LOSSY = {"delay": 0.05, "jitter": 0.02, "loss": 0.05, "seed": 1}
# Joint accelerations between consecutive received references (rad/s²). SEIKO bounds the
# targets' accelerations, not the joints'; on a clean link the sideways sweep stays under
# 4 rad/s². A reference held with zero velocity, or a target jumping, shows up as a step of
# |v| / 2 ms: 50 rad/s² for 0.1 rad/s.
MAX_JOINT_ACCELERATION = 20.0


@pytest.fixture(scope="module")
def sweep(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The operator's scenario: the left hand 4 cm sideways and back, every second, for longer
    than any test (they stop the operator)."""
    retargeter = Retargeter(TALOS)
    assert retargeter.reset()
    start, _ = retargeter.effector_pose("left_hand")
    return sweep_scenario(tmp_path_factory.mktemp("scenario") / "sweep.toml", start, 120.0, 1.0, 0.04)


@pytest.fixture
def deployment(lab: Lab, credentials: Credentials, tmp_path: Path) -> Iterator[Deployment]:
    deployment = Deployment(lab, credentials, tmp_path)
    try:
        yield deployment
    finally:
        deployment.stop()  # processes first: the lab's namespaces are deleted after this


def hand_target(received: Received) -> np.ndarray:
    return next(e for e in received.reference.effectors if e.name == "left_hand").target_position


def percentiles_ms(values) -> str:
    values = np.asarray(values) * 1e3
    return f"p50 {np.percentile(values, 50):.0f} ms, p99 {np.percentile(values, 99):.0f} ms, max {values.max():.0f} ms"


def check_references(references: list[Received]) -> dict[str, float]:
    """Feasible, smooth, commands applied in order; returns figures for the report."""
    assert references, "no reference reached the operator's host"
    sequence = [r.reference.header.seq for r in references]
    assert sequence == sorted(sequence), "references arrived out of order"
    checker = FeasibilityChecker(TALOS.robot())
    for received in references:
        reference = received.reference
        report = checker.check(reference.q, reference.tau, contact_samples(TALOS, reference), reference.base_wrench)
        assert report.feasible, f"reference {reference.header.seq}: {report.summary()}"
    command_seq = [r.reference.command_seq for r in references]
    assert all(b >= a for a, b in zip(command_seq, command_seq[1:])), "a command was applied after a newer one"
    accelerations = [  # over the ticks between them: 1 at full rate, more where thinned (QUIC)
        np.max(np.abs(b.reference.v[-len(b.reference.tau):] - a.reference.v[-len(a.reference.tau):]))
        * RATE / (b.reference.header.seq - a.reference.header.seq)
        for a, b in zip(references, references[1:])
    ]
    assert max(accelerations) < MAX_JOINT_ACCELERATION, f"joint acceleration {max(accelerations):.1f} rad/s²"
    return {
        "references": len(references),
        "not received": sequence[-1] - sequence[0] + 1 - len(sequence),
        "max_joint_acceleration": max(accelerations),
    }


def loop_latencies(references: list[Received]) -> list[float]:
    """Operator command sent → first reference applying it back at the operator's host (s)."""
    first_seen: dict[int, float] = {}
    for received in references:
        reference = received.reference
        if reference.command_seq and reference.command_seq not in first_seen:
            first_seen[reference.command_seq] = received.wall - reference.command_stamp
    return list(first_seen.values())


def rejections(statuses: list[dict]) -> dict[str, int]:
    counts: dict[str, int] = {}
    for status in statuses:
        for reason, count in status["rejections"]:
            counts[reason] = counts.get(reason, 0) + count
    return counts


def uncommanded_stretches(statuses: list[dict]) -> list[float]:
    """The lengths (s, robot time) of the stretches in which the operator did not drive the robot."""
    stretches, since = [], None
    for status in statuses:
        if not Deployment.commanded(status):
            since = status["t"] if since is None else since
        elif since is not None:
            stretches.append(status["t"] - since)
            since = None
    if since is not None:
        stretches.append(statuses[-1]["t"] - since)
    return stretches


def run_lossy(deployment: Deployment, sweep: Path, seconds: float) -> Run:
    deployment.start(LOSSY, sweep)
    started = time.monotonic()
    time.sleep(seconds)
    # The run ends with the operator in control: after a lapse it asks for the lease again.
    wait_for(deployment.commanded_now, 15.0, "the operator in control at the end", list(deployment.processes.values()))
    stopping = time.monotonic()
    run = deployment.stop()
    window = [s for s in run.robot_statuses if started < s["t"] < stopping]
    # A lossy link may starve the robot of commands for its 0.5 s timeout now and then (the
    # targets freeze, the safe reaction, and resume) and, when the transport's retransmissions
    # back off past the 2 s lease timeout, end the lease: the operator then asks for it again.
    # Control must hold most of the time and come back within the timeout and a re-acquire.
    lapses = [(s["state"], s["lease_holder"], s["events"]) for s in window if not Deployment.commanded(s)]
    assert window and sum(map(Deployment.commanded, window)) >= 0.6 * len(window), lapses
    assert max(uncommanded_stretches(window), default=0.0) < 2.0 + 2.0, lapses
    return run


@pytest.mark.parametrize("transport", ["tls", "quic"])
def test_delay_jitter_and_loss_keep_the_references_feasible_smooth_and_in_order(deployment: Deployment, sweep, transport):
    """50 ± 20 ms each way and 5 % loss: TCP segments retransmitted (TLS) or UDP datagrams
    dropped (QUIC). The operator keeps control (short freezes, at worst a lease lapse it recovers
    from), never a fault."""
    deployment.transport = transport
    run = run_lossy(deployment, sweep, seconds=8.0)

    figures = check_references([r for r in run.references if r.reference.command_seq > 0])
    moved = np.ptp([hand_target(r)[1] for r in run.references])
    assert moved > 0.03  # the sweep's targets got through
    assert run.robot_summary["faults"] == 0 and run.robot_summary["infeasible"] == 0
    one_way = [r.wall - r.reference.header.stamp for r in run.references]
    lost = {name: stats["lost"] for name, stats in run.relay_stats.items()}
    print(f"\n{transport}: {figures}; relay lost {lost}; rejected {rejections(run.robot_statuses)}"
          f"\n  command age at the robot tick p50/p99 {run.robot_summary['command_age_at_tick_ms']} ms"
          f"\n  reference robot → operator host: {percentiles_ms(one_way)}"
          f"\n  command → its reference back at the operator host: {percentiles_ms(loop_latencies(run.references))}")


def test_a_partition_freezes_the_targets_and_the_healed_link_resumes_control(deployment: Deployment, sweep):
    deployment.start({"delay": 0.02, "jitter": 0.005, "seed": 2}, sweep)
    relay = deployment.relay
    # A stall shorter than the lease (1 s) is ridden through: the operator keeps its lease, and
    # its commands drive the robot again without asking for it anew. (Whether the targets froze
    # meanwhile depends on how fast TCP retransmits what the stall held up — a busy machine
    # lengthens its timers past the 0.5 s command timeout — not on the robot.)
    processes = list(deployment.processes.values())
    stall = relay.command("stall 0.3")["t"]
    wait_for(lambda: any(s["t"] > stall + 1.5 for s in deployment.robot_statuses()), 30.0, "statuses past the stall", processes)
    wait_for(deployment.commanded_now, 15.0, "commands to drive the robot after the stall", processes)
    ridden = [s for s in deployment.robot_statuses() if s["t"] > stall]
    assert all(s["lease_holder"] == OPERATOR for s in ridden)
    assert not any(f"operator {OPERATOR} lost" in e for s in ridden for e in s["events"])

    partition = relay.command("partition")["t"]
    # How soon the robot lost the operator is asserted below from its own statuses' times; this
    # wait only has to see it happen, and a busy machine may deliver the statuses late.
    wait_for(lambda: any(f"operator {OPERATOR} lost" in e for s in deployment.robot_statuses() for e in s["events"]),
             20.0, "the robot to lose the operator", list(deployment.processes.values()))
    time.sleep(1.0)  # partitioned for ~2 s in all: longer than the lease, on both sides
    heal = relay.command("heal")["t"]
    wait_for(deployment.commanded_now, 15.0, "control to resume",
             list(deployment.processes.values()))
    resumed = deployment.robot_statuses()[-1]["t"]
    time.sleep(2.5)
    run = deployment.stop()

    after = [s for s in run.robot_statuses if s["t"] > partition]
    frozen_at = next(s["t"] for s in after if s["state"] == "frozen")
    lost_at = next(s["t"] for s in after if any(f"operator {OPERATOR} lost" in e for e in s["events"]))
    assert frozen_at - partition < 1.0  # the command timeout (0.5 s) + one status period
    assert lost_at - partition < 1.5  # the 1 s lease + keep-alive granularity
    partitioned = [s for s in after if frozen_at <= s["t"] < heal]
    assert partitioned and all(s["state"] == "frozen" for s in partitioned)
    hand = [s["effectors"]["left_hand"] for s in partitioned if s["t"] > frozen_at + 0.5]
    assert np.ptp(np.array(hand), axis=0).max() < 2e-3  # held where it was

    post = [r for r in run.references if r.t > resumed]
    assert np.ptp([hand_target(r)[1] for r in post]) > 0.02  # the operator moves it again
    figures = check_references([r for r in run.references if r.reference.command_seq > 0])
    assert run.robot_summary["faults"] == 0 and run.robot_summary["infeasible"] == 0
    print(f"\npartition: frozen after {(frozen_at - partition) * 1e3:.0f} ms, operator lost after "
          f"{(lost_at - partition) * 1e3:.0f} ms; healed after {(heal - partition):.1f} s, control back "
          f"{(resumed - heal) * 1e3:.0f} ms after the heal; {figures}; rejected {rejections(run.robot_statuses)}")
