"""The robot service against hostile and broken clients over Zenoh (separate processes).

Each "why" of the hardening, as a client written from docs/protocol.md would try it: huge
wrenches, a ghost holding the lease, a forged name, stamps that are not times, a flood, made-up
reasons by the hundred, garbage joint states. Whatever arrives, the legitimate operator keeps
control, every published reference is finite and moves no joint faster than its limit.
"""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import zenoh
import harness
from harness import Stack
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seiko.contact import ContactAction, ContactPhase
from seiko.preset import load_preset
from seiko.protocol import (
    ContactCommand,
    ControlAction,
    ControlReply,
    ControlRequest,
    EffectorCommand,
    EffectorCommands,
    Header,
    JointState,
    Kind,
    PoseMode,
    Reference,
    Wrench,
    WrenchFrame,
)
from seiko.services.operator.client import OperatorClient
from seiko.services.robot.service import RobotConfig, RobotService
from seiko.services.session import zenoh_config

pytestmark = pytest.mark.integration
TALOS = load_preset("talos")
RATE = 500.0
DT = 1.0 / RATE
V_MAX = TALOS.robot().limits.velocity


def robot_time(client: OperatorClient) -> float:
    status = client.latest_status()
    return status.ticks / RATE if status is not None else 0.0


def raw_header(kind: Kind, sender: str = "mallory", seq: int = 1, stamp: float | None = None, lease: int = 0) -> Header:
    return Header(kind, seq, time.time() if stamp is None else stamp, sender, lease)


def hand_command(position, orientation) -> EffectorCommand:
    return EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, np.asarray(position, float), np.asarray(orientation, float))


def assert_moves_the_hand(stack: Stack, client: OperatorClient, context: str = "", seconds: float = 1.0, offset=(0.0, 0.0, 0.05)) -> None:
    """Acquire, command the left hand 5 cm away: it moves 1 cm within ``seconds`` of robot time
    from the first status that shows the robot running on this lease's commands. (Before that
    status, the commands are still on their way: a starved test process, not the robot; the
    acquire may take as long as the operator's own 15 s wait for a reply.)"""
    assert client.acquire(timeout=15.0), f"the lease was not granted again {context}"
    status = client.latest_status()
    start = status.effector("left_hand")
    command = [hand_command(start.position + np.asarray(offset), start.orientation)]
    began = None

    def on_this_lease(now) -> bool:
        return now.header.stamp > client.lease_stamp and now.lease_holder == client.identity and now.state == "running"

    def moved() -> bool:
        nonlocal began
        client.send_effectors(command)
        now = client.latest_status()
        if began is None and on_this_lease(now):
            began = robot_time(client)
        return np.linalg.norm(now.effector("left_hand").position - start.position) > 0.01 or (
            began is not None and robot_time(client) - began > seconds
        )

    stack.wait_until(moved, timeout=30.0, period=0.01)
    final = client.latest_status()
    travel = np.linalg.norm(final.effector("left_hand").position - start.position)
    client.release()
    assert travel > 0.01, (
        f"the hand moved {travel * 1e3:.1f} mm {context} ("
        + (f"in {seconds} s of robot time from the first status running on the lease" if began is not None
           else f"no status running on the lease within 30 s; the last: {final.state}, holder {final.lease_holder!r}")
        + ")"
    )


def assert_references_sound(references) -> None:
    """Finite, and no joint stepping faster than its velocity limit (held ones included)."""
    previous = None
    for _, reference in references:
        assert np.all(np.isfinite(reference.q)) and np.all(np.isfinite(reference.tau))
        assert np.isfinite(reference.command_stamp)
        if previous is not None:
            gap = reference.header.seq - previous.header.seq
            step = np.abs(reference.q[7:] - previous.q[7:])
            assert np.all(step <= V_MAX * DT * gap * 1.01 + 1e-9), (
                f"a joint moved {np.max(step / (V_MAX * DT * gap)):.2f} x v_max dt between references "
                f"{previous.header.seq} and {reference.header.seq}"
            )
        previous = reference


def rejected(client: OperatorClient, *fragments: str) -> bool:
    """``harness.rejected`` within 5 s: these reasons come on the next status or two."""
    return harness.rejected(client, *fragments, timeout=5.0)


def test_huge_wrenches_are_rejected_and_never_disable_the_robot(stack):
    """30 wrenches of 1e308 N on a hand (no lease needed for a sensor key) used to put NaN into
    the pose filter and hold the robot until restart."""
    stack.robot()
    alice = stack.client("alice")
    stack.wait_ready(alice)
    recorder = stack.recorder()
    session = alice.session
    for i in range(30):
        wrench = np.full(6, 1e308 if i % 2 else 5e3)  # absurd, and beyond the preset's 2700 N
        session.put(stack.keys.wrench("left_hand"), Wrench(raw_header(Kind.WRENCH, "sensor", i + 1), WrenchFrame.WORLD, wrench).encode())
        time.sleep(0.005)
    assert rejected(alice, "wrench component above", "wrench beyond 2700 N")
    assert_moves_the_hand(stack, alice)
    assert alice.latest_status().state in ("running", "frozen")
    assert_references_sound(recorder.snapshot())


def test_a_client_without_a_liveliness_token_is_refused_the_lease(stack):
    """A ghost acquiring without declaring alive/operator/<name>, then vanishing, kept the lease."""
    stack.robot()
    alice = stack.client("alice")
    stack.wait_ready(alice)
    ghost_session = stack.session()
    request = ControlRequest(raw_header(Kind.CONTROL_REQUEST, "ghost"), ControlAction.ACQUIRE)
    replies = [ControlReply.decode(r.ok.payload.to_bytes()) for r in ghost_session.get(stack.keys.control, payload=request.encode(), timeout=2.0) if r.ok]
    assert replies and not replies[0].granted and "liveliness" in replies[0].reason and replies[0].lease == 0
    assert_moves_the_hand(stack, alice)


def test_the_holders_name_without_its_token_commands_nothing(stack):
    """A command or a release forged with the holder's name is refused; a forged seq of 2^64−1
    does not lock the real operator out."""
    stack.robot()
    alice = stack.client("alice")
    status = stack.wait_ready(alice)
    assert alice.acquire(timeout=5.0)
    session, keys = stack.session(), stack.keys
    hand = status.effector("left_hand")
    forged = EffectorCommands(raw_header(Kind.EFFECTOR_COMMANDS, "alice", 2**64 - 1), [hand_command(hand.position + [0.3, 0, 0], hand.orientation)])
    session.put(keys.cmd_effectors, forged.encode())
    assert rejected(alice, "cmd/effectors from alice: wrong lease token")
    release = ControlRequest(raw_header(Kind.CONTROL_REQUEST, "alice", 7), ControlAction.RELEASE)
    replies = [ControlReply.decode(r.ok.payload.to_bytes()) for r in session.get(keys.control, payload=release.encode(), timeout=2.0) if r.ok]
    assert replies and not replies[0].granted and replies[0].holder == "alice"
    guessed = ContactCommand(raw_header(Kind.CONTACT_COMMAND, "alice", 2**64 - 1, lease=12345), "right_foot", ContactAction.DISABLE)
    session.put(keys.cmd_contacts, guessed.encode())
    assert rejected(alice, "cmd/contacts from alice: wrong lease token")
    assert alice.latest_status().effector("right_foot").phase is not ContactPhase.DISABLING
    alice.holding_lease = False  # so that assert_moves_the_hand asks again: the same token comes back
    assert_moves_the_hand(stack, alice)


@pytest.mark.parametrize("stamp, fragment", [
    (float("nan"), "not a time"), (float("inf"), "not a time"), (1e12, "in the future"), (1.0, "stale"),
])
def test_stamps_that_are_not_times_or_from_the_future_are_rejected(stack, stamp, fragment):
    stack.robot()
    alice = stack.client("alice")
    status = stack.wait_ready(alice)
    assert alice.acquire(timeout=5.0)
    recorder = stack.recorder()
    hand = status.effector("left_hand")
    header = alice.sequencer.header(Kind.EFFECTOR_COMMANDS)
    header.stamp = stamp
    alice.session.put(stack.keys.cmd_effectors, EffectorCommands(header, [hand_command(hand.position, hand.orientation)]).encode())
    assert rejected(alice, fragment)
    assert_moves_the_hand(stack, alice)
    assert_references_sound(recorder.snapshot())
    stack.processes[0].stop()
    summary = json.loads((stack.tmp / "robot.json").read_text(), parse_constant=_not_json)  # no NaN
    assert np.isfinite(summary["command_age_at_tick_ms"][1])


def _not_json(constant: str):
    raise ValueError(f"{constant} is not JSON")


def test_a_flood_from_another_client_neither_slows_the_loop_nor_delays_the_holder(stack):
    """20 000 commands from a non-holder in about a second: the loop keeps 90 % of its rate and
    the holder's commands come back in a reference less than 10 ms later (p90) than during the
    very same flood sent to a key nobody listens to — the flooding process takes a core of this
    machine either way; what is compared is what the flood costs the robot (in the best of up to
    three trials: see below)."""
    stack.robot(*harness.REALTIME_ROBOT)
    alice = stack.client("alice")
    status = stack.wait_ready(alice)
    assert alice.acquire(timeout=5.0)
    hand = status.effector("left_hand")
    command = [hand_command(hand.position, hand.orientation)]
    returned: dict[int, float] = {}  # command seq -> its round trip (s), send stamp to the reference

    def on_reference(sample) -> None:
        reference = Reference.decode(sample.payload.to_bytes())
        if reference.command_seq and reference.command_seq not in returned:
            returned[reference.command_seq] = time.time() - reference.command_stamp

    subscriber = alice.session.declare_subscriber(stack.keys.reference, on_reference)

    def measure(seconds: float, flood=None) -> tuple[float, list[float]]:
        """Stream alice's commands for ``seconds`` (or while ``flood`` runs): the loop rate (Hz)
        and the round trips of the commands sent meanwhile."""
        first, ticks0, t0 = alice.sequencer.seq + 1, alice.latest_status().ticks, time.monotonic()
        while time.monotonic() - t0 < seconds and (flood is None or flood.poll() is None):
            alice.send_effectors(command)
            time.sleep(0.01)
        last = alice.sequencer.seq
        Stack.wait_until(lambda: alice.latest_status().ticks > ticks0 + 1, 5.0)
        rate = (alice.latest_status().ticks - ticks0) / (time.monotonic() - t0)
        return rate, [returned[seq] for seq in range(first, last + 1) if seq in returned]

    def flooded(key: str) -> tuple[float, list[float], int]:
        flood = subprocess.Popen(
            [sys.executable, str(Path(__file__).with_name("flood_operator.py")), stack.endpoint, "mallory", "20000", "1.0",
             json.dumps(hand.position.tolist()), json.dumps(hand.orientation.tolist()), key],
            stdout=subprocess.PIPE, text=True,
        )
        rate, trips = measure(30.0, flood)
        return rate, trips, int(flood.communicate(timeout=60)[0].split()[0])

    # Baseline, flood, baseline again: a load that comes or goes on this machine meanwhile
    # moves one of the baselines with it, and the flood is judged against the kinder of the two.
    # A load that comes and goes within the triple (the other worker's physics test starting;
    # run 91: p90 32 ms, then 126 ms) can still make one triple fail: up to three are tried. A
    # delay the flood itself causes shows in every one of them.
    elsewhere = f"{stack.keys.prefix}/nobody/listens"
    trials = []
    for _ in range(3):
        rate_before, before, _ = flooded(elsewhere)
        flood_rate, during, sent = flooded(stack.keys.cmd_effectors)
        rate_after, after, _ = flooded(elsewhere)
        # p90 of ~100 round trips: one scheduling hiccup of a busy machine does not decide it, a
        # delay the flood causes to many of the holder's commands does.
        base_rate = min(rate_before, rate_after)
        # (A baseline whose round trips a starved test process did not see is left out, not a failure.)
        baselines = [np.percentile(trips, 90) for trips in (before, after) if len(trips) >= 20]
        assert baselines, f"no baseline: {len(before)} and {len(after)} round trips seen"
        p90_before, p90_during = max(baselines), np.percentile(during, 90)
        assert sent == 20000 and len(during) >= 50
        trials.append(f"loop {base_rate:.0f} Hz with the flood elsewhere, {flood_rate:.0f} Hz with it on "
                      f"cmd/effectors; the holder's round trip p90 {p90_before * 1e3:.1f} ms, then {p90_during * 1e3:.1f} ms")
        if flood_rate >= 0.9 * base_rate and p90_during < p90_before + 0.010:
            break
    else:
        pytest.fail("the flood slowed the loop or delayed the holder in three trials out of three:\n" + "\n".join(trials))
    subscriber.undeclare()
    print("\n" + "\n".join(trials))
    assert rejected(alice, "cmd/effectors from mallory: not the lease holder (alice)")
    status = alice.latest_status()
    assert status.state == "running" and status.lease_holder == "alice"


def test_every_rejection_is_counted_under_its_reason(stack):
    """300 commands from 150 made-up senders: the status carries counts (no reason lost beyond
    its cap, the rest counted as "other"), and they add up to what was sent."""
    stack.robot()
    observer = stack.client("observer")
    stack.wait_ready(observer)
    session = stack.session()
    for i in range(300):
        header = raw_header(Kind.CONTACT_COMMAND, f"stranger-{i % 150}", i + 1)
        session.put(stack.keys.cmd_contacts, ContactCommand(header, "left_hand", ContactAction.ENABLE).encode())
    counted: dict[str, int] = {}

    def all_counted() -> bool:
        for reason, count in observer.drain_rejections():
            counted[reason] = counted.get(reason, 0) + count
        return sum(n for reason, n in counted.items() if "stranger" in reason or "other" in reason) >= 300

    assert Stack.wait_until(all_counted, timeout=10.0), counted
    assert sum(n for reason, n in counted.items() if "stranger" in reason or "other" in reason) == 300
    assert sum("stranger" in reason for reason in counted) >= 60  # most reasons by name, the rest as "other"


def test_garbage_joint_states_zero_quaternions_and_malformed_control_requests_get_reasons(stack):
    stack.robot()
    alice = stack.client("alice")
    status = stack.wait_ready(alice)
    session, keys = stack.session(), stack.keys
    nj = len(alice.info()["joint_names"])
    for positions, fragment in ((np.zeros(3), "has 3 joints"), (np.full(nj, 50.0), "outside its range")):
        session.put(keys.joints_state, JointState(raw_header(Kind.JOINT_STATE, "adapter/x"), positions, np.zeros(0), np.zeros(0)).encode())
        assert rejected(alice, fragment)
    assert alice.acquire(timeout=5.0)
    zero = EffectorCommand("left_hand", PoseMode.NONE, False, np.zeros(3), np.zeros(4), np.array([0.05, 0.0, 0.0]))
    alice.send_effectors([zero])
    assert rejected(alice, "orientation quaternion has norm 0.0000")
    replies = list(session.get(keys.control, payload=b"\x02\x07garbage", timeout=2.0))
    assert replies and replies[0].ok is not None, "a malformed request gets a reply, not a Zenoh error"
    reply = ControlReply.decode(replies[0].ok.payload.to_bytes())
    assert not reply.granted and "malformed control request" in reply.reason and reply.holder == "alice"
    assert status is not None and stack.processes[0].alive()


# --- any message sequence: the robot can never be bricked -------------------------------------------


@pytest.fixture(scope="module")
def shared_stack(tmp_path_factory):
    stack = Stack(tmp_path_factory.mktemp("hostile"))
    try:  # a setup that fails (a robot slow to come up) must not leave its processes running
        stack.robot()
        client = stack.client("alice")
        stack.wait_ready(client)
        assert stack.wait_until(lambda: robot_time(client) > 2.5, timeout=60)  # past the start-up fade-in
        stack.references = stack.recorder()
        yield stack, client
    finally:
        stack.close()


ATTACKS = st.one_of(
    st.tuples(st.just("wrench"), st.sampled_from(["left_hand", "right_foot", "tail"]),
              st.sampled_from([1e308, -1e300, 5e3, 40.0, float("nan")])),
    st.tuples(st.just("stamp"), st.sampled_from(["cmd/effectors", "cmd/contacts"]),
              st.sampled_from([float("nan"), float("inf"), 1e12, 0.0, -1e9])),
    st.tuples(st.just("forge"), st.sampled_from(["cmd/effectors", "cmd/contacts", "release"]),
              st.sampled_from([2**64 - 1, 1, 0])),
    st.tuples(st.just("ghost"), st.sampled_from(["ghost", "alice", ""]), st.just(0)),
    st.tuples(st.just("bytes"), st.sampled_from(["cmd/effectors", "cmd/contacts", "joints/state", "wrench/left_hand", "cmd/base_wrench"]),
              st.binary(max_size=64)),
    st.tuples(st.just("joints"), st.sampled_from([3, 28]), st.sampled_from([0.0, 50.0, float("nan")])),
    st.tuples(st.just("flood"), st.just("cmd/effectors"), st.integers(100, 2000)),
)


def attack(stack: Stack, session, kind: str, target, value) -> None:
    keys, put = stack.keys, session.put
    quaternion = np.array([0.0, 0.0, 0.0, 1.0])
    if kind == "wrench":
        payload = Wrench(raw_header(Kind.WRENCH), WrenchFrame.WORLD, np.full(6, 1.0)).encode()
        put(keys.wrench(target), payload.replace(np.full(6, 1.0).tobytes(), np.full(6, value).tobytes()))
    elif kind == "stamp":
        header = raw_header(Kind.EFFECTOR_COMMANDS if target == "cmd/effectors" else Kind.CONTACT_COMMAND, "alice", 2, stamp=value)
        message = (EffectorCommands(header, [hand_command([0.4, 0.3, 1.0], quaternion)]) if target == "cmd/effectors"
                   else ContactCommand(header, "right_foot", ContactAction.DISABLE))
        put(f"{keys.prefix}/{target}", message.encode())
    elif kind == "forge":
        if target == "release":
            request = ControlRequest(raw_header(Kind.CONTROL_REQUEST, "alice", 3, lease=value), ControlAction.RELEASE)
            list(session.get(keys.control, payload=request.encode(), timeout=1.0))
        elif target == "cmd/effectors":
            put(keys.cmd_effectors, EffectorCommands(raw_header(Kind.EFFECTOR_COMMANDS, "alice", value or 1, lease=value),
                                                     [hand_command([0.0, 0.0, 2.0], quaternion)]).encode())
        else:
            put(keys.cmd_contacts, ContactCommand(raw_header(Kind.CONTACT_COMMAND, "alice", value or 1, lease=value),
                                                  "left_foot", ContactAction.DISABLE).encode())
    elif kind == "ghost":
        request = ControlRequest(raw_header(Kind.CONTROL_REQUEST, target), ControlAction.ACQUIRE)
        list(session.get(keys.control, payload=request.encode(), timeout=1.0))
    elif kind == "bytes":
        put(f"{keys.prefix}/{target}", bytes(value))
    elif kind == "joints":
        put(keys.joints_state, JointState(raw_header(Kind.JOINT_STATE), np.full(target, value), np.zeros(0), np.zeros(0)).encode())
    elif kind == "flood":
        message = EffectorCommands(raw_header(Kind.EFFECTOR_COMMANDS, "mallory"), [hand_command([0.4, 0.3, 1.0], quaternion)]).encode()
        for _ in range(value):
            put(keys.cmd_effectors, message)


@settings(max_examples=12, deadline=None, derandomize=True, suppress_health_check=list(HealthCheck))
@given(st.lists(ATTACKS, min_size=1, max_size=6))
def test_after_any_message_sequence_the_operator_regains_control(shared_stack, attacks):
    stack, alice = shared_stack
    session = stack.session()
    for kind, target, value in attacks:
        attack(stack, session, kind, target, value)
    assert_moves_the_hand(stack, alice, f"after {attacks}")
    assert_references_sound(stack.references.snapshot())
    assert stack.processes[0].alive()


def test_after_held_references_the_next_one_follows_on_from_them(stack):
    """A fault holds the last feasible reference; SEIKO must not have moved on meanwhile, or the
    first fresh reference jumps (a joint moved 1.6 x v_max·dt). In-process service on a real
    Zenoh session, its feasibility check made to fail for 25 ticks while the hand moves fast."""
    config = zenoh_config(listen=(stack.endpoint,))
    service = RobotService(RobotConfig(robot_id="robot", init_timeout=0.0), zenoh.open(zenoh.Config.from_json5(json.dumps(config))), TALOS)
    alice = stack.client("alice")
    recorder = stack.recorder()
    service.initialize()
    assert Stack.wait_until(lambda: alice.info(timeout=0.5) is not None, 10.0)  # it answers
    assert alice.acquire(timeout=5.0)
    position, rotation = service.retargeter.effector_pose("left_hand")
    command = [hand_command(position + [0.0, 0.2, 0.3], pin.Quaternion(rotation).coeffs())]

    def run(ticks: int) -> None:
        for _ in range(ticks):
            alice.send_effectors(command)
            service.tick(DT)
            time.sleep(0.0005)  # the command reaches the service's inbox

    run(1500)  # past the fade-in, the hand well under way
    real_check = service.checker.check
    failures = iter(range(25))

    def failing_check(*args, **kwargs):
        report = real_check(*args, **kwargs)
        if next(failures, None) is not None:
            return dataclasses.replace(report, feasible=False, violations=["injected for the test"])
        return report

    service.checker.check = failing_check
    run(100)
    service.close()
    service.session.close()
    assert service.infeasible == 25
    last = service.sequencers[Kind.REFERENCE].seq
    # The reference key drops rather than blocks under load, so the last one may never come:
    # wait for it a while, then ask for nearly all of them.
    Stack.wait_until(lambda: recorder.snapshot() and recorder.snapshot()[-1][1].header.seq == last, 5.0)
    references = recorder.snapshot()
    assert len(references) >= 0.8 * last
    assert_references_sound(references)
