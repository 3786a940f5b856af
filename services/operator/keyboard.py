"""``seiko operator --input keyboard``: drive effectors from a terminal, watch the robot live.

Keys::

    tab / shift-tab   select the effector            w s / a d / r f   move its target ±x / ±y / ±z (world)
    j l / i k / u o   rotate it about z / y / x       [ ]               step size ÷2 / ×2
    space             re-anchor the target on the effector (drop the part it could not reach)
    e / x             make / break a contact         p                 push mode on / off
    + -               push harder / softer (N/s while held)           q                 quit

The screen shows the robot's state, lease, solve time, loop jitter, every effector's contact
phase and normal force, the most saturated constraints, and the robot's events and rejections.
"""

from __future__ import annotations

import curses
import threading
import time
from collections import deque
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from seiko.contact import ContactPhase
from seiko.protocol import EffectorCommand, PoseMode
from seiko.services.operator.client import OperatorClient

MOVES = {
    ord("w"): (0, 1.0), ord("s"): (0, -1.0), ord("a"): (1, 1.0), ord("d"): (1, -1.0),
    ord("r"): (2, 1.0), ord("f"): (2, -1.0),
}
TURNS = {
    ord("j"): (2, 1.0), ord("l"): (2, -1.0), ord("i"): (1, 1.0), ord("k"): (1, -1.0),
    ord("u"): (0, 1.0), ord("o"): (0, -1.0),
}
PHASES = {ContactPhase.DISABLED: "free", ContactPhase.ENABLING: "enabling", ContactPhase.ENABLED: "contact", ContactPhase.DISABLING: "disabling"}


@dataclass
class Target:
    position: np.ndarray
    rotation: np.ndarray


class KeyboardInput:
    """The key-to-command logic, separate from the screen so it can be driven in tests."""

    def __init__(self, client: OperatorClient, effectors: list[str]) -> None:
        self.client = client
        self.effectors = effectors
        self.selected = 0
        self.step = 0.01  # m per key press; the rotation step is 5 degrees per centimetre
        self.targets: dict[str, Target] = {}
        self.push: dict[str, bool] = {}
        self.force_rate = 0.0
        self.force_rate_until = 0.0
        self.messages: deque[str] = deque(maxlen=8)

    @property
    def effector(self) -> str:
        return self.effectors[self.selected]

    def _current(self, name: str) -> Target | None:
        status = self.client.latest_status()
        if status is None:
            return None
        try:
            pose = status.effector(name)
        except KeyError:
            return None
        return Target(pose.position.copy(), pin.Quaternion(pose.orientation).toRotationMatrix())

    def key(self, code: int) -> bool:
        """Handle one key; returns False to quit."""
        name = self.effector
        if code in (ord("q"), 27):
            return False
        if code == 9:
            self.selected = (self.selected + 1) % len(self.effectors)
        elif code == curses.KEY_BTAB:
            self.selected = (self.selected - 1) % len(self.effectors)
        elif code == ord("["):
            self.step = max(self.step / 2, 0.00125)
        elif code == ord("]"):
            self.step = min(self.step * 2, 0.16)
        elif code in MOVES or code in TURNS:
            target = self.targets.get(name) or self._current(name)
            if target is None:
                self.messages.append("no status from the robot yet")
                return True
            if code in MOVES:
                axis, sign = MOVES[code]
                target.position[axis] += sign * self.step
            else:
                axis, sign = TURNS[code]
                rotation_vector = np.zeros(3)
                rotation_vector[axis] = sign * np.radians(5.0) * self.step / 0.01
                target.rotation = pin.exp3(rotation_vector) @ target.rotation
            self.targets[name] = target
        elif code == ord(" "):
            current = self._current(name)
            if current is not None:
                self.targets[name] = current
        elif code in (ord("e"), ord("x")):
            action = "enable" if code == ord("e") else "disable"
            self.client.send_contact(name, action)
            self.targets.pop(name, None)
            self.messages.append(f"{action} {name}")
        elif code == ord("p"):
            self.push[name] = not self.push.get(name, False)
            self.client.send_contact(name, "push_on" if self.push[name] else "push_off")
            self.messages.append(f"push {'on' if self.push[name] else 'off'} {name}")
        elif code in (ord("+"), ord("=")):
            self.force_rate, self.force_rate_until = 10.0, time.monotonic() + 0.15
        elif code == ord("-"):
            self.force_rate, self.force_rate_until = -10.0, time.monotonic() + 0.15
        return True

    def commands(self) -> list[EffectorCommand]:
        commands = [
            EffectorCommand(name, PoseMode.ABSOLUTE, False, target.position, pin.Quaternion(target.rotation).coeffs())
            for name, target in self.targets.items()
        ]
        if time.monotonic() < self.force_rate_until:
            name = self.effector
            entry = next((c for c in commands if c.name == name), None)
            if entry is None:
                commands.append(EffectorCommand(name, PoseMode.NONE, normal_force_rate=self.force_rate))
            else:
                entry.normal_force_rate = self.force_rate
        return commands


def _draw(screen, ui: KeyboardInput) -> None:
    status = ui.client.latest_status()
    screen.erase()
    rows, cols = screen.getmaxyx()

    def line(y: int, text: str, attr: int = 0) -> None:
        if y < rows - 1:
            screen.addnstr(y, 0, text, cols - 1, attr)

    line(0, f"seiko operator {ui.client.identity}  ->  {ui.client.keys.prefix}", curses.A_BOLD)
    if status is None:
        line(2, "waiting for the robot's status ...")
    else:
        line(1, f"state {status.state:<9} lease {status.lease_holder or '-':<16} step {status.step_time_us:5.0f} us  "
                f"solve {status.solve_time_us:5.0f} us  jitter p99 {status.period_p99_us:4.0f} us  overruns {status.overruns}")
        line(2, f"max torque ratio {status.max_torque_ratio:.2f}   base residual {status.base_residual:.1e} N   step {ui.step * 100:.2f} cm")
        for i, effector in enumerate(status.effectors):
            marker = ">" if effector.name == ui.effector else " "
            commanded = "commanded" if effector.name in ui.targets else ""
            line(4 + i, f"{marker} {effector.name:<14} {PHASES[effector.phase]:<10} {effector.normal_force:7.1f} N  "
                        f"at {np.array2string(effector.position, precision=3, suppress_small=True):<26} {commanded}",
                 curses.A_REVERSE if marker == ">" else 0)
        y = 5 + len(status.effectors)
        line(y, "most saturated: " + ", ".join(f"{name} {value:.2f}" for name, value in status.ratios[:5]))
        line(y + 1, "active: " + ", ".join(status.active[:6]))
    y = rows - 12
    line(y, "w/s a/d r/f move  j/l i/k u/o rotate  [ ] step  space re-anchor  e/x contact  p push  +/- force  tab select  q quit",
         curses.A_DIM)
    for i, message in enumerate(list(ui.messages)[-8:]):
        line(y + 2 + i, message)
    screen.refresh()


def run_keyboard(client: OperatorClient, rate: float, stop: threading.Event) -> int:
    if not client.acquire():
        return 1
    status = client.wait_for_status(3.0)
    effectors = [e.name for e in status.effectors] if status else []
    if not effectors:
        return 1
    ui = KeyboardInput(client, effectors)

    def loop(screen) -> None:
        curses.curs_set(0)
        screen.nodelay(True)
        screen.keypad(True)
        period = 1.0 / rate
        last_draw = 0.0
        while not stop.is_set():
            code = screen.getch()
            while code != -1:
                if not ui.key(code):
                    return
                code = screen.getch()
            client.send_effectors(ui.commands())
            for reason, count in client.drain_rejections():
                ui.messages.append(f"rejected: {reason} (x{count})")
            for event in client.drain_events():
                ui.messages.append(f"robot: {event}")
            if time.monotonic() - last_draw > 0.1:
                _draw(screen, ui)
                last_draw = time.monotonic()
            time.sleep(period)

    curses.wrapper(loop)
    client.release()
    return 0
