"""``seiko operator --input keyboard``: drive effectors from a terminal, watch the robot live.

The keys are ``KEYS``, one table that both the input dispatches on and the ``?`` help overlay
is written from (``help_lines``): select an effector, move and turn its target (world frame),
change the step, re-anchor, make or break contacts, push mode, quit.

The screen shows the robot's state, the lease (held, or lost and why, and what the operator
does about it: ``LeaseKeeper.line``), solve time, loop jitter, every effector's contact phase
and normal force, the most saturated constraints, and the operator's log: the robot's events
and rejections, the lease's losses and recoveries.
"""

from __future__ import annotations

import curses
import logging
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from queue import Empty, SimpleQueue

import numpy as np
import pinocchio as pin

from seiko.contact import ContactPhase
from seiko.protocol import EffectorCommand, PoseMode
from seiko.services.operator.client import OperatorClient
from seiko.services.operator.lease_keeper import LeaseKeeper
from seiko.services.operator.loop import run

log = logging.getLogger("seiko.operator")

PHASES = {ContactPhase.DISABLED: "free", ContactPhase.ENABLING: "enabling", ContactPhase.ENABLED: "contact", ContactPhase.DISABLING: "disabling"}
ROTATION_PER_STEP = np.radians(5.0) / 0.01  # rad of turn per m of step: 5 degrees a centimetre
FORCE_RATE = 10.0  # N/s while + or - is held (key repeat)
FORCE_RATE_HOLD = 0.15  # s a + or - press keeps acting: longer than the key repeat's period
ESCAPE = 27
KEY_NAMES = {9: "tab", curses.KEY_BTAB: "shift-tab", ESCAPE: "esc", ord(" "): "space"}


@dataclass
class Target:
    position: np.ndarray
    rotation: np.ndarray


class KeyboardInput:
    """The key-to-command logic, apart from the screen: keys go in through ``press`` (from any
    thread), the operator loop takes them and the commands in ``update`` (its ``InputSource``)."""

    name = "keyboard"

    def __init__(self, client: OperatorClient, effectors: list[str]) -> None:
        self.client = client
        self.effectors = effectors
        self.selected = 0
        self.step = 0.01  # m per key press
        self.targets: dict[str, Target] = {}
        self.push: dict[str, bool] = {}
        self.force_rate = 0.0
        self.force_rate_until = 0.0
        self.show_help = False
        self.quit = False
        self.messages: deque[str] = deque(maxlen=8)  # what the screen shows under the effectors
        self._keys: SimpleQueue[int] = SimpleQueue()

    @property
    def effector(self) -> str:
        return self.effectors[self.selected]

    def press(self, code: int) -> None:
        """A key, handled at the loop's next period (``key``)."""
        self._keys.put(code)

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        while not self.quit:
            try:
                code = self._keys.get_nowait()
            except Empty:
                break
            self.quit = not self.key(code)
        return self.commands()

    def finished(self, elapsed: float) -> bool:
        return self.quit

    def key(self, code: int) -> bool:
        """Handle one key (``KEYS``); returns False to quit. With the help shown, any key hides it."""
        if self.show_help:
            self.show_help = False
            return True
        found = KEYMAP.get(code)
        if found is None:
            return True
        binding, index = found
        args = binding.args[index] if binding.args else ()
        return binding.action(self, *args) is not False

    # --- what the keys do (``KEYS``) ------------------------------------------------------------

    def select(self, offset: int) -> None:
        self.selected = (self.selected + offset) % len(self.effectors)

    def scale_step(self, factor: float) -> None:
        self.step = min(max(self.step * factor, 0.00125), 0.16)

    def _current(self, name: str) -> Target | None:
        status = self.client.latest_status()
        if status is None:
            return None
        try:
            pose = status.effector(name)
        except KeyError:
            return None
        return Target(pose.position.copy(), pin.Quaternion(pose.orientation).toRotationMatrix())

    def _target(self) -> Target | None:
        target = self.targets.get(self.effector) or self._current(self.effector)
        if target is None:
            log.warning("no status from the robot yet")
        return target

    def move(self, axis: int, sign: float) -> None:
        target = self._target()
        if target is not None:
            target.position[axis] += sign * self.step
            self.targets[self.effector] = target

    def turn(self, axis: int, sign: float) -> None:
        target = self._target()
        if target is not None:
            rotation_vector = np.zeros(3)
            rotation_vector[axis] = sign * ROTATION_PER_STEP * self.step
            target.rotation = pin.exp3(rotation_vector) @ target.rotation  # on the left: about the world axis
            self.targets[self.effector] = target

    def reanchor(self) -> None:
        current = self._current(self.effector)
        if current is not None:
            self.targets[self.effector] = current

    def contact(self, action: str) -> None:
        name = self.effector
        self.client.send_contact(name, action)
        self.targets.pop(name, None)  # a contact has no pose to command
        log.info("%s %s", action, name)

    def toggle_push(self) -> None:
        name = self.effector
        self.push[name] = not self.push.get(name, False)
        self.client.send_contact(name, "push_on" if self.push[name] else "push_off")
        log.info("push %s %s", "on" if self.push[name] else "off", name)

    def push_force(self, rate: float) -> None:
        self.force_rate, self.force_rate_until = rate, time.monotonic() + FORCE_RATE_HOLD

    def toggle_help(self) -> None:
        self.show_help = not self.show_help

    def end(self) -> bool:
        return False

    # --- the commands of a period ------------------------------------------------------------

    def commands(self) -> list[EffectorCommand]:
        commands = [
            EffectorCommand(name, PoseMode.ABSOLUTE, False, target.position.copy(), pin.Quaternion(target.rotation).coeffs())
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


@dataclass(frozen=True)
class Binding:
    """Keys that do one thing: the i-th key calls ``action`` with ``args[i]`` (or with nothing)."""

    keys: tuple[int, ...]
    does: str
    action: Callable[..., bool | None]
    args: tuple[tuple, ...] = ()


def _codes(*keys: str | int) -> tuple[int, ...]:
    return tuple(ord(k) if isinstance(k, str) else k for k in keys)


KEYS: tuple[Binding, ...] = (
    Binding(_codes(9, curses.KEY_BTAB), "select the next / previous effector", KeyboardInput.select, ((1,), (-1,))),
    Binding(_codes("w", "s"), "move the target +x / -x (world: forward / back)", KeyboardInput.move, ((0, 1.0), (0, -1.0))),
    Binding(_codes("a", "d"), "move the target +y / -y (world: left / right)", KeyboardInput.move, ((1, 1.0), (1, -1.0))),
    Binding(_codes("r", "f"), "move the target +z / -z (world: up / down)", KeyboardInput.move, ((2, 1.0), (2, -1.0))),
    Binding(_codes("j", "l"), "turn the target about world z, + / -", KeyboardInput.turn, ((2, 1.0), (2, -1.0))),
    Binding(_codes("i", "k"), "turn the target about world y, + / -", KeyboardInput.turn, ((1, 1.0), (1, -1.0))),
    Binding(_codes("u", "o"), "turn the target about world x, + / -", KeyboardInput.turn, ((0, 1.0), (0, -1.0))),
    Binding(_codes("[", "]"), "step / 2, step x 2 (a turn is 5 degrees per cm of step)", KeyboardInput.scale_step, ((0.5,), (2.0,))),
    Binding(_codes(" "), "re-anchor the target on the effector (drop what it could not reach)", KeyboardInput.reanchor),
    Binding(_codes("e", "x"), "make / break a contact where the effector is", KeyboardInput.contact, (("enable",), ("disable",))),
    Binding(_codes("p"), "push mode on / off (a contact's normal force follows + and -)", KeyboardInput.toggle_push),
    Binding(_codes("+", "=", "-"), f"push harder / harder / softer ({FORCE_RATE:.0f} N/s while held)", KeyboardInput.push_force,
            ((FORCE_RATE,), (FORCE_RATE,), (-FORCE_RATE,))),
    Binding(_codes("?"), "this help (any key hides it)", KeyboardInput.toggle_help),
    Binding(_codes("q", ESCAPE), "quit (the lease is released)", KeyboardInput.end),
)
KEYMAP: dict[int, tuple[Binding, int]] = {code: (binding, i) for binding in KEYS for i, code in enumerate(binding.keys)}

MODES = (
    "targets are absolute poses, world frame (x forward, y left, z up), bounded and filtered by the robot",
    "contact phases: " + " -> ".join(PHASES.values()) + " (a contact takes no pose: break it to move the effector)",
    "robot states: running, frozen (no live command: targets held), holding (a fault: the last feasible reference)",
)


def key_name(code: int) -> str:
    return KEY_NAMES.get(code, chr(code))


def help_lines() -> list[str]:
    """The help overlay: every binding of ``KEYS``, then the frames and modes."""
    width = max(len(" ".join(key_name(c) for c in b.keys)) for b in KEYS)
    lines = ["keys"]
    lines += [f"  {' '.join(key_name(c) for c in b.keys):<{width}}  {b.does}" for b in KEYS]
    lines += ["", "frames and modes"]
    lines += [f"  {mode}" for mode in MODES]
    return lines


# --- the terminal ----------------------------------------------------------------------------------


class _ScreenLog(logging.Handler):
    """The operator's log, on the screen (curses owns the terminal: printed lines would tear it)."""

    def __init__(self, messages: deque[str]) -> None:
        super().__init__()
        self.messages = messages

    def emit(self, record: logging.LogRecord) -> None:
        mark = "! " if record.levelno >= logging.WARNING else ""
        self.messages.append(mark + record.getMessage())


@contextmanager
def _log_to(messages: deque[str]) -> Iterator[None]:
    root = logging.getLogger()
    saved = root.handlers[:]
    root.handlers = [_ScreenLog(messages)]
    try:
        yield
    finally:
        root.handlers = saved


class KeyboardScreen:
    """The keyboard input on a curses screen: its keys into ``KeyboardInput``, the robot's state
    drawn at 10 Hz; the loop's ``InputSource``."""

    name = "keyboard"

    def __init__(self, screen, ui: KeyboardInput, keeper: LeaseKeeper) -> None:
        self.screen, self.ui, self.keeper = screen, ui, keeper
        self.last_draw = 0.0

    def update(self, client: OperatorClient, elapsed: float) -> list[EffectorCommand]:
        code = self.screen.getch()
        while code != -1:
            self.ui.press(code)
            code = self.screen.getch()
        commands = self.ui.update(client, elapsed)
        if time.monotonic() - self.last_draw > 0.1:
            _draw(self.screen, self.ui, self.keeper)
            self.last_draw = time.monotonic()
        return commands

    def finished(self, elapsed: float) -> bool:
        return self.ui.finished(elapsed)


def _draw(screen, ui: KeyboardInput, keeper: LeaseKeeper) -> None:
    status = ui.client.latest_status()
    screen.erase()
    rows, cols = screen.getmaxyx()

    def line(y: int, text: str, attr: int = 0, x: int = 0) -> None:
        if y < rows - 1 and x < cols - 1:
            screen.addnstr(y, x, text, cols - 1 - x, attr)

    line(0, f"seiko operator {ui.client.identity}  ->  {ui.client.keys.prefix}", curses.A_BOLD)
    line(1, keeper.line(), curses.A_BOLD if keeper.holding else curses.A_REVERSE)
    if status is None:
        line(3, "waiting for the robot's status ...")
    else:
        line(2, f"state {status.state:<9} lease {status.lease_holder or '-':<16} step {status.step_time_us:5.0f} us  "
                f"solve {status.solve_time_us:5.0f} us  jitter p99 {status.period_p99_us:4.0f} us  overruns {status.overruns}")
        line(3, f"max torque ratio {status.max_torque_ratio:.2f}   base residual {status.base_residual:.1e} N   step {ui.step * 100:.2f} cm")
        for i, effector in enumerate(status.effectors):
            marker = ">" if effector.name == ui.effector else " "
            commanded = "commanded" if effector.name in ui.targets else ""
            push = "push" if ui.push.get(effector.name) else ""
            line(5 + i, f"{marker} {effector.name:<14} {PHASES[effector.phase]:<10} {effector.normal_force:7.1f} N  "
                        f"at {np.array2string(effector.position, precision=3, suppress_small=True):<26} {commanded} {push}",
                 curses.A_REVERSE if marker == ">" else 0)
        y = 6 + len(status.effectors)
        line(y, "most saturated: " + ", ".join(f"{name} {value:.2f}" for name, value in status.ratios[:5]))
        line(y + 1, "active: " + ", ".join(status.active[:6]))
    y = rows - 11
    line(y, "? keys, frames and modes   q quit", curses.A_DIM)
    for i, message in enumerate(list(ui.messages)[-8:]):
        line(y + 2 + i, message)
    if ui.show_help:
        lines = help_lines()
        width = min(cols - 2, max(len(text) for text in lines) + 4)
        top = max(0, (rows - len(lines) - 2) // 2)
        left = max(0, (cols - width) // 2)
        for i, text in enumerate(["", *lines, ""]):
            line(top + i, f"  {text}".ljust(width), curses.A_REVERSE, x=left)
    screen.refresh()


def run_keyboard(
    client: OperatorClient, effectors: list[str], rate: float, stop: threading.Event, clock: Callable[[], float] | None = None,
) -> int:
    """The keyboard operator on this terminal, until ``q`` or ``stop``; the lease is held already."""
    ui = KeyboardInput(client, effectors)
    keeper = LeaseKeeper(client)

    def loop(screen) -> int:
        curses.curs_set(0)
        screen.nodelay(True)
        screen.keypad(True)
        return run(client, KeyboardScreen(screen, ui, keeper), rate, stop, clock, keeper)

    with _log_to(ui.messages):
        return curses.wrapper(loop)
