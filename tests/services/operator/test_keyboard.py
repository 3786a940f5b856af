"""The keyboard operator in a real terminal (a pty), driving a real robot service."""

from __future__ import annotations

import os
import pty
import struct
import subprocess
import sys
import threading
import time

import fcntl
import pytest
import termios

pytestmark = pytest.mark.integration


class Terminal:
    """A process on a pseudo-terminal of 40 x 130, its screen output collected."""

    def __init__(self, args: list[str]) -> None:
        master, slave = pty.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 130, 0, 0))
        self.process = subprocess.Popen(
            args, stdin=slave, stdout=slave, stderr=slave, start_new_session=True,
            env={**os.environ, "TERM": "xterm-256color", "PYTHONUNBUFFERED": "1"},
        )
        os.close(slave)
        self.master = master
        self.output = bytearray()
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        while True:
            try:
                data = os.read(self.master, 65536)
            except OSError:
                return
            if not data:
                return
            self.output += data

    def send(self, keys: str, pause: float = 0.05) -> None:
        for key in keys:
            os.write(self.master, key.encode())
            time.sleep(pause)

    def text(self) -> str:
        return self.output.decode(errors="replace")


def test_keys_move_the_selected_effector_and_the_screen_shows_the_robot(stack):
    stack.robot()
    observer = stack.client("observer")
    start = stack.wait_ready(observer).effector("left_hand").position
    terminal = Terminal([sys.executable, "-m", "seiko.services.cli", "operator", "--input", "keyboard",
                         "--name", "kb", "--connect", stack.endpoint])
    try:
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "kb", 20.0), terminal.text()
        assert stack.wait_until(lambda: "left_hand" in terminal.text() and "state" in terminal.text(), 10.0)
        terminal.send("\t\t")  # left_foot -> right_foot -> left_hand
        terminal.send("rrrrr")  # +5 cm in z, 1 cm per key
        assert stack.wait_until(
            lambda: observer.latest_status().effector("left_hand").position[2] - start[2] > 0.045, 10.0
        ), terminal.text()[-2000:]
        moved = observer.latest_status().effector("left_hand").position - start
        assert abs(moved[0]) < 0.01 and abs(moved[1]) < 0.01
        terminal.send("x")  # disabling a free hand is refused: the UI shows why
        assert stack.wait_until(lambda: "not in contact" in terminal.text(), 5.0)
        terminal.send("q")
        assert terminal.process.wait(10) == 0
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "", 5.0)
    finally:
        if terminal.process.poll() is None:
            terminal.process.kill()
        os.close(terminal.master)
