"""The operator loop every input runs in (scenario, keyboard, gamepad, replay).

Each period (``rate`` Hz): the ``LeaseKeeper`` reads the robot's statuses and, when the lease
is gone, asks for it again; the input (an ``InputSource``) says what to publish now; while the
lease is held its effector commands go out — every period, so that silence means "operator
gone"; without it they would only be rejected — and what the robot rejected or reported since
the last period goes to the log (the keyboard screen shows the log).

``start`` is what comes before: the lease and the robot's first status, which the inputs need
(the effectors to drive). The loop's clock (``WallClock`` or the scenario input's
``RobotClock``) is the input's time and the session recording's. The loop ends when the input
says it is finished (its end is logged: "scenario finished after 13.0 s") or on ``stop``.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable
from typing import Protocol

from seiko.protocol import EffectorCommand, Status
from seiko.services.operator.client import OperatorClient
from seiko.services.operator.lease_keeper import LeaseKeeper

log = logging.getLogger("seiko.operator")


class InputSource(Protocol):
    name: str  # what it is, for the log: "scenario", "keyboard", ...

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand] | None:
        """The effector commands to publish now, or None to publish nothing this period (a
        replayed silence); contact requests and the like it sends itself."""

    def finished(self, elapsed: float) -> bool:
        """True to end the loop (a scenario at its end, a key to quit)."""


class WallClock:
    """Seconds since its first reading, on the monotonic clock."""

    def __init__(self) -> None:
        self._origin: float | None = None

    def __call__(self) -> float:
        now = time.monotonic()
        if self._origin is None:
            self._origin = now
        return now - self._origin


def start(client: OperatorClient, stop: threading.Event, timeout: float = 10.0) -> Status | None:
    """Acquire the lease (until ``timeout``, or ``stop``: Ctrl-C) and wait for the robot's
    status; None, said in the log, when either does not come."""
    if not client.acquire(timeout=timeout, stop=stop):
        if stop.is_set():
            log.info("stopped while waiting for the lease of %s", client.keys.prefix)
        else:
            log.error("could not acquire the lease of %s", client.keys.prefix)
        return None
    # A robot that granted the lease is up, but publishes its status only once its loop runs:
    # after its wait for the adapter's first joint state (up to its --init-timeout).
    status = client.wait_for_status(15.0)
    if status is None:
        log.error("no status from %s", client.keys.prefix)
    return status


def report(client: OperatorClient) -> None:
    """What the robot rejected and reported since the last call, to the log."""
    for reason, count in client.drain_rejections():
        log.warning("robot rejected: %s (x%d)", reason, count)
    for event in client.drain_events():
        log.info("robot: %s", event)


def run(
    client: OperatorClient, source: InputSource, rate: float, stop: threading.Event,
    clock: Callable[[], float] | None = None, keeper: LeaseKeeper | None = None,
) -> int:
    """Run ``source`` at ``rate`` Hz until it is finished or ``stop`` is set; its time is
    ``clock`` (default: a ``WallClock``). The lease must be held already (``start``)."""
    clock = clock or WallClock()
    keeper = keeper or LeaseKeeper(client)
    period = 1.0 / rate
    next_tick = time.monotonic()
    while not stop.is_set():
        elapsed = clock()
        if source.finished(elapsed):
            log.info("%s finished after %.1f s", source.name, elapsed)
            break
        keeper.update()
        commands = source.update(client, elapsed)
        if commands is not None and keeper.holding:
            client.send_effectors(commands)
        report(client)
        next_tick += period
        delay = next_tick - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        else:
            next_tick = time.monotonic()
    return 0
