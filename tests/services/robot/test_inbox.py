"""The inbox, in process: each holder's newest effector command is kept, and one holder's flood
never throttles another's (rate limits per key and holder)."""

from __future__ import annotations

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
