"""``seiko operator --input gamepad``: drive effectors with a game controller (pygame / SDL).

Default layout (an Xbox-style controller as SDL reports it; see ``GamepadLayout``)::

    left stick          move the selected effector in the horizontal plane (forward = +x world)
    triggers            down (left) / up (right)
    right stick         yaw / pitch rates
    LB / RB             select the previous / next effector
    A / B               make / break a contact           X   push mode on / off
    D-pad up / down     push harder / softer             Y   re-anchor on the effector

Sticks command *velocities* (PoseMode.NONE entries): the robot integrates them into the
effector's target inside its command filter, so releasing the stick stops the motion and
nothing winds up against a feasibility boundary. ``GamepadInput`` runs in the operator loop
(``loop``), which keeps the lease and logs what the robot rejects.
"""

from __future__ import annotations

import logging
import os
import threading
from dataclasses import dataclass

import numpy as np

from seiko.contact import ContactPhase
from seiko.protocol import EffectorCommand, PoseMode, Status
from seiko.services.operator.client import OperatorClient
from seiko.services.operator.loop import run, start
from seiko.services.usage import UsageError

log = logging.getLogger("seiko.operator")


@dataclass(frozen=True)
class GamepadLayout:
    """Axis and button indices, and the command scaling."""

    left_x: int = 0
    left_y: int = 1
    left_trigger: int = 2
    right_x: int = 3
    right_y: int = 4
    right_trigger: int = 5
    button_a: int = 0
    button_b: int = 1
    button_x: int = 2
    button_y: int = 3
    button_lb: int = 4
    button_rb: int = 5
    deadband: float = 0.1  # of full stick travel
    max_linear_velocity: float = 0.1  # m/s at full travel
    max_angular_velocity: float = 0.5  # rad/s
    force_rate: float = 10.0  # N/s, D-pad push command


@dataclass
class GamepadState:
    """One reading of the controller: axes in [-1, 1] (triggers from -1 released to 1 pressed),
    buttons pressed or not, the D-pad as (x, y) in {-1, 0, 1}."""

    axes: list[float]
    buttons: list[bool]
    hat: tuple[int, int] = (0, 0)


def _deadband(value: float, width: float) -> float:
    if abs(value) <= width:
        return 0.0
    return float(np.sign(value)) * (abs(value) - width) / (1.0 - width)


class GamepadMapping:
    """Controller readings → effector commands and contact requests (no device access)."""

    def __init__(self, client: OperatorClient, effectors: list[str], free: list[str], layout: GamepadLayout = GamepadLayout()) -> None:
        self.client = client
        self.effectors = effectors
        self.layout = layout
        self.selected = effectors.index(free[0]) if free else 0
        self.push: dict[str, bool] = {}
        self._previous: list[bool] = []

    @property
    def effector(self) -> str:
        return self.effectors[self.selected]

    def _pressed(self, state: GamepadState, index: int) -> bool:
        """True on the reading where the button goes down."""
        now = index < len(state.buttons) and state.buttons[index]
        before = index < len(self._previous) and self._previous[index]
        return now and not before

    def update(self, state: GamepadState) -> list[EffectorCommand]:
        layout = self.layout
        if self._pressed(state, layout.button_rb):
            self.selected = (self.selected + 1) % len(self.effectors)
        if self._pressed(state, layout.button_lb):
            self.selected = (self.selected - 1) % len(self.effectors)
        name = self.effector
        if self._pressed(state, layout.button_a):
            self.client.send_contact(name, "enable")
        if self._pressed(state, layout.button_b):
            self.client.send_contact(name, "disable")
        if self._pressed(state, layout.button_x):
            self.push[name] = not self.push.get(name, False)
            self.client.send_contact(name, "push_on" if self.push[name] else "push_off")
        reanchor = self._pressed(state, layout.button_y)
        self._previous = list(state.buttons)

        def axis(index: int) -> float:
            return _deadband(state.axes[index], layout.deadband) if index < len(state.axes) else 0.0

        def trigger(index: int) -> float:  # -1 released .. 1 pressed → 0 .. 1
            return max(0.0, (state.axes[index] + 1.0) / 2.0 - layout.deadband) if index < len(state.axes) else 0.0

        linear = layout.max_linear_velocity * np.array(
            [-axis(layout.left_y), -axis(layout.left_x), trigger(layout.right_trigger) - trigger(layout.left_trigger)]
        )
        angular = layout.max_angular_velocity * np.array([0.0, -axis(layout.right_y), -axis(layout.right_x)])
        force_rate = layout.force_rate * state.hat[1]
        if reanchor:
            status = self.client.latest_status()
            if status is not None:
                pose = status.effector(name)
                return [EffectorCommand(name, PoseMode.ABSOLUTE, False, pose.position, pose.orientation)]
        if not (np.any(linear) or np.any(angular) or force_rate):
            return []
        return [EffectorCommand(name, PoseMode.NONE, False, linear_velocity=linear, angular_velocity=angular,
                                normal_force_rate=float(force_rate))]


class PygameController:
    """Reads the first controller SDL sees (pygame joystick API, no window needed)."""

    def __init__(self, index: int = 0) -> None:
        os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
        os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
        os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")  # its banner is not our output
        try:
            import pygame
        except ImportError:
            raise UsageError("--input gamepad needs pygame: pip install 'seiko-teleop[gamepad]'") from None

        self.pygame = pygame
        pygame.init()
        pygame.joystick.init()
        pygame.event.pump()
        if pygame.joystick.get_count() <= index:
            raise UsageError("no game controller found (is it plugged in? see `ls /dev/input`)")
        self.joystick = pygame.joystick.Joystick(index)
        self.joystick.init()

    @property
    def name(self) -> str:
        return self.joystick.get_name()

    def read(self) -> GamepadState:
        self.pygame.event.pump()
        j = self.joystick
        hat = j.get_hat(0) if j.get_numhats() else (0, 0)
        return GamepadState(
            [j.get_axis(i) for i in range(j.get_numaxes())],
            [bool(j.get_button(i)) for i in range(j.get_numbuttons())],
            tuple(hat),
        )


class GamepadInput:
    """A controller read every period through its ``GamepadMapping``: the loop's ``InputSource``."""

    name = "gamepad"

    def __init__(self, controller: PygameController, mapping: GamepadMapping) -> None:
        self.controller, self.mapping = controller, mapping
        self.selected = mapping.effector

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        commands = self.mapping.update(self.controller.read())
        if self.mapping.effector != self.selected:
            self.selected = self.mapping.effector
            log.info("selected %s", self.selected)
        return commands

    def finished(self, elapsed: float) -> bool:
        return False


def gamepad_input(client: OperatorClient, status: Status, controller: PygameController | None = None) -> GamepadInput:
    """The first controller (or ``controller``), driving the effectors ``status`` lists; the
    first free one selected."""
    controller = controller or PygameController()
    effectors = [e.name for e in status.effectors]
    free = [e.name for e in status.effectors if e.phase is ContactPhase.DISABLED]
    source = GamepadInput(controller, GamepadMapping(client, effectors, free))
    log.info("gamepad %r driving %s (selected: %s)", controller.name, client.keys.prefix, source.selected)
    return source


def run_gamepad(client: OperatorClient, rate: float, stop: threading.Event, controller: PygameController | None = None) -> int:
    """Acquire the lease and drive the robot with a controller until ``stop``, then release."""
    status = start(client, stop)
    if status is None:
        return 0 if stop.is_set() else 1
    try:
        return run(client, gamepad_input(client, status, controller), rate, stop)
    finally:
        client.release()
