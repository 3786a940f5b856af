"""The lease keeper on its own: statuses in, the loss and its cause out, the lease asked for again
with a backoff (a stand-in client and clock; no network)."""

from __future__ import annotations

import logging
from collections import deque

import numpy as np
import pytest

from seiko.contact import ContactPhase
from seiko.protocol import ControlAction, ControlReply, EffectorStatus, Header, Keys, Kind, Status
from seiko.services.operator.client import OperatorClient
from seiko.services.operator.lease_keeper import LeaseKeeper, LossCause

GRANT_STAMP = 1000.0


def status(stamp: float, holder: str, ticks: int, seq: int, events: tuple[str, ...] = ()) -> Status:
    hands = [EffectorStatus(name, ContactPhase.DISABLED, 0.0, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]), holder)
             for name in ("left_hand", "right_hand")]
    return Status(Header(Kind.STATUS, seq, stamp, "robot/robot"), "running", holder, ticks, 0, 0.0, 0.0, 0.0, 0.0, 0.0,
                  hands, [], [], [], [], list(events))


def reply(granted: bool, reason: str, holder: str = "") -> ControlReply:
    return ControlReply(Header(Kind.CONTROL_REPLY, 1, GRANT_STAMP + 10.0, "robot/robot"), granted, holder, reason,
                        7 if granted else 0)


class Pending:
    def __init__(self, answer: ControlReply | None, replier: str) -> None:
        self.reply, self.replier, self.done = answer, replier if answer is not None else "", False

    def poll(self) -> bool:
        self.done = True
        return True


class Client:
    """What the keeper uses of an ``OperatorClient``: it holds the lease, granted at GRANT_STAMP."""

    identity = "kb"
    keys = Keys("robot")
    effectors = ["left_hand", "right_hand"]
    holds_its_lease = OperatorClient.holds_its_lease

    def __init__(self) -> None:
        self.feed: deque[Status] = deque()
        self.holding_lease, self.lease_stamp, self.lease_granter = True, GRANT_STAMP, "robot-1"
        self.replier = "robot-1"  # the Zenoh session that answers control requests
        self.answers: deque[ControlReply | None] = deque()
        self.asked: list[float] = []
        self.now = 0.0

    def follow_status(self) -> deque[Status]:
        return self.feed

    def take_lease(self, answer: Pending) -> None:
        self.holding_lease, self.lease_stamp, self.lease_granter = True, answer.reply.header.stamp, answer.replier

    def drop_lease(self) -> None:
        self.holding_lease = False

    def ask_control(self, action: ControlAction, timeout: float) -> Pending:
        assert action is ControlAction.ACQUIRE
        self.asked.append(self.now)
        return Pending(self.answers.popleft(), self.replier)


@pytest.fixture
def client() -> Client:
    return Client()


def keeper_of(client: Client) -> LeaseKeeper:
    return LeaseKeeper(client, first_retry=0.2, max_retry=2.0, clock=lambda: client.now)


def held(client: Client, keeper: LeaseKeeper, ticks: int = 1000, seq: int = 50) -> None:
    client.feed.append(status(GRANT_STAMP + 1.0, "kb", ticks, seq))
    keeper.update()
    assert keeper.holding and keeper.line() == "lease held"


@pytest.mark.parametrize("event, cause", [
    ("lease: kb lost left_hand, right_hand (no command for 2.0 s)", LossCause.IDLE_TIMEOUT),
    ("lease: kb lost left_hand, right_hand (liveliness token gone)", LossCause.CONNECTION_LOST),
    ("lease: kb lost left_hand, right_hand (preempted by supervisor boss)", LossCause.TAKEN),
    ("lease: kb released left_hand, right_hand", LossCause.RELEASED),
])
def test_the_robot_words_of_a_loss_name_its_cause_and_the_lease_is_asked_for_at_once(client, event, cause, caplog):
    caplog.set_level(logging.INFO)
    keeper = keeper_of(client)
    held(client, keeper)
    client.answers.append(reply(True, "granted"))
    client.now = 5.0
    client.feed.append(status(GRANT_STAMP + 5.0, "", 3500, 70, ("lease granted to someone", event)))
    keeper.update()
    assert keeper.loss.cause is cause and keeper.loss.detail == event and keeper.loss.at == 5.0
    assert client.asked == [5.0], "asked again in the period it noticed"
    assert not keeper.holding and keeper.line().startswith(f"lease lost ({cause.value}: {event}); asking for it")
    client.now = 5.01
    keeper.update()
    assert keeper.holding and keeper.recoveries == 1 and client.lease_stamp == GRANT_STAMP + 10.0
    assert keeper.line() == f"lease held (again, after: {cause.value})"
    assert f"lease lost ({cause.value}): {event}" in caplog.text
    assert f"kb holds the lease of seiko/robot again after 0.0 s ({cause.value})" in caplog.text


def test_words_about_another_operator_whose_name_contains_ours_are_not_ours(client):
    keeper = keeper_of(client)
    held(client, keeper)
    client.answers.append(None)
    client.feed.append(status(GRANT_STAMP + 3.0, "", 2500, 60, ("lease: kb-2 lost left_hand (no command for 2.0 s)",)))
    keeper.update()
    assert keeper.loss.cause is LossCause.ENDED


def test_ticks_going_back_are_a_restarted_robot(client):
    keeper = keeper_of(client)
    held(client, keeper, ticks=90_000, seq=900)
    client.answers.append(None)
    # The new robot already granted the lease to kb? No: it knows nobody yet, and its first
    # status may even be stamped before our old grant on a clock that jumped.
    client.feed.append(status(GRANT_STAMP - 50.0, "", 40, 1, ("initialized from measured joint state",)))
    keeper.update()
    assert keeper.loss.cause is LossCause.ROBOT_RESTARTED


def test_a_restarted_robot_is_recognised_by_its_first_words_when_its_ticks_passed_the_old_ones(client):
    keeper = keeper_of(client)
    held(client, keeper, ticks=100, seq=5)
    client.answers.append(None)
    client.feed.append(status(GRANT_STAMP + 60.0, "", 30_000, 600, ("initialized from the preset's default posture",)))
    keeper.update()
    assert keeper.loss.cause is LossCause.ROBOT_RESTARTED


def test_a_restarted_robot_whose_words_we_missed_is_told_by_its_new_session_before_the_log_says_why(client, caplog):
    keeper = keeper_of(client)
    held(client, keeper, ticks=100, seq=5)
    client.replier = "robot-2"
    client.answers.append(reply(True, "granted"))
    client.feed.append(status(GRANT_STAMP + 60.0, "", 30_000, 600))  # past the old ticks, no words
    keeper.update()
    assert keeper.loss.cause is LossCause.ENDED and "lease lost" not in caplog.text, "a guess is not said yet"
    keeper.update()
    assert keeper.loss.cause is LossCause.ROBOT_RESTARTED and keeper.holding and client.lease_granter == "robot-2"
    assert "lease lost (robot restarted): the robot service restarted" in caplog.text


def test_a_guessed_loss_answered_by_the_same_robot_stays_a_guess(client, caplog):
    keeper = keeper_of(client)
    held(client, keeper)
    client.answers.append(None)  # and nobody answers
    client.feed.append(status(GRANT_STAMP + 3.0, "", 2500, 60))
    keeper.update()
    keeper.update()
    assert keeper.loss.cause is LossCause.ENDED and "lease lost (ended): nobody holds it now" in caplog.text


def test_a_status_stamped_before_the_grant_does_not_count(client):
    keeper = keeper_of(client)
    client.feed.append(status(GRANT_STAMP - 0.01, "", 1000, 50))  # on its way while the grant went out
    keeper.update()
    assert keeper.holding and keeper.loss is None and client.asked == []


def test_another_holder_is_a_taken_lease_asked_for_with_a_doubling_backoff_then_recovered(client, caplog):
    keeper = keeper_of(client)
    held(client, keeper)
    refused = reply(False, "the robot is commanded by bob", "bob")
    client.answers.extend([refused] * 7 + [reply(True, "granted")])
    client.feed.append(status(GRANT_STAMP + 3.0, "bob", 2500, 60))
    while keeper.recoveries == 0:
        keeper.update()
        client.now = round(client.now + 0.01, 2)
    assert keeper.loss.cause is LossCause.TAKEN and keeper.loss.detail == "bob holds it now"
    gaps = [round(b - a, 2) for a, b in zip(client.asked, client.asked[1:])]
    # Each attempt is answered in the period after it is sent: a gap is the backoff plus a period or two.
    assert gaps == pytest.approx([0.2, 0.4, 0.8, 1.6, 2.0, 2.0, 2.0], abs=0.025)
    assert caplog.text.count("lease refused: the robot is commanded by bob") == 1, "a refusal is said once"


def test_the_screen_line_says_what_the_keeper_waits_for(client):
    keeper = keeper_of(client)
    held(client, keeper)
    client.answers.append(reply(False, "the robot is commanded by bob", "bob"))
    client.feed.append(status(GRANT_STAMP + 3.0, "bob", 2500, 60))
    keeper.update()  # lost; asked
    keeper.update()  # refused; the next attempt in 0.2 s
    assert keeper.line() == ("lease lost (taken by another: bob holds it now); asking again in 0.2 s "
                             "[the robot is commanded by bob]")
    client.now = 3.0  # and no status since t = 0
    assert keeper.line().endswith("; no status from the robot for 3 s")
