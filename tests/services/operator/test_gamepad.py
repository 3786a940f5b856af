"""The gamepad input on a real SDL joystick (SDL's virtual joystick), driving a real robot."""

from __future__ import annotations

import ctypes
import glob
import os
import threading
import time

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
        self.sdl, self.handle = sdl, sdl.SDL_JoystickOpen(index)
        for trigger in (2, 5):
            self.axis(trigger, -1.0)  # released

    def axis(self, index: int, value: float) -> None:
        self.sdl.SDL_JoystickSetVirtualAxis(self.handle, index, int(max(-1.0, min(1.0, value)) * 32767))
        self.sdl.SDL_JoystickUpdate()

    def button(self, index: int, pressed: bool) -> None:
        self.sdl.SDL_JoystickSetVirtualButton(self.handle, index, 1 if pressed else 0)
        self.sdl.SDL_JoystickUpdate()


def test_the_left_stick_moves_the_selected_hand_and_buttons_make_requests(stack):
    from seiko.services.operator.gamepad import PygameController, run_gamepad

    stack.robot()
    observer = stack.client("observer")
    start = stack.wait_ready(observer).effector("left_hand").position
    pad = VirtualController()
    stop = threading.Event()
    client = stack.client("pad")
    thread = threading.Thread(target=run_gamepad, args=(client, 100.0, stop, PygameController()), daemon=True)
    thread.start()
    try:
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "pad", 10.0)
        time.sleep(2.0)  # the robot's start-up fade-in
        pad.axis(1, -1.0)  # left stick forward: +x at 0.1 m/s
        time.sleep(1.5)
        pad.axis(1, 0.0)
        time.sleep(1.0)
        moved = observer.latest_status().effector("left_hand").position - start
        assert moved[0] > 0.08 and abs(moved[2]) < 0.02, moved
        settled = observer.latest_status().effector("left_hand").position
        time.sleep(0.5)
        assert abs(observer.latest_status().effector("left_hand").position[0] - settled[0]) < 2e-3
        pad.button(1, True)  # B: break a contact the free hand does not have
        time.sleep(0.05)
        pad.button(1, False)
        assert stack.wait_until(lambda: any("not in contact" in r for r, _ in observer.drain_rejections()), 3.0)
    finally:
        stop.set()
        thread.join(5)
