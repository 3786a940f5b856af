"""The keyboard operator: its key table and the help written from it (in-process), its input
driven in-process through a stall that costs it the lease, and the real terminal UI (a pty)
driving a real robot service, stopped and continued."""

from __future__ import annotations

import os
import pty
import signal
import struct
import subprocess
import sys
import threading
import time

import fcntl
import pytest
import termios

from seiko.services.operator.keyboard import KEYMAP, KEYS, MODES, PHASES, KeyboardInput, help_lines, key_name
from seiko.services.operator.lease_keeper import LeaseKeeper, LossCause
from seiko.services.operator.loop import run, start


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

    def text(self, since: int = 0) -> str:
        return self.output[since:].decode(errors="replace")


class FakeClient:
    """Enough of a client for keys that need no robot."""

    def __init__(self) -> None:
        self.sent: list[tuple[str, str]] = []

    def send_contact(self, effector: str, action: str) -> None:
        self.sent.append((effector, action))

    def latest_status(self):
        return None


def test_every_key_of_the_table_is_in_the_help_and_the_help_has_the_frames_and_modes():
    lines = help_lines()
    text = "\n".join(lines)
    for binding in KEYS:
        names = " ".join(key_name(code) for code in binding.keys)
        assert any(line.strip().startswith(names) and binding.does in line for line in lines), names
    assert len(KEYMAP) == sum(len(b.keys) for b in KEYS), "a key bound twice"
    assert all(not b.args or len(b.args) == len(b.keys) for b in KEYS), "one argument tuple per key"
    assert "world" in text and all(mode in text for mode in MODES)
    assert all(phase in text for phase in PHASES.values())


def test_keys_are_dispatched_from_the_table_and_the_help_hides_on_any_key():
    ui = KeyboardInput(FakeClient(), ["left_foot", "right_foot", "left_hand"])
    assert ui.key(ord("?")) and ui.show_help
    assert ui.key(ord("q")) and not ui.show_help, "a key with the help shown only hides it"
    ui.key(9)
    ui.key(9)
    assert ui.effector == "left_hand"
    ui.key(ord("]"))
    assert ui.step == pytest.approx(0.02)
    ui.key(ord("e"))
    ui.key(ord("p"))
    assert ui.client.sent == [("left_hand", "enable"), ("left_hand", "push_on")]
    assert ui.key(ord("Z")), "an unbound key does nothing"
    ui.press(ord("q"))
    assert ui.update(ui.client, 0.0) == [] and ui.finished(0.0)


class Stalling:
    """An input whose loop the test can stall (a frozen UI thread, a starved machine): its
    process and Zenoh session stay alive, its commands stop."""

    name = "keyboard"

    def __init__(self, source: KeyboardInput) -> None:
        self.source = source
        self.stalled = threading.Event()

    def update(self, client, elapsed):
        while self.stalled.is_set():
            time.sleep(0.01)
        return self.source.update(client, elapsed)

    def finished(self, elapsed: float) -> bool:
        return self.source.finished(elapsed)


@pytest.mark.integration
def test_a_stalled_keyboard_operator_gets_its_lease_back_and_its_keys_move_the_robot_again(stack):
    stack.robot()
    observer = stack.client("observer")
    stack.wait_ready(observer)
    client = stack.client("kb")
    status = start(client, threading.Event(), timeout=30.0)
    assert status is not None
    ui = KeyboardInput(client, [e.name for e in status.effectors])
    source, keeper, stop = Stalling(ui), LeaseKeeper(client), threading.Event()
    thread = threading.Thread(target=run, args=(client, source, 100.0, stop), kwargs={"keeper": keeper}, daemon=True)
    thread.start()
    try:
        assert stack.wait_until(lambda: (s := observer.latest_status()).lease_holder == "kb" and s.state == "running", 30.0)
        source.stalled.set()
        # Silent for the robot's 2 s: it ends the lease (the liveliness token stays: the process lives).
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "", 30.0)
        source.stalled.clear()
        assert stack.wait_until(lambda: keeper.recoveries == 1 and observer.latest_status().lease_holder == "kb", 30.0), keeper.line()
        # The idle timeout — unless this starved machine also kept the test's Zenoh session from
        # its keep-alives for the 1 s Zenoh lease: then the robot saw the operator's token go first.
        assert keeper.loss.cause in (LossCause.IDLE_TIMEOUT, LossCause.CONNECTION_LOST), keeper.loss
        assert keeper.line() == f"lease held (again, after: {keeper.loss.cause.value})"
        begin = observer.latest_status().effector("left_hand").position
        for code in (9, 9, *[ord("r")] * 5):  # left_foot -> right_foot -> left_hand; +5 cm in z
            ui.press(code)
        assert stack.wait_until(lambda: observer.latest_status().effector("left_hand").position[2] - begin[2] > 0.045, 30.0)
    finally:
        stop.set()
        thread.join(10)


@pytest.mark.integration
def test_the_terminal_ui_moves_the_robot_shows_its_help_and_recovers_from_a_stop(stack):
    stack.robot()
    observer = stack.client("observer")
    begin = stack.wait_ready(observer).effector("left_hand").position
    terminal = Terminal([sys.executable, "-m", "seiko.services.cli", "operator", "--input", "keyboard",
                         "--name", "kb", "--connect", stack.endpoint])
    try:
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "kb", 60.0), terminal.text()
        assert stack.wait_until(lambda: "left_hand" in terminal.text() and "lease held" in terminal.text(), 30.0)
        terminal.send("\t\t")  # left_foot -> right_foot -> left_hand
        terminal.send("rrrrr")  # +5 cm in z, 1 cm per key
        assert stack.wait_until(
            lambda: observer.latest_status().effector("left_hand").position[2] - begin[2] > 0.045, 30.0
        ), terminal.text()[-2000:]
        moved = observer.latest_status().effector("left_hand").position - begin
        assert abs(moved[0]) < 0.01 and abs(moved[1]) < 0.01
        terminal.send("x")  # disabling a free hand is refused: the UI shows why
        assert stack.wait_until(lambda: "not in contact" in terminal.text(), 10.0)
        mark = len(terminal.output)
        terminal.send("?")
        assert stack.wait_until(lambda: "frames and modes" in terminal.text(mark), 10.0)
        terminal.send(" ")  # hides the help (and does nothing else)

        # A stop longer than the robot's lease: it ends the lease; continued, the operator asks again.
        os.kill(terminal.process.pid, signal.SIGSTOP)
        try:
            assert stack.wait_until(lambda: observer.latest_status().lease_holder == "", 30.0)
        finally:
            os.kill(terminal.process.pid, signal.SIGCONT)
        mark = len(terminal.output)
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "kb", 60.0), terminal.text()[-2000:]
        # (curses rewrites only what changed on the screen: look for words, not whole lines)
        # The cause stays on the lease line once it is held again. The "lease lost (...)" line itself
        # may never be drawn: the lease can come back within one redraw (CI run 350, the robot
        # answering at once), and its wording is tested in test_lease_keeper.py.
        assert stack.wait_until(lambda: "again, after:" in terminal.text(mark), 10.0), terminal.text(mark)[-2000:]
        high = observer.latest_status().effector("left_hand").position[2]
        terminal.send("rrr")  # +3 cm (the hand gets within a few mm: the posture task pulls too)
        assert stack.wait_until(lambda: observer.latest_status().effector("left_hand").position[2] - high > 0.02, 30.0)
        terminal.send("q")
        assert terminal.process.wait(60) == 0
        assert stack.wait_until(lambda: observer.latest_status().lease_holder == "", 10.0)
    finally:
        if terminal.process.poll() is None:
            terminal.process.kill()
            terminal.process.wait()
        os.close(terminal.master)
