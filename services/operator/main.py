"""``seiko operator``: the operator-side process.

It acquires the robot's ``control`` lease, declares its liveliness, publishes effector commands
at a steady rate (every effector it drives, every period, so that silence means "operator
gone") and contact requests as they happen, and reports what the robot rejects.

Input sources (``--input``), each a module beside this one:

- ``scenario:FILE`` — a ``seiko retarget`` scenario played in real time (``scenario_input``);
- ``keyboard`` — a terminal UI (``keyboard``);
- ``gamepad`` — a game controller through pygame/SDL (``gamepad``).

The inputs import the client (``client``); this entry imports the inputs, and nothing imports it.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
import time
from typing import Protocol

from seiko.protocol import EffectorCommand, Keys
from seiko.scenario import load_scenario
from seiko.services import session as zsession
from seiko.services.operator.client import OperatorClient
from seiko.services.operator.gamepad import run_gamepad
from seiko.services.operator.keyboard import run_keyboard
from seiko.services.operator.scenario_input import RobotClock, ScenarioInput

log = logging.getLogger("seiko.operator")


class InputSource(Protocol):
    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        """The effector commands to publish now (contact requests are sent directly)."""

    def finished(self, elapsed: float) -> bool: ...


def run(
    client: OperatorClient, source: InputSource, rate: float, stop: threading.Event, exit_at_end: bool,
    clock: str = "wall",
) -> int:
    """Publish ``source``'s commands at ``rate`` Hz; its time is the wall clock, or with
    ``clock="robot"`` the robot's (``RobotClock``)."""
    if not client.acquire():
        log.error("could not acquire the lease")
        return 1
    client.wait_for_status(2.0)
    period = 1.0 / rate
    start = time.monotonic()
    robot_clock = None
    if clock == "robot":
        info = client.info()
        robot_clock = RobotClock(client, float(info["rate_hz"]) if info else 500.0)
        robot_clock()
    next_tick = start
    last_lease_check = start
    while not stop.is_set():
        now = time.monotonic()
        elapsed = robot_clock() if robot_clock is not None else now - start
        if exit_at_end and source.finished(elapsed):
            break
        commands = source.update(client, elapsed)
        client.send_effectors(commands)
        for reason, count in client.drain_rejections():
            log.warning("robot rejected: %s (x%d)", reason, count)
        for event in client.drain_events():
            log.info("robot: %s", event)
        status = client.latest_status()
        if status is not None and not client.holds_its_lease(status) and now - last_lease_check > 0.5:
            # The robot restarted (or revoked us): ask again.
            last_lease_check = now
            log.warning("lease held by %r, not us: re-acquiring", status.lease_holder or "nobody")
            client.acquire(timeout=0.5)
        next_tick += period
        delay = next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            next_tick = time.monotonic()
    client.release()
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--input", default="keyboard", help="scenario:FILE | keyboard | gamepad (default: keyboard)")
    parser.add_argument("--rate", type=float, default=100.0, help="command rate, Hz (default: 100)")
    parser.add_argument("--name", default=None, help="operator identity (default: operator-<pid>)")
    parser.add_argument("--effectors", default="", metavar="NAMES",
                        help="comma-separated effectors to acquire and drive, e.g. left_hand (default: all); "
                             "commands for the others are rejected")
    parser.add_argument("--exit-at-end", action="store_true", help="stop when a scenario ends")
    parser.add_argument("--clock", choices=["robot", "wall"], default="robot",
                        help="a scenario's time: the robot's own (its ticks; the default: a slow robot slows "
                             "the script down with it) or the wall clock")
    zsession.add_arguments(parser, robot_side=False)


def main(args: argparse.Namespace) -> int:
    identity = args.name or f"operator-{os.getpid()}"
    stop = threading.Event()
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.set())
    session = zsession.open_session(args)
    client = OperatorClient(session, Keys(args.robot_id), identity, [n for n in args.effectors.split(",") if n])
    try:
        if args.input.startswith("scenario:"):
            source = ScenarioInput(load_scenario(args.input.split(":", 1)[1]))
            return run(client, source, args.rate, stop, args.exit_at_end, clock=args.clock)
        if args.input == "keyboard":
            return run_keyboard(client, args.rate, stop)
        if args.input == "gamepad":
            return run_gamepad(client, args.rate, stop)
        raise SystemExit(f"unknown input {args.input!r}: use scenario:FILE, keyboard or gamepad")
    finally:
        client.close()
        zsession.close_session(session)

