"""``seiko up`` and ``seiko demo`` through real processes on loopback: a shipped stack runs to its
end, and no process outlives the launcher — stopped by SIGINT, by SIGTERM, or killed outright.

Leftovers are found by a tag in the environment the launcher hands down (``leftovers``), not by
the pids it reports: a grandchild or an orphan reparented to init is found all the same. The
signal tests use the kinematic backend and wait for the operator to hold the lease (every
process up) before they signal.
"""

from __future__ import annotations

import fcntl
import os
import pty
import re
import signal
import struct
import subprocess
import sys
import termios
import threading
from pathlib import Path

import pytest
from harness import wait_until
from leftovers import new_tag, tagged

# A whole stack per test, on a shared 2-core machine: minutes when it is busy.
pytestmark = [pytest.mark.integration, pytest.mark.timeout(900)]
REPO = Path(__file__).resolve().parents[3]
DEMO_STACK = REPO / "services" / "launch" / "stacks" / "demo.toml"
SHORT = (
    'robot = "talos"\nduration = 5.0\n'
    '[[events]]\nt = 0.5\neffector = "left_hand"\noffset = [1.0, 0.4, 0.3]\n'
    '[[events]]\nt = 3.0\ncontact = "right_foot"\naction = "disable"\n'
)
# Longer than any test waits: the run ends by the signal, not by the script.
LONG = 'robot = "talos"\nduration = 300.0\n[[events]]\nt = 0.5\neffector = "left_hand"\noffset = [0.2, 0.1, 0.1]\n'


class Launcher:
    """``seiko ARGS`` under test: tagged (see ``leftovers``), its output in files."""

    def __init__(self, args: list[str], tmp_path: Path, cwd: Path | None = None) -> None:
        self.env = new_tag()
        self.out_path, self.err_path = tmp_path / "launcher.out", tmp_path / "launcher.err"
        with open(self.out_path, "w") as out, open(self.err_path, "w") as err:
            self.popen = subprocess.Popen(
                [sys.executable, "-m", "seiko.services.cli", *args], stdout=out, stderr=err, env=self.env,
                cwd=cwd, start_new_session=True,  # no terminal signal of the test run reaches it
            )

    def output(self) -> str:
        return self.out_path.read_text() + self.err_path.read_text()

    def wait_for(self, text: str, timeout: float = 240.0) -> None:
        assert wait_until(lambda: text in self.output() or self.popen.poll() is not None, timeout, 0.1)
        assert text in self.output(), self.output()

    def started(self) -> dict[str, int]:
        """The processes it reported: name → pid."""
        return {name: int(pid) for name, pid in re.findall(r"started (\w+) \(pid (\d+)\)", self.output())}

    def wait(self, timeout: float = 240.0) -> int:
        return self.popen.wait(timeout)

    def clean_up(self) -> None:
        """After a failed test: our launcher and whatever it left, by pid (nothing else)."""
        if self.popen.poll() is None:
            self.popen.kill()
            self.popen.wait()
        for pid in tagged(self.env):
            try:
                subprocess.run(["kill", "-KILL", str(pid)], check=False)
            except OSError:
                pass


@pytest.fixture
def launch(tmp_path):
    launchers: list[Launcher] = []

    def start(args: list[str], cwd: Path | None = None) -> Launcher:
        launcher = Launcher(args, tmp_path, cwd)
        launchers.append(launcher)
        return launcher

    yield start
    for launcher in launchers:
        launcher.clean_up()


def kinematic_demo_stack(folder: Path, scenario: str) -> Path:
    """The shipped demo stack with the kinematic backend and a script beside it (by a relative path)."""
    (folder / "script.toml").write_text(scenario)
    text = DEMO_STACK.read_text()
    assert 'backend = "mujoco"' in text and "scenario:talos_reach_contact_lift" in text
    text = text.replace('backend = "mujoco"', 'backend = "kinematic"').replace(
        "scenario:talos_reach_contact_lift", "scenario:script.toml")
    path = folder / "stack.toml"
    path.write_text(text)
    return path


def test_up_runs_the_demo_stack_to_its_end(launch, tmp_path):
    stack = kinematic_demo_stack(tmp_path, SHORT)
    launcher = launch(["up", str(stack)], cwd=Path("/"))  # the script is found beside the file, not in the cwd
    assert launcher.wait(600) == 0, launcher.output()
    out = launcher.output()
    assert set(launcher.started()) == {"robot", "adapter", "operator"}
    assert re.search(r"robot    \| .* running talos at 500 Hz", out), out  # the logs, behind their names
    assert "operator | " in out and "scenario finished after 5.0 s" in out
    assert re.search(r"robot (running|frozen)  \d+ Hz  step \d+ us  lease ", out), out  # the status line
    for row in ("control steps", "end-to-end latency", "worst torque ratio", "operator rejections logged"):
        assert row in out, out
    faults = next(line for line in out.splitlines() if line.strip().startswith("faults"))
    assert faults.split()[-1] == "0"
    # The progress shows the scenario's own clock: never past its end ("25.2 / 13 s").
    progress = [(float(t), float(d)) for t, d in re.findall(r"scenario (\d+\.\d) / (\d+) s", out)]
    assert progress and all(t <= d for t, d in progress), progress
    assert "\x1b[" not in out  # no colour in a file
    assert tagged(launcher.env) == {}


@pytest.mark.parametrize("command", ["up", "demo"])
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_stops_every_process_and_still_prints_the_summary(command, signum, launch, tmp_path):
    if command == "up":
        args = ["up", str(kinematic_demo_stack(tmp_path, LONG))]
    else:
        (tmp_path / "long.toml").write_text(LONG)
        args = ["demo", "--scenario", str(tmp_path / "long.toml"), "--backend", "kinematic"]
    launcher = launch(args)
    launcher.wait_for("demo-operator holds the lease")
    started = launcher.started()
    assert set(started) == {"robot", "adapter", "operator"}
    assert set(started.values()) <= set(tagged(launcher.env))  # the check sees them while they run
    launcher.popen.send_signal(signum)
    assert launcher.wait(240) == 128 + signum, launcher.output()
    out = launcher.output()
    assert f"stopping ({signal.Signals(signum).name})" in out
    assert "summary" in out and "control steps" in out, out
    assert "Traceback" not in out, out
    assert tagged(launcher.env) == {}, launcher.output()  # at once: the launcher waited for them


def test_sigkill_of_the_launcher_leaves_no_process_behind(launch, tmp_path):
    """What PR_SET_PDEATHSIG is for: nothing of ``seiko up`` runs to stop its children."""
    launcher = launch(["up", str(kinematic_demo_stack(tmp_path, LONG))])
    launcher.wait_for("demo-operator holds the lease")
    started = launcher.started()
    assert set(started.values()) <= set(tagged(launcher.env))
    launcher.popen.kill()
    launcher.wait(10)
    # The children get SIGTERM from the kernel and stop, in a few seconds on a busy machine; one
    # whose shutdown hangs is ended by its own deadline (``seiko.stop_signals``), 20 s later.
    assert wait_until(lambda: not tagged(launcher.env), timeout=120.0, period=0.2), tagged(launcher.env)
    # ... and none needed it: each stopped cleanly (a forced one wrote its stacks to its log).
    logs = Path(re.search(r"logs in (\S+)", launcher.output()).group(1))
    # Its message is the stacks (what hung), not the log's start-up lines.
    forced = {log.stem: text[text.index("Timeout ("):] for log in logs.glob("*.log") if "Timeout (" in (text := log.read_text())}
    assert not forced, "\n\n".join(f"{name} hung in its shutdown:\n{stacks[:8000]}" for name, stacks in forced.items())


def test_the_can_emulator_stack_comes_up_and_stops_whole(launch, tmp_path):
    """The emulator, the CAN adapter on it, the robot and the operator; SIGTERM stops all four."""
    launcher = launch(["up", str(REPO / "deploy" / "stacks" / "go2_can_emulator.toml")])
    launcher.wait_for("go2-operator holds the lease")
    assert set(launcher.started()) == {"emulator", "robot", "adapter", "operator"}
    out = launcher.output()
    assert "emulator | emulator ready: 12 motors" in out and "initialized from measured joint state" in out, out
    launcher.popen.send_signal(signal.SIGTERM)
    assert launcher.wait(240) == 128 + signal.SIGTERM, launcher.output()
    assert "disabled by request" in launcher.output()  # the drives were disabled on the way out
    assert tagged(launcher.env) == {}


def test_the_keyboard_stack_hands_the_terminal_to_the_operator_until_q(tmp_path):
    """In a terminal (a pseudo-terminal here) the keyboard operator draws its screen and reads
    keys; ``q`` ends it, and with it the stack, whose summary follows."""
    env = {**new_tag(), "TERM": "xterm"}
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 40, 120, 0, 0))
    launcher = subprocess.Popen([sys.executable, "-m", "seiko.services.cli", "up", "talos_keyboard"],
                                stdin=slave, stdout=slave, stderr=slave, env=env, start_new_session=True)
    os.close(slave)
    screen = bytearray()

    def read() -> None:  # drained to the end, so the launcher never blocks on a full terminal
        while True:
            try:
                data = os.read(master, 65536)
            except OSError:  # every writer closed the terminal
                return
            if not data:
                return
            screen.extend(data)

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        # The operator's screen (curses redraws only what changes: its title is drawn once, whole).
        title = b"seiko operator keyboard"
        assert wait_until(lambda: title in screen or launcher.poll() is not None, 240.0, 0.1)
        assert title in screen, screen.decode(errors="replace")
        os.write(master, b"q")
        code = launcher.wait(240)
        assert code == 0, f"exit code {code}:\n" + screen.decode(errors="replace")[-5000:]
        reader.join(10)
        text = screen.decode(errors="replace")
        assert "stopping (the operator finished)" in text and "control steps" in text, text
        assert "\x1b[36mrobot    |" in text  # a terminal gets colour
        assert tagged(env) == {}
    finally:
        if launcher.poll() is None:
            launcher.kill()
            launcher.wait()
        for pid in tagged(env):
            subprocess.run(["kill", "-KILL", str(pid)], check=False)
        os.close(master)


def test_the_summary_of_a_run_too_short_to_measure_prints_na():
    """A run stopped before any command arrived has no latency (null in the JSON), and one without
    plane contacts no CoP ratio: the table says n/a instead of failing on the way out."""
    from seiko.services.launch.up import format_summary
    from seiko.services.summary import json_safe

    nan = float("nan")
    robot = json_safe({
        "ticks": 12, "published": 12, "overruns": 0, "step_time_us": [410.0, 620.0], "solve_time_us": [nan, nan],
        "period_jitter_p99_us": 31.0, "infeasible": 0, "faults": 0, "solver_fallbacks": 0,
        "worst": {"torque_ratio": 0.5, "friction_ratio": 0.25, "cop_ratio": nan, "base_residual": 1e-9},
    })
    adapter = json_safe({"latency_ms": [nan, nan], "commands_seen": 0, "watchdog_trips": 0})
    table = format_summary(robot, adapter)
    assert "p50 n/a   p99 n/a   (0 commands)" in table
    assert "p50 410 us   p99 620 us" in table
    assert re.search(r"worst CoP ratio\s+n/a", table) and re.search(r"worst torque ratio\s+0.5000", table), table
