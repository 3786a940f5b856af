"""Offline replay of a recorded session: the command stream a scenario stands for replays to the
scenario's own run bit for bit; silences freeze the targets and streamed velocities act as on the
robot service."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from seiko.contact import ContactAction
from seiko.offline import run_scenario, start_retargeter
from seiko.protocol import EffectorCommand, PoseMode
from seiko.recording import BaseWrenchMessage, ContactMessage, EffectorsMessage, PushMessage, Recording, SessionHeader
from seiko.replay import ReplayTiming, at_robot_ticks, replay_recording
from seiko.scenario import parse_scenario

PERIOD = 0.01  # s: the operator's 100 Hz


def header(robot_ticks: int | None) -> SessionHeader:
    return SessionHeader("robot", "talos", 500.0, "op", "scenario:test", "robot", 0.0, robot_ticks)


def wxyz(rotation: np.ndarray) -> list[float]:
    x, y, z, w = pin.Quaternion(rotation).coeffs()
    return [float(w), float(x), float(y), float(z)]


def test_the_stream_of_a_scenario_replays_to_the_scenario_run_bit_for_bit(talos_preset, talos_robot):
    """What ``seiko operator --input scenario:`` would send for a scenario of absolute targets (each
    target streamed every period from its event on, a contact's dropped when it is enabled),
    replayed from a robot that has just started (no lead-in), is the scenario's offline run."""
    start = start_retargeter(talos_preset, robot=talos_robot)
    left, left_rotation = start.effector_pose("left_hand")
    right, right_rotation = start.effector_pose("right_hand")
    left, right = left + [0.1, 0.1, 0.1], right + [0.1, -0.1, 0.05]
    scenario = parse_scenario(f"""
robot = "talos"
duration = 3.5
[[events]]
t = 0.3
effector = "left_hand"
position = {[float(x) for x in left]}
orientation_wxyz = {wxyz(left_rotation)}
[[events]]
t = 2.0
contact = "left_hand"
action = "enable"
[[events]]
t = 2.5
effector = "right_hand"
position = {[float(x) for x in right]}
orientation_wxyz = {wxyz(right_rotation)}
[[events]]
t = 3.0
base_wrench = [0.0, 0.0, -30.0, 0.0, 0.0, 0.0]
""")
    messages, streamed = [], {}
    for k in range(int(round(3.5 / PERIOD)) + 1):
        t = k * PERIOD
        if np.isclose(t, 0.3):
            streamed["left_hand"] = EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, left, pin.Quaternion(left_rotation).coeffs())
        if np.isclose(t, 2.0):
            messages.append(ContactMessage(t, "left_hand", ContactAction.ENABLE))
            del streamed["left_hand"]
        if np.isclose(t, 2.5):
            streamed["right_hand"] = EffectorCommand("right_hand", PoseMode.ABSOLUTE, False, right, pin.Quaternion(right_rotation).coeffs())
        if np.isclose(t, 3.0):
            messages.append(BaseWrenchMessage(t, (0.0, 0.0, -30.0, 0.0, 0.0, 0.0)))
        messages.append(EffectorsMessage(t, tuple(streamed.values())))
    replayed = replay_recording(Recording(header(robot_ticks=0), tuple(messages)), talos_preset, robot=talos_robot, tail=0.0)
    played = run_scenario(scenario, talos_preset, robot=talos_robot)
    a, b = played.arrays, replayed.arrays
    n = a["t"].shape[0]
    assert b["t"].shape[0] == n + 1 and np.array_equal(a["t"], b["t"][:n])
    for key in a:
        if key not in ("meta", "solve_time", "step_time"):
            assert np.array_equal(a[key], b[key][:n]), key
    assert played.summary.infeasible_steps == replayed.summary.infeasible_steps == 0
    assert any("left_hand: contact enabled" in event for _, event in replayed.summary.events)


def test_a_recorded_silence_freezes_the_targets_as_the_robot_does(talos_preset, talos_robot):
    start = start_retargeter(talos_preset, robot=talos_robot)
    position, rotation = start.effector_pose("left_hand")
    far = EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, position + [0.3, 0.0, 0.0], pin.Quaternion(rotation).coeffs())
    # Streamed until 0.5 s, then the operator stalls: 0.5 s later the robot freezes the target.
    messages = tuple(EffectorsMessage(k * PERIOD, (far,)) for k in range(51))
    run = replay_recording(Recording(header(robot_ticks=None), messages), talos_preset, robot=talos_robot, tail=1.5)
    frozen = [t for t, event in run.summary.events if event.startswith("targets frozen")]
    assert frozen == [pytest.approx(0.5 + ReplayTiming().command_timeout + 0.002, abs=0.0025)]
    target = run.arrays["target__left_hand"][:, 0]
    assert target[-1] - position[0] < 0.25, "the hand stopped on its way: the far target was dropped"
    assert abs(target[-1] - target[-100]) < 1e-4, "and rests"


def test_a_streamed_velocity_moves_the_target_while_it_is_streamed(talos_preset, talos_robot):
    still = np.array([0.0, 0.0, 0.0, 1.0])
    rate = EffectorCommand("left_hand", PoseMode.NONE, False, np.zeros(3), still, np.array([0.05, 0.0, 0.0]))
    messages = tuple(EffectorsMessage(k * PERIOD, (rate,)) for k in range(101))  # 1 s at 5 cm/s
    run = replay_recording(Recording(header(robot_ticks=None), messages), talos_preset, robot=talos_robot, tail=1.0)
    x = run.arrays["target__left_hand"][:, 0]
    # A velocity acts for 0.1 s after its message: 1.1 s at 5 cm/s, give or take the filter.
    assert x[-1] - x[0] == pytest.approx(0.05 * (1.0 + ReplayTiming().velocity_timeout), abs=0.01)
    assert abs(x[-1] - x[-100]) < 1e-4



def test_messages_are_replayed_at_the_ticks_the_robot_applied_them():
    """Tick N (the robot's count after that tick's step) is the replay's step N − robot_ticks − 1;
    a message without a tick takes the next one's (it was overtaken there), one after the last
    known tick that tick's at the earliest, a push the time it was sent; the order follows the ticks."""
    messages = (
        EffectorsMessage(0.0, (), seq=1, tick=1003),  # sent at 0, applied 3 ticks after t = 0
        EffectorsMessage(0.001, (), seq=2),  # overtaken by seq 3 within tick 1010
        PushMessage(0.0015, "left_hand", (0.0,) * 6),
        ContactMessage(0.002, "left_hand", ContactAction.ENABLE, seq=3, tick=1010),
        BaseWrenchMessage(0.003, (0.0,) * 6, seq=4),  # after the last status
    )
    timed = at_robot_ticks(Recording(header(robot_ticks=1000), messages))
    assert [(getattr(m, "seq", None), round(m.t, 9)) for m in timed] == [
        (None, 0.0015), (1, 0.004), (2, 0.018), (3, 0.018), (4, 0.018)]
    assert at_robot_ticks(Recording(header(robot_ticks=None), messages)) == list(messages)
