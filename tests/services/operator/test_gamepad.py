"""The gamepad input on a real SDL joystick (SDL's virtual joystick), driving a real robot, and
getting its lease back from a restarted one."""

from __future__ import annotations

import ctypes
import glob
import logging
import os
import signal
import threading
from collections.abc import Iterator

import numpy as np
import pytest

pytestmark = pytest.mark.integration

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
pygame = pytest.importorskip("pygame")


class VirtualController:
    """An SDL virtual game controller: 6 axes, 12 buttons, 1 hat, driven by the test."""

    def __init__(self) -> None:
        pygame.init()
        pygame.joystick.init()
        library = glob.glob(os.path.join(os.path.dirname(pygame.__file__), "..", "pygame.libs", "libSDL2-*"))
        sdl = ctypes.CDLL(library[0]) if library else ctypes.CDLL("libSDL2-2.0.so.0")
        sdl.SDL_JoystickOpen.restype = ctypes.c_void_p
        sdl.SDL_JoystickSetVirtualAxis.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_int16]
        sdl.SDL_JoystickSetVirtualButton.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_uint8]
        index = sdl.SDL_JoystickAttachVirtual(2, 6, 12, 1)  # SDL_JOYSTICK_TYPE_GAMECONTROLLER
        assert index >= 0
        self.sdl, self.index, self.handle = sdl, index, sdl.SDL_JoystickOpen(index)
        for trigger in (2, 5):
            self.axis(trigger, -1.0)  # released

    def axis(self, index: int, value: float) -> None:
        self.sdl.SDL_JoystickSetVirtualAxis(self.handle, index, int(max(-1.0, min(1.0, value)) * 32767))
        self.sdl.SDL_JoystickUpdate()

    def button(self, index: int, pressed: bool) -> None:
        self.sdl.SDL_JoystickSetVirtualButton(self.handle, index, 1 if pressed else 0)
        self.sdl.SDL_JoystickUpdate()

    def close(self) -> None:
        self.sdl.SDL_JoystickClose(ctypes.c_void_p(self.handle))
        self.sdl.SDL_JoystickDetachVirtual(self.index)


@pytest.fixture
def pad() -> Iterator[VirtualController]:
    controller = VirtualController()
    try:
        yield controller
    finally:
        controller.close()


class Rest:
    """Whether a hand is at rest on the robot's own clock: it moved less than ``tolerance`` over
    the last ``ticks`` control ticks (statuses carry both, whatever the machine's load)."""

    def __init__(self, observer, name: str, ticks: int = 250, tolerance: float = 2e-3) -> None:
        self.observer, self.name, self.ticks, self.tolerance = observer, name, ticks, tolerance
        self.seen: list[tuple[int, np.ndarray]] = []

    def __call__(self) -> bool:
        status = self.observer.latest_status()
        self.seen.append((status.ticks, status.effector(self.name).position))
        earlier = [position for ticks, position in self.seen if status.ticks - ticks >= self.ticks]
        return bool(earlier) and float(np.linalg.norm(self.seen[-1][1] - earlier[-1])) < self.tolerance


def test_the_left_stick_moves_the_selected_hand_and_buttons_make_requests(stack, pad):
    from seiko.services.operator.gamepad import PygameController, run_gamepad

    stack.robot()
    observer = stack.client("observer")
    start = stack.wait_ready(observer).effector("left_hand").position
    stop = threading.Event()
    client = stack.client("pad")
    thread = threading.Thread(target=run_gamepad, args=(client, 100.0, stop, PygameController(pad.index)), daemon=True)
    thread.start()
    try:
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "pad", 30.0)
        hand = lambda: observer.latest_status().effector("left_hand").position - start  # noqa: E731
        pad.axis(1, -1.0)  # left stick forward: +x at 0.1 m/s
        assert stack.wait_until(lambda: hand()[0] > 0.08, 30.0)
        pad.axis(1, 0.0)
        released = hand()
        assert abs(released[2]) < 0.02, released
        assert stack.wait_until(Rest(observer, "left_hand"), 30.0), "the hand stops with the stick"
        assert hand()[0] - released[0] < 0.03, "the velocity command ended with the stick"
        pad.button(1, True)  # B: break a contact the free hand does not have
        assert stack.wait_until(lambda: any("not in contact" in r for r, _ in observer.drain_rejections()), 10.0)
        pad.button(1, False)
    finally:
        stop.set()
        thread.join(10)


def test_the_gamepad_operator_gets_its_lease_back_from_a_restarted_robot_and_drives_it(stack, pad, caplog):
    from seiko.services.operator.gamepad import PygameController, run_gamepad

    caplog.set_level(logging.INFO, logger="seiko.operator")
    stack.robot(name="robot-1")
    observer = stack.client("observer")
    stack.wait_ready(observer)
    stop = threading.Event()
    client = stack.client("pad")
    thread = threading.Thread(target=run_gamepad, args=(client, 100.0, stop, PygameController(pad.index)), daemon=True)
    thread.start()
    try:
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "pad", 30.0)
        stack.processes.pop(0).stop(signal.SIGTERM)  # (out of the stack: wait_ready checks the live ones)
        observer.status = None
        stack.robot(name="robot-2")
        begin = stack.wait_ready(observer, timeout=90.0).effector("left_hand").position
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "pad", 60.0), caplog.text
        assert "lease lost (robot restarted)" in caplog.text and "pad holds the lease of seiko/robot again" in caplog.text
        pad.axis(1, -1.0)  # left stick forward: +x at 0.1 m/s
        assert stack.wait_until(lambda: observer.latest_status().effector("left_hand").position[0] - begin[0] > 0.05, 30.0)
        pad.axis(1, 0.0)
    finally:
        stop.set()
        thread.join(10)
