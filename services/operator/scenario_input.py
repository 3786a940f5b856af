"""``seiko operator --input scenario:FILE``: a scenario played in real time, on the robot's clock.

``ScenarioInput`` turns a scenario's events into commands as their times come (the operator
loop's ``InputSource``); ``RobotClock`` is the robot's own time, which a scenario is played on
by default.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass

import numpy as np

from seiko.protocol import EffectorCommand, PoseMode
from seiko.scenario import BaseWrenchEvent, ContactEvent, PoseEvent, Scenario, WrenchEvent
from seiko.services.operator.client import OperatorClient

log = logging.getLogger("seiko.operator")


@dataclass
class _Target:
    position: np.ndarray
    orientation: np.ndarray  # xyzw


class ScenarioInput:
    """A scenario in real time: absolute pose targets, contact requests, base wrenches and
    pushes at their times.

    ``offset`` events are taken from the effector pose the robot reports on ``status`` when the
    event fires. A push (``wrench`` event) goes to a simulated robot on ``sim/push/<effector>``
    every period for its duration: it is the simulation that measures it and feeds it back.
    Without the lease, events wait: a contact request the robot refused would be lost to the
    script; they fire, in order, once the lease is back.
    """

    name = "scenario"

    def __init__(self, scenario: Scenario, exit_at_end: bool = True) -> None:
        self.scenario = scenario
        self.exit_at_end = exit_at_end
        self.pending = list(scenario.events)
        self.targets: dict[str, _Target] = {}
        self.pushes: dict[str, tuple[np.ndarray, float]] = {}  # effector -> (wrench, end time)

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        while client.holding_lease and self.pending and self.pending[0].t <= elapsed:
            event = self.pending.pop(0)
            if isinstance(event, WrenchEvent):
                self.pushes[event.effector] = (np.array(event.wrench), event.t + event.duration)
                log.info("t=%.2f s: push %s with %s for %.1f s", elapsed, event.effector, list(event.wrench), event.duration)
            elif isinstance(event, BaseWrenchEvent):
                client.send_base_wrench(np.array(event.wrench))
                log.info("t=%.2f s: base wrench %s", elapsed, list(event.wrench))
            elif isinstance(event, ContactEvent):
                client.send_contact(event.contact, event.action.value)
                if event.action.value == "enable":
                    # A contact has no pose to command: stop streaming its target.
                    self.targets.pop(event.contact, None)
                log.info("t=%.2f s: %s %s", elapsed, event.action.value, event.contact)
            elif isinstance(event, PoseEvent):
                self._pose(client, event, elapsed)
        for name, (wrench, end) in list(self.pushes.items()):
            if elapsed >= end:
                del self.pushes[name]
            else:
                client.send_push(name, wrench)
        return [
            EffectorCommand(name, PoseMode.ABSOLUTE, False, target.position, target.orientation)
            for name, target in self.targets.items()
        ]

    def _pose(self, client: OperatorClient, event: PoseEvent, elapsed: float) -> None:
        status = client.latest_status()
        try:
            current = status.effector(event.effector) if status else None
        except KeyError:
            log.error("the robot has no effector %r", event.effector)
            return
        if event.position is not None:
            position = np.array(event.position)
        elif current is not None:
            position = current.position + np.array(event.offset)
        else:
            log.error("t=%.2f s: no status yet, cannot apply an offset to %s", elapsed, event.effector)
            return
        if event.orientation_wxyz is not None:
            w, x, y, z = event.orientation_wxyz
            orientation = np.array([x, y, z, w]) / np.linalg.norm(event.orientation_wxyz)
        elif event.effector in self.targets:
            orientation = self.targets[event.effector].orientation
        elif current is not None:
            orientation = current.orientation
        else:
            orientation = np.array([0.0, 0.0, 0.0, 1.0])
        self.targets[event.effector] = _Target(position, orientation)
        log.info("t=%.2f s: %s target %s", elapsed, event.effector, np.round(position, 3).tolist())

    def finished(self, elapsed: float) -> bool:
        """At the scenario's end, when it is to end the loop (``exit_at_end``)."""
        return self.exit_at_end and elapsed >= self.scenario.duration


class RobotClock:
    """Seconds of the robot's own time since it was started: its ticks (on ``status``) over its
    control rate. A scenario played on it keeps its timing in what the robot did — a robot
    service starved by the machine, or a simulation in lock-step slower than real time, slows
    the script down with it instead of having events overtake the motions they wait for."""

    def __init__(self, client: OperatorClient, rate_hz: float) -> None:
        self.client, self.rate = client, rate_hz
        self.origin: int | None = None  # the robot's ticks at time 0 (its first status read)

    def __call__(self) -> float:
        status = self.client.latest_status()
        if status is None:
            return 0.0
        if self.origin is None or status.ticks < self.origin:  # first status, or a restarted robot
            self.origin = status.ticks
        return (status.ticks - self.origin) / self.rate
