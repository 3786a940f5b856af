"""The inbox, in process: each holder's newest effector command is kept, and one holder's flood
never throttles another's (rate limits per key and holder)."""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np

from seiko.protocol import EffectorCommand, EffectorCommands, PoseMode, Sequencer, Kind
from seiko.services.robot.inbox import Inbox
from seiko.services.robot.lease import Lease
from seiko.services.robot.rejections import Rejections

TALOS = ("left_foot", "right_foot", "left_hand", "right_hand")


def sample(payload: bytes) -> SimpleNamespace:
    """What the inbox reads of a Zenoh sample."""
    return SimpleNamespace(payload=SimpleNamespace(to_bytes=lambda: payload))


def operator(lease: Lease, name: str, effector: str) -> Sequencer:
    lease.liveliness(name, True)
    sequencer = Sequencer(name)
    sequencer.lease = lease.acquire(name, 0, [effector]).token
    return sequencer


def command(sequencer: Sequencer, effector: str) -> bytes:
    entry = EffectorCommand(effector, PoseMode.ABSOLUTE, False, np.array([0.3, 0.2, 1.0]), np.array([0, 0, 0, 1.0]))
    return EffectorCommands(sequencer.header(Kind.EFFECTOR_COMMANDS), [entry]).encode()


def test_each_holder_keeps_its_newest_command_and_its_own_rate_limit():
    lease, rejections = Lease(TALOS), Rejections()
    inbox = Inbox(lease, rejections, set(TALOS), command_rate=10.0)  # a burst of one, 10/s after
    alice, bob = operator(lease, "alice", "left_hand"), operator(lease, "bob", "right_hand")
    for _ in range(500):  # bob floods: past his burst, refused
        inbox.on_effector_commands(sample(command(bob, "right_hand")))
    inbox.on_effector_commands(sample(command(alice, "left_hand")))
    kept = {received.header.sender: received.header.seq for received in inbox.effector_commands()}
    assert kept["alice"] == 1 and kept["bob"] >= 1  # alice's command kept beside bob's newest allowed one
    counts = dict(rejections.drain())
    assert list(counts) == ["cmd/effectors from bob: rate limit (10/s)"] and counts[next(iter(counts))] >= 250
    assert inbox.effector_commands() == []  # drained


def test_a_holder_preempted_then_granted_again_is_heard_with_its_new_token_only():
    granted = time.perf_counter() - 10.0  # the grants are 10 s old: only a command heard now keeps one
    lease, rejections = Lease(TALOS, idle_timeout=2.0, supervisor_key="key", clock=lambda: granted), Rejections()
    inbox = Inbox(lease, rejections, set(TALOS))
    alice = operator(lease, "alice", "left_hand")
    old = alice.lease
    lease.liveliness("carol", True)
    carol = lease.acquire("carol", 0, [], True, "key")
    lease.release("carol", carol.token)
    alice.lease = lease.acquire("alice", old, ["left_hand"]).token  # her old token is void: a new one
    assert alice.lease != old and lease.tokens == {alice.lease}
    inbox.on_effector_commands(sample(command(alice, "left_hand")))
    assert [r.header.lease for r in inbox.effector_commands()] == [alice.lease]
    lease.expire_idle(time.perf_counter() + 1.0)  # heard at its arrival, just now: not expired
    assert lease.holders() == {"left_hand": "alice"}
    stale = Sequencer("alice")
    stale.lease, stale.seq = old, 100
    inbox.on_effector_commands(sample(command(stale, "left_hand")))
    inbox.flush()
    assert inbox.effector_commands() == [] and dict(rejections.drain()) == {"cmd/effectors from alice: wrong lease token": 1}
    lease.expire_idle(time.perf_counter() + 2.5)  # and silence ends it
    assert lease.holders() == {}
