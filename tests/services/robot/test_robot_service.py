"""The robot service against real operators and adapters over Zenoh (separate processes)."""

from __future__ import annotations

import json
import signal
import time

import numpy as np
import pytest
from harness import REALTIME_ROBOT, rejected, wait_until

from seiko.contact import ContactAction, ContactPhase
from seiko.preset import load_preset
from seiko.protocol import (
    ContactCommand,
    EffectorCommand,
    EffectorCommands,
    Header,
    JointState,
    Kind,
    PoseMode,
)

pytestmark = pytest.mark.integration

TALOS = load_preset("talos")


def hand_command(position, orientation) -> EffectorCommand:
    return EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, np.asarray(position, float), np.asarray(orientation, float))


def stream_until(client, commands, done, timeout: float, rate: float = 100.0) -> bool:
    """Send ``commands`` at ``rate``, as an operator streams them, until ``done()`` (True) or
    ``timeout`` seconds (False)."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        client.send_effectors(commands)
        if done():
            return True
        time.sleep(1.0 / rate)
    return False


def hand(reference):
    return next(e for e in reference.effectors if e.name == "left_hand")


def test_references_follow_commands_and_every_one_is_feasible(stack):
    stack.robot()
    stack.adapter()
    client = stack.client("alice")
    status = stack.wait_ready(client)
    assert client.acquire(timeout=5.0)
    recorder = stack.recorder()
    joint_states = []
    joints_sub = client.session.declare_subscriber(
        stack.keys.joints_state, lambda sample: joint_states.append(JointState.decode(sample.payload.to_bytes()))
    )
    start = status.effector("left_hand")
    target = start.position + np.array([0.10, 0.0, 0.10])

    def arrived() -> bool:
        # The robot's hand went to the command, the filtered target in the references reached it,
        # and the robot has stopped there (no joint moved 0.1 mrad over its last 50 references).
        status, references = client.latest_status(), recorder.snapshot()
        if status is None or len(references) < 50:
            return False
        latest, earlier = references[-1][1], references[-50][1]
        return (
            np.linalg.norm(hand(latest).target_position - target) < 1e-3
            and np.linalg.norm(status.effector("left_hand").position - target) < 0.01
            and np.max(np.abs(latest.joint_positions_ahead - earlier.joint_positions_ahead)) < 1e-4
        )

    # The filters take the hand there in about a second at 500 Hz: as long as this machine needs.
    assert stream_until(client, [hand_command(target, start.orientation)], arrived, timeout=60.0)
    status = client.latest_status()
    assert status.state == "running" and status.lease_holder == "alice"
    references = recorder.snapshot()
    # The robot streamed through the whole run, at whatever rate this machine let it tick, and
    # most of it arrived: the reference key drops rather than blocks (a late reference is
    # worthless), so a subscriber starved by a busy machine loses some (6 % seen beside -n 2,
    # 27 % beside two CPU hogs as well).
    seqs = [reference.header.seq for _, reference in references]
    assert len(references) > 200 and len(references) >= 0.5 * (seqs[-1] - seqs[0] + 1)
    assert np.linalg.norm(hand(references[-1][1]).target_position - target) < 1e-3
    stack.assert_feasible(references, TALOS)  # every reference received
    # The adapter (kinematic) measured what it was told: its last state is one of the references
    # it was sent, not necessarily the last (run 180, a loaded machine: the state was a few ticks
    # behind a robot still settling, 5.6 mrad from the last reference).
    joints_sub.undeclare()
    assert len(joint_states) > 100
    told = min(np.max(np.abs(joint_states[-1].positions - r.joint_positions_ahead)) for _, r in references)
    assert told < 1e-3
    info = client.info()
    assert info["preset"] == "talos" and len(info["joint_names"]) == 28
    assert stack.processes[1].alive()


def test_a_second_operator_is_refused_the_lease_and_its_commands_rejected(stack):
    stack.robot()
    alice, bob = stack.client("alice"), stack.client("bob")
    stack.wait_ready(alice)
    status = stack.wait_ready(bob)  # bob's session too has found the robot's queryables
    assert alice.acquire(timeout=5.0)
    reply = bob.request_control(0)
    assert reply is not None and not reply.granted and "alice" in reply.reason
    bob.send_effectors([hand_command(status.effector("left_hand").position, status.effector("left_hand").orientation)])
    assert rejected(bob, "from bob: not the lease holder (alice)")
    alice.release()
    assert bob.acquire(timeout=3.0)


def test_malformed_stale_and_out_of_order_commands_are_rejected_and_the_rate_is_kept(stack):
    stack.robot(*REALTIME_ROBOT)
    client = stack.client("alice")
    status = stack.wait_ready(client)
    assert client.acquire(timeout=5.0)
    session, key = client.session, stack.keys.cmd_effectors
    pose = status.effector("left_hand")
    t0, ticks0 = time.monotonic(), status.ticks

    def send(commands, seq=None, stamp=None, sender="alice"):
        header = client.sequencer.header(Kind.EFFECTOR_COMMANDS)
        header = Header(Kind.EFFECTOR_COMMANDS, seq or header.seq, stamp or header.stamp, sender, client.sequencer.lease)
        session.put(key, EffectorCommands(header, commands).encode())

    cases = {
        "garbage": lambda: session.put(key, b"\x00\x01garbage"),
        "truncated": lambda: session.put(key, EffectorCommands(client.sequencer.header(Kind.EFFECTOR_COMMANDS), [hand_command(pose.position, pose.orientation)]).encode()[:-5]),
        "nan": lambda: send([hand_command([np.nan, 0.0, 1.0], pose.orientation)]),
        "quaternion": lambda: send([hand_command(pose.position, [0.0, 0.0, 0.5, 0.5])]),
        "absurd": lambda: send([hand_command([1e4, 0.0, 0.0], pose.orientation)]),
        "unknown": lambda: send([EffectorCommand("tail", PoseMode.ABSOLUTE, False, pose.position, pose.orientation)]),
        "stale": lambda: send([hand_command(pose.position, pose.orientation)], stamp=time.time() - 5.0),
        "wrong kind": lambda: session.put(key, ContactCommand(client.sequencer.header(Kind.CONTACT_COMMAND), "left_hand", ContactAction.ENABLE).encode()),
    }
    expected = {
        "garbage": "malformed cmd/effectors", "truncated": "invalid cmd/effectors: truncated",
        "nan": "position is not finite", "quaternion": "norm 0.7071", "absurd": "is absurd",
        "unknown": "unknown effector 'tail'", "stale": "from alice: stale (50", "wrong kind": "expected EFFECTOR_COMMANDS",
    }
    seen: list[str] = []
    recorder = stack.recorder()
    # One at a time, each until its reason is reported: a holder's next command supersedes one
    # the loop has not taken yet (the inbox keeps the newest), and a busy machine delays the loop.
    for name, action in cases.items():
        action()
        assert rejected(client, expected[name], seen=seen), f"{name}: {expected[name]!r} not in {seen}"
    # Out of order: a valid command, applied (its seq in a reference), then an older one.
    send([hand_command(pose.position, pose.orientation)], seq=1000)
    assert wait_until(lambda: any(r.command_seq == 1000 for _, r in recorder.snapshot()), 20.0)
    send([hand_command(pose.position, pose.orientation)], seq=999)
    assert rejected(client, "out of order (seq 999 after 1000)", seen=seen), seen
    status = client.latest_status()
    rate = (status.ticks - ticks0) / (time.monotonic() - t0)
    # The loop kept ticking (a wide bound: the machine's load is not the service's doing).
    assert rate > 0.8 * 500 and status.state in ("running", "frozen")
    assert stack.processes[0].alive()


def test_killing_the_operator_freezes_the_targets_within_the_lease_time(stack, tmp_path):
    stack.robot()
    client = stack.client("observer")
    stack.wait_ready(client)
    scenario = tmp_path / "sweep.toml"
    scenario.write_text(
        'robot = "talos"\nduration = 60.0\n'
        '[[events]]\nt = 0.2\neffector = "left_hand"\noffset = [0.35, 0.0, 0.25]\n'
    )
    operator = stack.operator(scenario, "op-kill")
    assert stack.wait_until(lambda: (s := client.latest_status()) is not None and s.state == "running", 20.0), stack.processes[1].log()
    recorder = stack.recorder()

    def spread(count: int) -> float:
        """How far the hand's target moved over the last ``count`` references."""
        targets = [hand(r).target_position for _, r in recorder.snapshot()[-count:]]
        return float(np.linalg.norm(targets[-1] - targets[0])) if len(targets) == count else float("nan")

    assert stack.wait_until(lambda: spread(50) > 1e-3, 20.0)  # the hand is on its way (0.2 m/s)
    operator.stop(signal.SIGKILL)
    assert stack.wait_until(lambda: client.latest_status().state == "frozen", 10.0)
    events: list[str] = []

    def heard(*needles: str) -> bool:
        events.extend(client.drain_events())
        return all(any(needle in e for e in events) for needle in needles)

    # Frozen by whichever comes first: the lease time of silence on the robot's clock, or the
    # operator's liveliness token vanishing with its session.
    assert stack.wait_until(lambda: heard("operator op-kill lost", "targets frozen"), 10.0), events
    # The filters bring the target to rest where the hand is.
    assert stack.wait_until(lambda: spread(100) < 1e-4, 20.0)


def test_restarting_the_robot_service_lets_the_operator_recover(stack, tmp_path):
    stack.robot(name="robot-1")
    client = stack.client("observer")
    stack.wait_ready(client)
    scenario = tmp_path / "hold.toml"
    scenario.write_text('robot = "talos"\nduration = 60.0\n[[events]]\nt = 0.2\neffector = "right_hand"\noffset = [0.05, 0.0, 0.05]\n')
    stack.operator(scenario, "op-restart")
    assert stack.wait_until(lambda: (s := client.latest_status()) and s.lease_holder == "op-restart" and s.state == "running", 20.0)
    stack.processes[0].stop(signal.SIGTERM)
    assert json.loads((tmp_path / "robot-1.json").read_text())["faults"] == 0
    client.status = None
    stack.robot(name="robot-2")
    assert stack.wait_until(lambda: (s := client.latest_status()) is not None and s.lease_holder == "op-restart", 30.0)
    assert stack.wait_until(lambda: client.latest_status().state == "running", 5.0)


def test_a_measured_wrench_on_a_free_hand_moves_it_by_admittance(stack):
    from seiko.protocol import Sequencer, Wrench, WrenchFrame

    stack.robot()
    client = stack.client("sensor")
    status = stack.wait_ready(client)
    start = status.effector("right_hand").position
    sensor = Sequencer("ft-sensor")
    key = stack.keys.wrench("right_hand")
    # No operator at all: admittance works on its own (a person guiding the robot).
    end = time.monotonic() + 3.0
    while time.monotonic() < end:
        client.session.put(key, Wrench(sensor.header(Kind.WRENCH), WrenchFrame.WORLD, np.array([0.0, 0.0, 30.0, 0, 0, 0])).encode())
        time.sleep(0.01)
    risen = client.latest_status().effector("right_hand").position[2] - start[2]
    assert risen > 0.03  # 0.003 (m/s)/N x 20 N for ~2 s after the fade-in
    client.session.put(stack.keys.wrench("tail"), Wrench(sensor.header(Kind.WRENCH), WrenchFrame.WORLD, np.zeros(6)).encode())
    assert rejected(client, "wrench for unknown effector 'tail'")
    # The push stopped: so does the hand (moves less than 2 mm over a second of robot time).
    heights: list[tuple[float, float]] = []

    def at_rest() -> bool:
        status = client.latest_status()
        heights.append((status.header.stamp, status.effector("right_hand").position[2]))
        recent = [z for t, z in heights if t > heights[-1][0] - 1.0]
        return heights[-1][0] - heights[0][0] > 1.0 and max(recent) - min(recent) < 2e-3

    assert wait_until(at_rest, 30.0, period=0.05), heights[-20:]


def test_a_pose_command_for_a_contact_is_rejected_and_never_moves_it_after_release(stack):
    """Over Zenoh as offline: a Go2 foot commanded 10 cm up while it is a contact gets a
    rejection with its reason, and once released it does not lift by itself."""
    stack.robot(preset="go2")
    client = stack.client("alice")
    status = stack.wait_ready(client)
    assert client.acquire(timeout=5.0)
    foot = status.effector("rf_foot")
    up = EffectorCommand("rf_foot", PoseMode.ABSOLUTE, False, foot.position + [0.0, 0.0, 0.10], foot.orientation)

    def refused() -> bool:
        client.send_effectors([up])
        return any("rf_foot is a contact" in reason for reason, _ in client.drain_rejections())

    assert stack.wait_until(refused, timeout=10.0, period=0.01)
    client.send_contact("rf_foot", "disable")

    def released() -> bool:
        client.send_effectors([])  # the operator is alive, commanding nothing
        return client.latest_status().effector("rf_foot").phase is ContactPhase.DISABLED

    assert stack.wait_until(released, timeout=30.0, period=0.01)
    ticks = client.latest_status().ticks
    assert stack.wait_until(lambda: client.send_effectors([]) or client.latest_status().ticks - ticks > 1000,
                            timeout=30.0, period=0.01)  # two seconds of the robot's time
    moved = client.latest_status().effector("rf_foot").position - foot.position
    assert np.linalg.norm(moved) < 5e-3, moved
