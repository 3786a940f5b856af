"""Several operators at once, per effector, over real Zenoh (the bimanual setting: one person
per arm): Talos's two hands driven by alice and bob together; neither commands the other's;
one dies and only its hand freezes; the supervisor takes everything and both freeze.

Every wait is on a condition, with room for a busy machine; motions are checked on the targets
the robot publishes (``reference``), holders and reasons on ``status``. Moments are the robot's
send stamps (this machine's clock), not positions in the recorder's list: on a busy machine the
recorder's callback runs seconds behind the robot.
"""

from __future__ import annotations

import datetime
import signal
import stat
import threading
import time
from collections.abc import Callable

import numpy as np
import pytest
from harness import Stack, rejected, wait_until

from seiko.contact import ContactPhase
from seiko.preset import load_preset
from seiko.protocol import ControlAction, ControlReply, ControlRequest, EffectorCommand, Header, Kind, PoseMode, Status
from seiko.services.operator.client import OperatorClient

pytestmark = pytest.mark.integration
TALOS = load_preset("talos")
READY = 120.0  # s for a robot service to come up on a machine busy with other suites


def command(name: str, position, orientation) -> EffectorCommand:
    return EffectorCommand(name, PoseMode.ABSOLUTE, False, np.asarray(position, float), np.asarray(orientation, float))


def circling(name: str, start, orientation, radius: float = 0.05, omega: float = 2.0) -> Callable[[float], list[EffectorCommand]]:
    """A target going round a circle from ``start`` (0.1 m/s): the hand never stops while driven."""
    start = np.asarray(start, float)
    return lambda t: [command(name, start + radius * np.array([0.0, np.sin(omega * t), 1.0 - np.cos(omega * t)]), orientation)]


class Streamer:
    """Streams each client's commands at 100 Hz from a thread, as an operator station does:
    ``commands[client]`` gives its entries at ``t`` s since the start."""

    def __init__(self) -> None:
        self.commands: dict[OperatorClient, Callable[[float], list[EffectorCommand]]] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self) -> Streamer:
        self._thread.start()
        return self

    def __exit__(self, *_) -> None:
        self._stop.set()
        self._thread.join(5.0)

    def _run(self) -> None:
        start = time.monotonic()
        while not self._stop.wait(0.01):
            t = time.monotonic() - start
            for client, entries in list(self.commands.items()):
                client.send_effectors(entries(t))


def holders(status: Status) -> dict[str, str]:
    return {e.name: e.holder for e in status.effectors}


def near(client: OperatorClient, name: str, goal, tolerance: float = 0.01) -> bool:
    return float(np.linalg.norm(client.latest_status().effector(name).position - goal)) < tolerance


def target(reference, name: str) -> np.ndarray:
    return next(e.target_position for e in reference.effectors if e.name == name)


def targets(recorder, name: str, count: int) -> np.ndarray:
    """The last ``count`` targets of ``name`` received (fewer at the start)."""
    return np.array([target(r, name) for _, r in recorder.snapshot()[-count:]])


def published_since(recorder, name: str, since: float) -> np.ndarray:
    """The targets of ``name`` the robot published from ``since`` (time.time()) on."""
    return np.array([target(r, name) for _, r in recorder.snapshot() if r.header.stamp >= since]).reshape(-1, 3)


def logged_at(log: str, text: str) -> float:
    """The time (``time.time()``) of the first log line with ``text``: its ``asctime``, local, to the ms."""
    line = next(line for line in log.splitlines() if text in line)
    return datetime.datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()


def caught_up(recorder, when: float) -> bool:
    """Whether the recorder has received what the robot published until ``when``."""
    references = recorder.snapshot()
    return bool(references) and references[-1][1].header.stamp >= when


def spread(recorder, name: str, count: int) -> float:
    """How far the target of ``name`` moved over the last ``count`` references (nan: too few)."""
    recent = targets(recorder, name, count)
    return float(np.linalg.norm(recent[-1] - recent[0])) if len(recent) == count else float("nan")


def moving(recorder, name: str) -> bool:
    return spread(recorder, name, 50) > 1e-3  # > 1 cm/s over the last 0.1 s of the robot's time


def at_rest(recorder, name: str) -> bool:
    return spread(recorder, name, 100) < 1e-4


def heard(client: OperatorClient, seen: list[str], *needles: str) -> bool:
    """Whether every needle is in an event the robot reported (``seen`` keeps them across calls)."""
    seen.extend(client.drain_events())
    return all(any(needle in event for event in seen) for needle in needles)


def ask(stack: Stack, client: OperatorClient, effectors: list[str]) -> ControlReply:
    """A control request of ``client`` (with its token) for ``effectors``."""
    request = ControlRequest(client.sequencer.header(Kind.CONTROL_REQUEST), ControlAction.ACQUIRE, effectors)
    for reply in client.session.get(stack.keys.control, payload=request.encode(), timeout=10.0):
        if reply.ok is not None:
            return ControlReply.decode(reply.ok.payload.to_bytes())
    raise AssertionError("no control reply")


def nothing(t: float) -> list[EffectorCommand]:
    return []  # alive, commanding nothing: what keeps a lease while an operator does not move


def acquire(streamer: Streamer, client: OperatorClient) -> None:
    """Acquire while already streaming (empty commands), so that the first command follows the
    grant at once: a busy machine may delay what the test does next by seconds."""
    streamer.commands[client] = nothing
    assert client.acquire(timeout=20.0)


def two_operators(stack: Stack, streamer: Streamer) -> tuple[OperatorClient, OperatorClient, Status]:
    alice, bob = stack.client("alice", ["left_hand"]), stack.client("bob", ["right_hand"])
    stack.wait_ready(alice, READY)
    status = stack.wait_ready(bob, READY)
    acquire(streamer, alice)
    acquire(streamer, bob)
    assert alice.effectors == ["left_hand"] and bob.effectors == ["right_hand"] and alice.sequencer.lease != bob.sequencer.lease
    return alice, bob, status


def test_two_operators_drive_one_hand_each_and_neither_commands_the_others(stack):
    stack.robot()
    recorder = stack.recorder()
    events: list[str] = []
    with Streamer() as streamer:
        alice, bob, status = two_operators(stack, streamer)
        left, right = status.effector("left_hand"), status.effector("right_hand")
        left_goal, right_goal = left.position + [0.05, 0.0, 0.08], right.position + [0.05, 0.0, 0.08]
        streamer.commands[alice] = lambda t: [command("left_hand", left_goal, left.orientation)]
        streamer.commands[bob] = lambda t: [command("right_hand", right_goal, right.orientation)]
        assert stack.wait_until(lambda: near(alice, "left_hand", left_goal) and near(bob, "right_hand", right_goal), 60.0)
        status = alice.latest_status()
        assert holders(status) == {"left_foot": "", "right_foot": "", "left_hand": "alice", "right_hand": "bob"}
        assert status.lease_holder == "alice, bob" and status.state == "running"
        assert stack.wait_until(lambda: heard(alice, events, "lease: left_hand granted to operator alice",
                                              "lease: right_hand granted to operator bob"), 10.0), events

        # Bob reaches for the left hand: that entry is refused, his own one still applies.
        grab = left.position + [0.0, 0.10, 0.0]
        streamer.commands[bob] = lambda t: [command("right_hand", right_goal, right.orientation),
                                            command("left_hand", grab, left.orientation)]
        assert rejected(bob, "cmd/effectors from bob: left_hand is held by operator alice")
        bob.send_contact("left_hand", "enable")
        assert rejected(bob, "cmd/contacts from bob: left_hand is held by operator alice")
        reply = ask(stack, bob, ["left_hand"])
        assert not reply.granted and "left_hand held by operator alice" in reply.reason and reply.effectors == ["right_hand"]
        attempt = time.time()  # bob has been reaching for it since before this
        assert stack.wait_until(lambda: caught_up(recorder, attempt + 1.0), 60.0)
    left_targets = published_since(recorder, "left_hand", attempt)
    # A second of what the robot published (~500 at full rate), of which a subscriber starved by a
    # busy machine gets what the key does not drop (12 % seen in another test beside two hogs).
    assert len(left_targets) > 20
    assert np.max(np.linalg.norm(left_targets - left_goal, axis=1)) < 5e-3  # alice's goal, never bob's
    assert near(bob, "right_hand", right_goal)
    assert alice.latest_status().effector("left_hand").phase is ContactPhase.DISABLED
    stack.assert_feasible(recorder.snapshot(), TALOS)
    log = stack.processes[0].log()
    assert "lease: left_hand granted to operator alice" in log and "lease: right_hand granted to operator bob" in log


def test_when_one_operator_dies_only_its_hand_freezes(stack, tmp_path):
    """Bob, an operator process driving the right hand back and forth, is killed mid-motion:
    his hand stops where it was going through; alice's keeps following her."""
    stack.robot()
    alice = stack.client("alice", ["left_hand"])
    status = stack.wait_ready(alice, READY)
    right = status.effector("right_hand").position
    there, back = right + [0.08, 0.0, 0.08], right + [0.0, -0.04, 0.0]
    events = "".join(
        f'[[events]]\nt = {0.2 + 0.8 * i:.1f}\neffector = "right_hand"\nposition = {(there if i % 2 == 0 else back).tolist()}\n'
        for i in range(150)
    )
    scenario = tmp_path / "back_and_forth.toml"
    scenario.write_text(f'robot = "talos"\nduration = 120.0\n{events}')
    recorder = stack.recorder()
    left = status.effector("left_hand")
    seen: list[str] = []
    # Bob first: a process start is the heaviest moment of the test, alice's stream is spared it.
    bob = stack.operator(scenario, "bob", "--effectors", "right_hand")
    assert stack.wait_until(lambda: holders(alice.latest_status())["right_hand"] == "bob", READY), bob.log()
    with Streamer() as streamer:
        acquire(streamer, alice)
        streamer.commands[alice] = circling("left_hand", left.position, left.orientation)
        assert stack.wait_until(lambda: moving(recorder, "right_hand") and moving(recorder, "left_hand"), 60.0)
        alice.drain_events()  # what follows the kill only
        killed = time.time()
        bob.stop(signal.SIGKILL)
        assert stack.wait_until(lambda: heard(alice, seen, "lease: operator bob lost right_hand"), 20.0), seen
        # Frozen when the robot learnt of the death (its log's time of it): on a busy machine that
        # is later than the kill, and the hand meanwhile went on towards bob's last target.
        learnt = logged_at(stack.processes[0].log(), "lease: operator bob lost right_hand")
        assert learnt >= killed - 0.01
        assert stack.wait_until(lambda: caught_up(recorder, learnt + 1.0) and at_rest(recorder, "right_hand"), 60.0)
        at_death, rest = published_since(recorder, "right_hand", learnt)[[0, -1]]
        # Alice never stopped: her hand still follows her circle, her lease intact (moving again
        # soon, if this busy machine just held up her stream, which runs in this test's process).
        assert stack.wait_until(lambda: moving(recorder, "left_hand"), 30.0)
        status = alice.latest_status()
        assert holders(status) == {"left_foot": "", "right_foot": "", "left_hand": "alice", "right_hand": ""}
        assert status.state == "running"
    # Frozen: the right target came to rest within its braking distance of where it was then.
    assert np.linalg.norm(rest - at_death) < 0.04, (rest, at_death)
    assert not any("targets frozen (left_hand" in event for event in seen), seen
    stack.assert_feasible(recorder.snapshot(), TALOS)
    assert "lease: operator bob lost right_hand" in stack.processes[0].log()


def test_the_supervisor_takes_everything_and_both_hands_freeze(stack, tmp_path):
    key = tmp_path / "supervisor.key"
    stack.robot("--supervisor-key", str(key))
    recorder = stack.recorder()
    seen: list[str] = []
    with Streamer() as streamer:
        alice, bob, status = two_operators(stack, streamer)
        assert stat.S_IMODE(key.stat().st_mode) == 0o600  # the robot made it: its own user may read it
        left, right = status.effector("left_hand"), status.effector("right_hand")
        streamer.commands[alice] = circling("left_hand", left.position, left.orientation)
        streamer.commands[bob] = circling("right_hand", right.position, right.orientation)
        assert stack.wait_until(lambda: moving(recorder, "left_hand") and moving(recorder, "right_hand"), 60.0)
        carol = Stack.Process.seiko(["freeze", "--key", str(key), "--name", "carol", "--connect", stack.endpoint],
                                    tmp_path / "carol.log")
        stack.processes.append(carol)
        assert stack.wait_until(lambda: set(holders(alice.latest_status()).values()) == {"carol"}, 60.0), carol.log()
        taken = time.time()  # after the takeover: the targets were frozen by then
        assert stack.wait_until(lambda: heard(
            alice, seen, "lease: operator alice lost left_hand (preempted by supervisor carol)",
            "lease: operator bob lost right_hand (preempted by supervisor carol)",
            "granted to supervisor carol"), 20.0), seen
        # Both keep streaming: refused, and told why.
        assert rejected(alice, "cmd/effectors from alice: not the lease holder (carol); alice lost its lease: "
                               "preempted by supervisor carol")
        assert stack.wait_until(lambda: caught_up(recorder, taken + 1.0) and at_rest(recorder, "left_hand")
                                and at_rest(recorder, "right_hand"), 60.0)
        for name in ("left_hand", "right_hand"):  # they came to rest: never went on to alice's or bob's circle
            since = published_since(recorder, name, taken)
            assert np.max(np.linalg.norm(since - since[0], axis=1)) < 0.04, name
        refused = ask(stack, alice, ["left_hand"])
        assert not refused.granted and "left_hand held by supervisor carol" in refused.reason

        assert carol.stop(signal.SIGINT) == 0  # the freeze ends: released
        assert stack.wait_until(lambda: heard(alice, seen, "lease: supervisor carol released"), 20.0), seen
        assert alice.acquire(timeout=20.0)
        assert stack.wait_until(lambda: moving(recorder, "left_hand"), 30.0)  # alice drives again
    stack.assert_feasible(recorder.snapshot(), TALOS)
    assert "preempted by supervisor carol" in stack.processes[0].log()


def test_a_control_request_sees_the_liveliness_token_that_came_before_it(service):
    """The demo's operator was refused its first acquire ("no live liveliness token") once in
    most runs: its token and its request arrive in that order, but as two Zenoh callbacks they
    were served in whichever order got the GIL. Tokens now queue (nothing applies them but a
    drain: the loop's, or a control request's before it decides)."""
    key = service.keys.alive("operator", "alice")
    token = service.session.liveliness().declare_token(key)
    assert wait_until(lambda: any(r.ok for r in service.session.liveliness().get(key, timeout=1.0)), 10.0)
    assert "alice" not in service.lease.alive  # the robot's session knows the token; queued, not applied
    request = ControlRequest(Header(Kind.CONTROL_REQUEST, 1, time.time(), "alice", 0), ControlAction.ACQUIRE)

    def granted() -> bool:
        replies = [ControlReply.decode(r.ok.payload.to_bytes()) for r in service.session.get(service.keys.control, payload=request.encode(), timeout=2.0) if r.ok]
        return bool(replies) and replies[0].granted

    assert wait_until(granted, 10.0)  # the request itself sorted the queued token
    del token
