"""``seiko operator``: the operator-side process.

It acquires the robot's ``control`` lease, declares its liveliness, publishes effector commands
at a steady rate (every effector it drives, every period, so that silence means "operator
gone") and contact requests as they happen, reports what the robot rejects, and asks for the
lease again whenever the robot ends it (``lease_keeper``), whatever the input.

Input sources (``--input``), each a module beside this one, all run by one loop (``loop``):

- ``scenario:FILE`` — a ``seiko retarget`` scenario played in real time (``scenario_input``);
- ``keyboard`` — a terminal UI (``keyboard``; ``?`` shows its keys);
- ``gamepad`` — a game controller through pygame/SDL (``gamepad``);
- ``replay:FILE.jsonl`` — a session recorded with ``--record`` played again (``replay_input``).

``--record FILE.jsonl`` writes the command stream to a file (``recorder``; the format:
``seiko.recording``), for ``seiko retarget FILE.jsonl`` or ``--input replay:FILE.jsonl``.
The inputs import the client (``client``); this entry imports the inputs, and nothing imports it.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from seiko.protocol import Keys, Status
from seiko.recording import Recording, RecordingError, load_recording
from seiko.scenario import Scenario
from seiko.services import session as zsession
from seiko.services import usage
from seiko.services.operator.client import OperatorClient
from seiko.services.operator.keyboard import run_keyboard
from seiko.services.operator.loop import InputSource, WallClock, run, start
from seiko.services.operator.recorder import SessionRecorder
from seiko.services.operator.replay_input import ReplayInput
from seiko.services.operator.scenario_input import RobotClock, ScenarioInput
from seiko.stop_signals import stop_on_signals

if TYPE_CHECKING:
    from seiko.services.operator.gamepad import PygameController

log = logging.getLogger("seiko.operator")

INPUTS = "scenario:FILE | keyboard | gamepad | replay:FILE.jsonl"


@dataclass
class InputChoice:
    """What ``--input`` names, loaded before anything connects (a bad file is said at once)."""

    kind: str  # scenario | keyboard | gamepad | replay
    scenario: Scenario | None = None
    recording: Recording | None = None
    controller: PygameController | None = None  # the gamepad's


def choose_input(spec: str) -> InputChoice:
    """``--input``, loaded; a ``UsageError`` with the reason when it is not one."""
    if spec.startswith("scenario:"):
        return InputChoice("scenario", scenario=usage.load_scenario(spec.split(":", 1)[1]))
    if spec.startswith("replay:"):
        path = spec.split(":", 1)[1]
        try:
            return InputChoice("replay", recording=load_recording(path))
        except FileNotFoundError:
            raise usage.UsageError(f"no session file {path!r}") from None
        except (RecordingError, OSError) as error:
            raise usage.UsageError(str(error)) from None
    if spec == "keyboard":
        return InputChoice("keyboard")
    if spec == "gamepad":
        from seiko.services.operator.gamepad import PygameController  # SDL loads only when asked for

        return InputChoice("gamepad", controller=PygameController())
    raise usage.UsageError(f"unknown input {spec!r}: use {INPUTS}")


def clock_kind(choice: InputChoice, args: argparse.Namespace) -> str:
    """The clock an input runs (and records) on: ``--clock``, else a scenario the robot's, a
    replay the one it was recorded on, keys and sticks the wall's."""
    if choice.kind == "scenario":
        return args.clock or "robot"
    if choice.kind == "replay":
        return args.clock or choice.recording.header.clock
    return "wall"


def start_clock(kind: str, client: OperatorClient) -> tuple[Callable[[], float], int | None]:
    """The input's clock, started (its time 0 is now), and the robot's ticks at its 0: exact on
    the robot's clock, the newest status's on the wall's."""
    if kind == "wall":
        clock = WallClock()
        clock()
        status = client.latest_status()
        return clock, status.ticks if status is not None else None
    info = client.info()
    robot_clock = RobotClock(client, float(info["rate_hz"]) if info else 500.0)
    robot_clock()
    return robot_clock, robot_clock.origin


def _source(choice: InputChoice, args: argparse.Namespace, client: OperatorClient, status: Status) -> InputSource:
    if choice.kind == "scenario":
        return ScenarioInput(choice.scenario, exit_at_end=args.exit_at_end)
    if choice.kind == "replay":
        recorded = choice.recording.header.preset
        info = client.info()
        if info is not None and info["preset"] != recorded:
            log.warning("replaying a session recorded on %s to a robot running %s", recorded, info["preset"])
        return ReplayInput(choice.recording)
    from seiko.services.operator.gamepad import gamepad_input

    return gamepad_input(client, status, choice.controller)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--input", default="keyboard", help=f"{INPUTS} (default: keyboard)")
    parser.add_argument("--rate", type=float, default=100.0, help="command rate, Hz (default: 100)")
    parser.add_argument("--name", default=None, help="operator identity (default: operator-<pid>)")
    parser.add_argument("--effectors", default="", metavar="NAMES",
                        help="comma-separated effectors to acquire and drive, e.g. left_hand (default: all); "
                             "commands for the others are rejected")
    parser.add_argument("--exit-at-end", action="store_true", help="stop when a scenario ends (a replay always does)")
    parser.add_argument("--clock", choices=["robot", "wall"], default=None,
                        help="a scenario's or a replay's time: robot (the robot's ticks: a slow robot slows the "
                             "script down with it; a scenario's default) or wall (the monotonic clock); a replay's "
                             "default is the clock it was recorded on")
    parser.add_argument("--record", metavar="FILE.jsonl",
                        help="record the command stream to this file (JSON lines; replay it with seiko retarget FILE "
                             "or --input replay:FILE)")
    zsession.add_arguments(parser, robot_side=False)


def main(args: argparse.Namespace) -> int:
    identity = args.name or f"operator-{os.getpid()}"
    # The input first: a misspelt scenario or input is reported before connecting to anything.
    choice = choose_input(args.input)
    stop = threading.Event()
    stop_on_signals(stop)
    config = zsession.config_from_arguments(args)
    session = zsession.open_config(config)
    client = OperatorClient(session, Keys(args.robot_id), identity, [n for n in args.effectors.split(",") if n],
                            endpoints=json.loads(config.get_json("connect/endpoints")))
    recorder = None
    try:
        status = start(client, stop)
        if status is None:
            return 0 if stop.is_set() else 1  # stopped by Ctrl-C or SIGTERM: what was asked
        kind = clock_kind(choice, args)
        clock, ticks = start_clock(kind, client)
        if args.record:
            recorder = SessionRecorder.for_client(args.record, client, args.input, clock, kind, ticks)
            log.info("recording the session to %s", args.record)
        if choice.kind == "keyboard":
            return run_keyboard(client, [e.name for e in status.effectors], args.rate, stop, clock)
        return run(client, _source(choice, args, client, status), args.rate, stop, clock)
    finally:
        if recorder is not None:
            recorder.close()
            log.info("%d messages recorded to %s", recorder.count, recorder.path)
        client.release()
        client.close()
        zsession.close_session(session)
