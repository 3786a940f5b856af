"""Starting and stopping ``seiko`` processes on one machine (demo, comparison, end-to-end benchmark)."""

from __future__ import annotations

import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

from seiko.scenario import Scenario, ScenarioError, available_scenarios, load_scenario, scenario_path
from seiko.services.parent_death import die_with_parent

DEFAULT_SCENARIO = "talos_reach_contact_lift"


def add_scenario_argument(parser: argparse.ArgumentParser) -> None:
    """``--scenario``: a file or a shipped scenario's name; the demo's script by default."""
    parser.add_argument("--scenario", help=f"scenario file, or a shipped one by name ({', '.join(available_scenarios())}; "
                        f"default: {DEFAULT_SCENARIO})")


def load_scenario_argument(given: str | None, command: str) -> tuple[Path, Scenario] | None:
    """The ``--scenario`` given (else the demo's), with its path; None, the reason printed on
    stderr as ``seiko COMMAND: ...``, when it is missing or malformed."""
    try:
        path = scenario_path(given or DEFAULT_SCENARIO)
        return path, load_scenario(path)
    except (ScenarioError, FileNotFoundError) as error:
        print(f"seiko {command}: {error}", file=sys.stderr)
        return None


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spawn(args: list[str], log_path: Path, module: str = "seiko.services.cli", terminal: bool = False) -> subprocess.Popen:
    """``python -m MODULE <args>`` (``seiko <args>`` by default), stopped by the kernel if this
    process dies (``die_with_parent``; spawn from the main thread).

    It runs in its own process group, so that a Ctrl-C meant for the launcher does not reach it
    before the launcher stops it in order, with stdout and stderr to ``log_path``. With
    ``terminal`` (a keyboard operator's screen) it keeps this process's terminal as stdin and
    stdout, and its process group, the terminal's foreground one: only stderr goes to the log.
    """
    with open(log_path, "w") as handle:  # the child has its own copy
        return subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdout=None if terminal else handle,
            stderr=handle if terminal else subprocess.STDOUT,
            start_new_session=not terminal,
            preexec_fn=die_with_parent(),
            env={**os.environ, "PYTHONUNBUFFERED": "1"},
        )


def stop(process: subprocess.Popen, timeout: float = 10.0) -> int:
    """SIGINT (a clean shutdown that writes summaries), then SIGKILL after ``timeout``."""
    if process.poll() is None:
        process.send_signal(signal.SIGINT)
        try:
            return process.wait(timeout)
        except subprocess.TimeoutExpired:
            process.kill()
            return process.wait()
    return process.returncode


def tail(path: Path, lines: int = 15) -> str:
    return "\n".join(path.read_text().splitlines()[-lines:]) if path.exists() else "(no log)"


class LocalStack:
    """The ``seiko`` processes of one run on this machine.

    One loopback endpoint and one robot id: the robot service listens on the endpoint, every
    other ``seiko`` process connects to it, all under ``seiko/<robot_id>/``.
    Each process ``NAME`` logs to ``workdir/NAME.log`` and, when asked, writes its JSON summary
    to ``workdir/NAME.json`` on exit. ``stop`` stops them in the reverse order of their start,
    so the simulated robot ends while references still flow.
    """

    def __init__(self, workdir: Path, port: int = 0, robot_id: str = "robot") -> None:
        self.workdir = workdir
        workdir.mkdir(parents=True, exist_ok=True)
        self.endpoint = f"tcp/127.0.0.1:{port or free_port()}"
        self.robot_id = robot_id
        self.processes: dict[str, subprocess.Popen] = {}

    def start(
        self, name: str, args: list[str], summary: bool = False, listen: bool = False, terminal: bool = False
    ) -> subprocess.Popen:
        """``seiko <args>`` on the stack's endpoint (see ``spawn`` for ``terminal``)."""
        network = ["--listen" if listen else "--connect", self.endpoint, "--robot-id", self.robot_id]
        summary_args = ["--summary", str(self.workdir / f"{name}.json")] if summary else []
        process = spawn([*args, *network, *summary_args], self.workdir / f"{name}.log", terminal=terminal)
        self.processes[name] = process
        return process

    def start_program(self, name: str, module: str, args: list[str]) -> subprocess.Popen:
        """``python -m MODULE <args>``, a process of the stack that is not a ``seiko``
        subcommand (the CAN motor emulator): its arguments name its endpoints."""
        process = spawn(args, self.workdir / f"{name}.log", module=module)
        self.processes[name] = process
        return process

    def robot(self, preset: str, *extra: str) -> subprocess.Popen:
        """The robot service; it waits (up to 10 s) for the adapter's first joint state, so that
        SEIKO starts where the simulated robot is."""
        return self.start("robot", ["robot", "--preset", preset, "--init-timeout", "10", *extra], summary=True, listen=True)

    def adapter(self, preset: str, *extra: str) -> subprocess.Popen:
        return self.start("adapter", ["adapter", "sim", "--preset", preset, *extra], summary=True)

    def operator(self, scenario: Path, name: str, *extra: str) -> subprocess.Popen:
        return self.start("operator", ["operator", "--input", f"scenario:{scenario}", "--exit-at-end", "--name", name, *extra])

    def wait_for_operator(
        self, timeout: float, every: Callable[[float], None] | None = None, period: float = 0.2,
        essential: tuple[str, ...] = ("robot", "adapter"),
    ) -> str | None:
        """Until the operator's script ends; ``every(elapsed)`` is called each ``period``.

        Returns why the run ended early (an ``essential`` process exited, or ``timeout`` s
        passed), None if it did not.
        """
        start = time.monotonic()
        operator = self.processes["operator"]
        while operator.poll() is None:
            elapsed = time.monotonic() - start
            if every is not None:
                every(elapsed)
            if elapsed > timeout:
                return "timed out"
            for name in essential:
                if self.processes[name].poll() is not None:
                    return f"the {name} exited"
            time.sleep(period)
        return None

    def stop(self, timeout: float = 10.0) -> dict[str, int]:
        """Stop every process, the last started first, each killed after ``timeout`` s; their exit codes."""
        return {name: stop(process, timeout) for name, process in reversed(self.processes.items())}

    def summary(self, name: str) -> dict | None:
        try:
            return json.loads((self.workdir / f"{name}.json").read_text())
        except (OSError, json.JSONDecodeError):
            return None

    def log_tails(self) -> str:
        return "\n".join(f"--- {name}.log (tail) ---\n" + tail(self.workdir / f"{name}.log") for name in self.processes)
