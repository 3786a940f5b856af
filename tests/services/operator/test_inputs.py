"""The scripted inputs on their own (a stand-in client): what a replay sends each period, and
that a script's one-shot requests wait for the lease instead of being refused and lost."""

from __future__ import annotations

import numpy as np

from seiko.contact import ContactAction
from seiko.protocol import EffectorCommand, PoseMode, WrenchFrame
from seiko.recording import BaseWrenchMessage, ContactMessage, EffectorsMessage, PushMessage, Recording, SessionHeader
from seiko.scenario import parse_scenario
from seiko.services.operator.replay_input import ReplayInput
from seiko.services.operator.scenario_input import ScenarioInput

HEADER = SessionHeader("robot", "talos", 500.0, "op", "keyboard", "wall", 0.0, None)


class Client:
    def __init__(self) -> None:
        self.holding_lease = True
        self.sent: list[tuple] = []

    def send_contact(self, effector: str, action: str) -> None:
        self.sent.append(("contact", effector, action))

    def send_base_wrench(self, wrench, frame: WrenchFrame) -> None:
        self.sent.append(("base_wrench", tuple(wrench), frame))

    def send_push(self, effector: str, wrench) -> None:
        self.sent.append(("push", effector, tuple(wrench)))

    def latest_status(self):
        return None


def command(x: float) -> tuple[EffectorCommand, ...]:
    return (EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, np.array([x, 0.0, 1.0])),)


def test_a_replay_sends_each_period_the_newest_commands_due_and_nothing_in_a_recorded_silence():
    wrench = (0.0, 0.0, -30.0, 0.0, 0.0, 0.0)
    replay = ReplayInput(Recording(HEADER, (
        EffectorsMessage(0.00, command(0.1)),
        EffectorsMessage(0.01, command(0.2)),
        ContactMessage(0.01, "left_foot", ContactAction.DISABLE),
        BaseWrenchMessage(0.015, wrench, WrenchFrame.LOCAL),
        PushMessage(0.02, "right_hand", wrench),
        EffectorsMessage(1.00, command(0.3)),
    )))
    client = Client()
    first = replay.update(client, 0.015)  # two effector messages came due: the newest goes
    assert [c.position[0] for c in first] == [0.2]
    assert client.sent == [("contact", "left_foot", "disable"), ("base_wrench", wrench, WrenchFrame.LOCAL)]
    assert replay.update(client, 0.5) is None, "nothing recorded here: nothing sent"
    assert client.sent[-1] == ("push", "right_hand", wrench)
    assert not replay.finished(0.99)
    assert [c.position[0] for c in replay.update(client, 1.0)] == [0.3] and replay.finished(1.0)


def test_scripted_requests_wait_for_the_lease_and_go_in_order_once_it_is_back():
    client = Client()
    client.holding_lease = False
    replay = ReplayInput(Recording(HEADER, (ContactMessage(0.1, "left_hand", ContactAction.ENABLE),
                                            ContactMessage(0.2, "left_hand", ContactAction.PUSH_ON))))
    scenario = ScenarioInput(parse_scenario('robot = "talos"\nduration = 1.0\n'
                                            '[[events]]\nt = 0.1\ncontact = "right_foot"\naction = "disable"\n'))
    assert replay.update(client, 0.5) is None and scenario.update(client, 0.5) == [] and client.sent == []
    client.holding_lease = True
    replay.update(client, 0.6)
    scenario.update(client, 0.6)
    assert client.sent == [("contact", "left_hand", "enable"), ("contact", "left_hand", "push_on"),
                           ("contact", "right_foot", "disable")]
