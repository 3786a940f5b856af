"""Record and replay: a scenario operator's session recorded over Zenoh (robot service, kinematic
adapter, ``seiko operator --record``), replayed offline by ``seiko retarget SESSION.jsonl`` and
live by ``seiko operator --input replay:SESSION.jsonl``, reproduces the references the robot sent
live within 1 mm wherever the robot had come to rest.

Where it moves, a replay is as far from the live run as the live commands were late: a replay
applies each command at the time it was recorded, the live robot at the tick it arrived in
(milliseconds later, more on a loaded machine). Rest is where timing no longer matters, and the
script below leaves the robot time to come to rest after every command.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from harness import ReferenceRecorder, Stack

from seiko.preset import Preset
from seiko.protocol import EffectorCommand
from seiko.recording import EffectorsMessage, load_recording
from seiko.replay import ReplayTiming

pytestmark = pytest.mark.integration

SCENARIO = """
robot = "talos"
duration = 9.5

[[events]]
t = 0.3
effector = "left_hand"
offset = [0.1, 0.1, 0.1]

[[events]]
t = 2.5
effector = "right_hand"
offset = [0.1, -0.1, 0.05]

[[events]]
t = 4.5
base_wrench = [0.0, 0.0, -30.0, 0.0, 0.0, 0.0]

[[events]]
t = 7.0
contact = "left_hand"
action = "enable"
"""
# Just before each next command, and at the end: where the robot is at rest (s of robot time).
AT_REST = (2.4, 4.4, 6.9, 9.4)
RATE = 500.0


def effector_positions(robot, preset: Preset, q: np.ndarray) -> np.ndarray:
    """Every effector's position (world, m) at configuration ``q``."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([data.oMf[robot.frame_id(e.frame)].translation for e in preset.effectors])


def live_run(stack: Stack, scenario_input: str, name: str, record: Path) -> tuple[ReferenceRecorder, Path]:
    """Robot and kinematic adapter, then one operator process recording its session."""
    stack.robot()
    stack.adapter()
    observer = stack.client("observer")
    stack.wait_ready(observer, timeout=120.0)
    references = stack.recorder()
    operator = stack.Process.seiko(
        ["operator", "--input", scenario_input, "--name", name, "--exit-at-end", "--record", str(record),
         "--connect", stack.endpoint],
        stack.tmp / f"{name}.log",
    )
    stack.processes.append(operator)
    assert operator.popen.wait(timeout=300) == 0, operator.log()
    for process in stack.processes:  # the machine to the replay: the run is in the references
        process.stop()
    return references, record


def live_at_rest(references: ReferenceRecorder, origin: int, robot, preset: Preset) -> np.ndarray:
    """The effector positions of the live references at ``AT_REST`` (robot time since ``origin``):
    a reference's ``seq`` is the tick that made it."""
    by_tick = {reference.header.seq: reference for _, reference in references.snapshot()}
    ticks = np.array(sorted(by_tick))
    positions = []
    for t in AT_REST:
        nearest = ticks[np.argmin(np.abs(ticks - (origin + round(t * RATE))))]
        assert abs(nearest - origin - t * RATE) < 10, f"no reference near t = {t} s"
        positions.append(effector_positions(robot, preset, by_tick[int(nearest)].q))
    return np.array(positions)


def commands(recording) -> list[tuple[EffectorCommand, ...]]:
    """The effector commands of a recording, in order, each distinct one once."""
    distinct = []
    for message in recording.messages:
        if isinstance(message, EffectorsMessage) and (not distinct or not _same(distinct[-1], message.commands)):
            distinct.append(message.commands)
    return distinct


def _same(a: tuple[EffectorCommand, ...], b: tuple[EffectorCommand, ...]) -> bool:
    return len(a) == len(b) and all(
        x.name == y.name and x.mode == y.mode and np.array_equal(x.position, y.position)
        and np.array_equal(x.orientation, y.orientation) for x, y in zip(a, b)
    )


def test_a_recorded_session_replays_offline_and_live_to_the_live_references_at_rest(stack, tmp_path, talos_preset, talos_robot):
    scenario = tmp_path / "session.toml"
    scenario.write_text(SCENARIO)
    references, session = live_run(stack, f"scenario:{scenario}", "recorder", tmp_path / "session.jsonl")
    recording = load_recording(session)
    header = recording.header
    assert (header.preset, header.rate_hz, header.operator, header.clock) == ("talos", RATE, "recorder", "robot")
    assert header.robot_ticks is not None and recording.duration > 9.0
    kinds = {type(m).__name__ for m in recording.messages}
    assert kinds == {"EffectorsMessage", "BaseWrenchMessage", "ContactMessage"}, kinds
    live = live_at_rest(references, header.robot_ticks, talos_robot, talos_preset)

    # Offline, through the command line.
    log = tmp_path / "replay.npz"
    done = subprocess.run([sys.executable, "-m", "seiko.services.cli", "retarget", str(session), "--log", str(log)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"session {session}: recorder (scenario:{scenario}) on talos" in done.stdout and "infeasible: 0" in done.stdout
    arrays = np.load(log)
    index = [int(round(t * RATE)) - 1 for t in AT_REST]  # the log's t is after each step
    assert arrays["t"][index] == pytest.approx(AT_REST, abs=1e-9)
    offline = np.array([effector_positions(talos_robot, talos_preset, arrays["q"][k]) for k in index])
    error = np.linalg.norm(offline - live, axis=2)  # (rest point, effector)
    assert error.max() < 1e-3, f"offline replay vs live, mm:\n{np.round(error * 1e3, 3)}"
    assert np.linalg.norm(live[1, 3] - live[0, 3]) > 0.1, "the right hand moved between two rest points"

    # Live again, on a fresh robot: the replay input, recording what it sends.
    (tmp_path / "second").mkdir()
    second = Stack(tmp_path / "second")
    try:
        replayed, again = live_run(second, f"replay:{session}", "replayer", tmp_path / "again.jsonl")
        rerecorded = load_recording(again)
        assert rerecorded.header.input == f"replay:{session}" and rerecorded.header.clock == "robot"
        live_again = live_at_rest(replayed, rerecorded.header.robot_ticks, talos_robot, talos_preset)
    finally:
        second.close()
    error = np.linalg.norm(live_again - live, axis=2)
    assert error.max() < 1e-3, f"live replay vs live, mm:\n{np.round(error * 1e3, 3)}"
    sent, resent = commands(recording), commands(rerecorded)
    assert len(resent) == len(sent) and all(_same(a, b) for a, b in zip(sent, resent)), "the replay sent what was recorded"


def test_retarget_says_what_is_wrong_with_a_session_in_one_line(tmp_path):
    session = tmp_path / "broken.jsonl"
    session.write_text('{"format": "seiko-session", "version": 1}\n')
    done = subprocess.run([sys.executable, "-m", "seiko.services.cli", "retarget", str(session)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1
    assert f"seiko retarget: {session}:1: field 'robot_id' must be a string" in done.stderr


def test_the_replay_timeouts_are_the_robot_services():
    from seiko.services.robot.service import RobotConfig

    config, timing = RobotConfig(), ReplayTiming()
    assert (timing.command_timeout, timing.velocity_timeout, timing.wrench_timeout) == (
        config.command_timeout, config.velocity_timeout, config.wrench_timeout)
