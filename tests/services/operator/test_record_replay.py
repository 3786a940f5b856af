"""Record and replay: a scenario operator's session recorded over Zenoh (robot service, kinematic
adapter, ``seiko operator --record``), replayed offline by ``seiko retarget SESSION.jsonl``,
reproduces the robot's live references — the effector positions it reported for them — within
1 mm at every status of the run, moving or not: the recording knows the tick the robot applied
each command in (its statuses say so) and the replay applies it there.

Replayed live by ``seiko operator --input replay:SESSION.jsonl`` on a fresh robot, it sends
what was recorded and the robot's references are those of the offline replay (hence of the
first live run) within 1 mm wherever the robot rests: the second live run's commands arrive
when the network delivers them, so only rest is timing-free, and the script below leaves the
robot time to come to rest after every command.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
import zenoh
from harness import Stack

from seiko.preset import Preset
from seiko.protocol import EffectorCommand, Status
from seiko.recording import EffectorsMessage, load_recording
from seiko.replay import ReplayTiming

pytestmark = [pytest.mark.integration, pytest.mark.timeout(900)]  # two live runs on a busy machine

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
# Where the robot is at rest, before each next command and at the end (s of robot time): the
# latest status in each window is compared, at its own tick (a busy machine may drop some).
AT_REST = ((2.1, 2.45), (4.1, 4.45), (6.5, 6.95), (9.0, 9.45))
RATE = 500.0


def effector_positions(robot, preset: Preset, q: np.ndarray) -> np.ndarray:
    """Every effector's position (world, m) at configuration ``q``."""
    data = robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    return np.array([data.oMf[robot.frame_id(e.frame)].translation for e in preset.effectors])


class Statuses:
    """Every status of a run, by the robot's tick it reports: its effector positions are those of
    the reference of that tick. Statuses rather than the references themselves: 25 times fewer
    and smaller, so that a test process a busy machine starves for a moment still gets them
    (the robot's publisher drops what a congested subscriber cannot take); buffered on Zenoh's
    side, decoded when asked."""

    def __init__(self, session: zenoh.Session, key: str) -> None:
        self.subscriber = session.declare_subscriber(key, zenoh.handlers.RingChannel(10_000))
        self.by_tick: dict[int, Status] = {}

    def received(self) -> dict[int, Status]:
        while (sample := self.subscriber.try_recv()) is not None:
            status = Status.decode(sample.payload.to_bytes())
            self.by_tick[status.ticks] = status
        return self.by_tick


def live_run(stack: Stack, scenario_input: str, name: str, record: Path) -> tuple[Statuses, Path]:
    """Robot and kinematic adapter, then one operator process recording its session."""
    stack.robot()
    stack.adapter()
    observer = stack.client("observer")
    stack.wait_ready(observer, timeout=120.0)
    statuses = Statuses(stack.session(), stack.keys.status)
    assert stack.wait_until(statuses.received, 60.0), "no status reaches the test"
    operator = stack.Process.seiko(
        ["operator", "--input", scenario_input, "--name", name, "--exit-at-end", "--record", str(record),
         "--connect", stack.endpoint],
        stack.tmp / f"{name}.log",
    )
    stack.processes.append(operator)
    assert operator.popen.wait(timeout=300) == 0, operator.log()
    # Everything up to the end reaches this process before the robot stops.
    end = load_recording(record).header.robot_ticks + AT_REST[-1][1] * RATE
    assert stack.wait_until(lambda: max(statuses.received()) >= end, 60.0)
    for process in stack.processes:  # the machine to the replay: the run is in the statuses
        process.stop()
    return statuses, record


def live_at_rest(statuses: Statuses, origin: int, preset: Preset) -> list[tuple[int, np.ndarray]]:
    """The latest status in each ``AT_REST`` window (robot time since ``origin``): its row in a
    replay's log (row k is after step k + 1) and the effector positions it reports (in the
    preset's order)."""
    by_tick = statuses.received()
    found = []
    for start, end in AT_REST:
        inside = [tick for tick in by_tick if origin + start * RATE <= tick <= origin + end * RATE]
        assert inside, f"no status between t = {start} and {end} s"
        reported = {e.name: e.position for e in by_tick[max(inside)].effectors}
        found.append((max(inside) - origin - 1, np.array([reported[e.name] for e in preset.effectors])))
    return found


def live_throughout(statuses: Statuses, origin: int, end: float, preset: Preset) -> list[tuple[int, np.ndarray]]:
    """Every status from the recording's start to ``end`` s, as ``live_at_rest`` gives them."""
    by_tick = statuses.received()
    found = []
    for tick in sorted(t for t in by_tick if origin < t <= origin + end * RATE):
        reported = {e.name: e.position for e in by_tick[tick].effectors}
        found.append((tick - origin - 1, np.array([reported[e.name] for e in preset.effectors])))
    return found


def error_to_replay(live: list[tuple[int, np.ndarray]], replay: dict, robot, preset: Preset) -> np.ndarray:
    """How far (m) each effector is from the replay's, at each rest point: (rest point, effector)."""
    return np.array([
        np.linalg.norm(positions - effector_positions(robot, preset, replay["q"][k]), axis=1) for k, positions in live
    ])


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
    statuses, session = live_run(stack, f"scenario:{scenario}", "recorder", tmp_path / "session.jsonl")
    recording = load_recording(session)
    header = recording.header
    assert (header.preset, header.rate_hz, header.operator, header.clock) == ("talos", RATE, "recorder", "robot")
    assert header.robot_ticks is not None and recording.duration > 9.0
    kinds = {type(m).__name__ for m in recording.messages}
    assert kinds == {"EffectorsMessage", "BaseWrenchMessage", "ContactMessage"}, kinds
    # The robot's statuses told the recorder when it applied its messages: each event, and all
    # effector commands but those a newer one overtook within a tick (the robot skips those).
    events = [m for m in recording.messages if not isinstance(m, EffectorsMessage)]
    assert all(m.tick is not None for m in events), events
    effectors = [m for m in recording.messages if isinstance(m, EffectorsMessage)]
    assert sum(m.tick is not None for m in effectors) >= 0.9 * len(effectors)
    live = live_at_rest(statuses, header.robot_ticks, talos_preset)

    # Offline, through the command line.
    log = tmp_path / "replay.npz"
    done = subprocess.run([sys.executable, "-m", "seiko.services.cli", "retarget", str(session), "--log", str(log)],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert f"session {session}: recorder (scenario:{scenario}) on talos" in done.stdout and "infeasible: 0" in done.stdout
    replay = dict(np.load(log))
    assert replay["t"][[k for k, _ in live]] == pytest.approx([(k + 1) / RATE for k, _ in live], abs=1e-9)
    throughout = live_throughout(statuses, header.robot_ticks, AT_REST[-1][1], talos_preset)
    assert len(throughout) > 100, "statuses of the live run"  # 20 Hz over 9.5 s: ~190
    error = error_to_replay(throughout, replay, talos_robot, talos_preset)
    worst = np.unravel_index(error.argmax(), error.shape)
    assert error.max() < 1e-3, (f"offline replay vs live: {error.max() * 1e3:.3f} mm, {talos_preset.effectors[worst[1]].name} "
                                f"at t = {(throughout[worst[0]][0] + 1) / RATE:.3f} s")
    # ... while the robot moved: the hands travel centimetres between statuses.
    right = [e.name for e in talos_preset.effectors].index("right_hand")
    steps = [np.linalg.norm(b[1][right] - a[1][right]) for a, b in zip(throughout, throughout[1:])]
    assert max(steps) > 0.01, "the right hand moved between two statuses"
    assert np.linalg.norm(live[1][1][right] - live[0][1][right]) > 0.1, "the right hand moved between two rest points"

    # Live again, on a fresh robot: the replay input, recording what it sends.
    (tmp_path / "second").mkdir()
    second = Stack(tmp_path / "second")
    try:
        replayed, again = live_run(second, f"replay:{session}", "replayer", tmp_path / "again.jsonl")
        rerecorded = load_recording(again)
        assert rerecorded.header.input == f"replay:{session}" and rerecorded.header.clock == "robot"
        live_again = live_at_rest(replayed, rerecorded.header.robot_ticks, talos_preset)
    finally:
        second.close()
    error = error_to_replay(live_again, replay, talos_robot, talos_preset)
    assert error.max() < 1e-3, f"live replay vs the offline replay (the live run's, within µm), mm:\n{np.round(error * 1e3, 3)}"
    sent, resent = commands(recording), commands(rerecorded)
    assert len(resent) == len(sent) and all(_same(a, b) for a, b in zip(sent, resent)), "the replay sent what was recorded"


HEADER = ('{"format": "seiko-session", "version": 1, "robot_id": "robot", "preset": "talos", "rate_hz": 500.0, '
          '"operator": "a", "input": "keyboard", "clock": "wall", "started": 0.0, "robot_ticks": null}')


@pytest.mark.parametrize("text, says", [
    (None, "no session file '{path}'"),
    ('{"format": "seiko-session", "version": 1}\n', "{path}:1: field 'robot_id' must be a string"),
    (HEADER.replace('"talos"', '"tallos"') + "\n", "{path}: preset 'tallos': unknown preset 'tallos'"),
    (HEADER + '\n{"t": 0.1, "contact": "left_hand", "action": "hold"}\n', "{path}:2: field 'action' must be one of"),
])
def test_retarget_says_what_is_wrong_with_a_session_in_one_line(tmp_path, text, says):
    session = tmp_path / "broken.jsonl"
    if text is not None:
        session.write_text(text)
    done = subprocess.run([sys.executable, "-m", "seiko.services.cli", "retarget", str(session)],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2 and done.stderr.count("\n") == 1, done.stderr
    assert done.stderr.startswith("seiko retarget: " + says.format(path=session)), done.stderr


def test_the_replay_timeouts_are_the_robot_services():
    from seiko.services.robot.service import RobotConfig

    config, timing = RobotConfig(), ReplayTiming()
    assert (timing.command_timeout, timing.velocity_timeout, timing.wrench_timeout) == (
        config.command_timeout, config.velocity_timeout, config.wrench_timeout)
