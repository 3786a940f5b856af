"""Starting and stopping ``seiko`` processes on one machine (demo, end-to-end benchmark)."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

from seiko.scenario import scenario_path

DEFAULT_SCENARIO = "talos_reach_contact_lift"


def resolve_scenario(given: str | None) -> Path:
    """The scenario given (a file, or a shipped scenario's name), else the shipped demo script."""
    return scenario_path(given or DEFAULT_SCENARIO)


def free_port() -> int:
    """A free TCP port on 127.0.0.1."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def spawn(args: list[str], log_path: Path) -> subprocess.Popen:
    """``seiko <args>`` in its own process group, stdout and stderr to ``log_path``."""
    handle = open(log_path, "w")
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli", *args],
        stdout=handle,
        stderr=subprocess.STDOUT,
        start_new_session=True,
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
