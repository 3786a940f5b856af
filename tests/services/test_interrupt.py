"""Ctrl-C (SIGINT) stops every long-running command cleanly: exit code 0, its summary written
(valid JSON), no traceback. And a Ctrl-C that comes while a command is still loading ends it
without a traceback too, with 130 (128 + SIGINT, as shells report an interrupt).

Real processes over Zenoh on loopback (the ``stack`` fixture); every wait is on a condition.
"""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest
from harness import Process, Stack, wait_until

from seiko.services.launch.local_stack import free_port

STARTUP = 120.0  # s: a busy 2-core machine takes tens of seconds to start a stack


def strict_json(path: Path):
    """The file parsed as JSON proper (Python's parser would accept NaN and Infinity)."""
    def refuse(token: str):
        raise ValueError(f"{path}: not JSON: {token}")

    return json.loads(path.read_text(), parse_constant=refuse)


def interrupt(process: Process) -> int:
    """Ctrl-C, as a terminal sends it; the exit code (the process must stop by itself)."""
    code = process.stop(signal.SIGINT, timeout=60.0)
    assert "Traceback" not in process.log(), process.log()
    return code


def test_ctrl_c_stops_robot_adapter_monitor_and_operator_with_their_summaries(stack: Stack, tmp_path: Path):
    robot = stack.robot()
    adapter = stack.adapter()
    assert wait_until(lambda: "references flowing" in adapter.log(), STARTUP), adapter.log()
    monitor = Process.seiko(
        ["monitor", "--connect", stack.endpoint, "--save", str(tmp_path / "monitor.rrd"),
         "--summary", str(tmp_path / "monitor.json")],
        tmp_path / "monitor.log",
    )
    operator = Process.seiko(
        ["operator", "--input", "scenario:talos_reach_contact_lift", "--name", "alice", "--connect", stack.endpoint],
        tmp_path / "alice.log",
    )
    stack.processes += [monitor, operator]
    assert wait_until(lambda: "holds the lease" in operator.log(), STARTUP), operator.log()
    # Drawn, not only started (run 123: a monitor stopped 0.7 s after its start-up line, on a
    # busy machine, had not yet taken in a reference).
    assert wait_until(lambda: "references arriving" in monitor.log(), STARTUP), monitor.log()

    for process in (operator, monitor, adapter, robot):
        assert interrupt(process) == 0, process.log()
    robot_summary = strict_json(tmp_path / "robot.json")
    assert robot_summary["ticks"] > 0 and robot_summary["published"] > 0
    assert strict_json(tmp_path / "adapter.json")["references"] > 0
    assert strict_json(tmp_path / "monitor.json")["references"] > 0
    assert "stopped after" in robot.log()


def test_ctrl_c_stops_the_router(tmp_path: Path):
    router = Process.seiko(["router", "--listen", f"tcp/127.0.0.1:{free_port()}"], tmp_path / "router.log")
    try:
        assert wait_until(lambda: " up: " in router.log(), STARTUP), router.log()
    finally:
        code = interrupt(router)
    assert code == 0 and "router stopped" in router.log()


def test_sigusr1_writes_every_stack_and_the_process_carries_on(tmp_path: Path):
    """Where a process that seems stuck is: ``kill -USR1`` dumps its threads to its log."""
    router = Process.seiko(["router", "--listen", f"tcp/127.0.0.1:{free_port()}"], tmp_path / "router.log")
    try:
        assert wait_until(lambda: " up: " in router.log(), STARTUP), router.log()
        router.popen.send_signal(signal.SIGUSR1)
        # The dump ends with the main thread's stack, in the router's main (written as it goes:
        # wait for that line, not for the dump's first).
        assert wait_until(lambda: 'router.py", line' in router.log(), 60.0), router.log()
        assert "most recent call first" in router.log() and router.popen.poll() is None, router.log()
    finally:
        code = interrupt(router)
    assert code == 0 and "router stopped" in router.log()


def loaded(process: Process, library: str) -> bool:
    """Whether ``process`` has mapped a shared library whose path contains ``library``: it is
    past the interpreter's start-up and inside ``seiko``'s main, loading its modules."""
    try:
        return library in Path(f"/proc/{process.popen.pid}/maps").read_text()
    except OSError:
        return False


@pytest.mark.parametrize("command", [["robot", "--listen"], ["adapter", "sim", "--connect"]])
def test_ctrl_c_while_a_command_loads_ends_it_without_a_traceback(command, tmp_path: Path):
    """Caught while the subcommands' modules load (Pinocchio is among the first), before the
    command installs its own handler, or just after: either way one clean exit."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    process = Process.seiko([*command, endpoint, "--summary", str(tmp_path / "summary.json")], tmp_path / "log")
    try:
        assert wait_until(lambda: loaded(process, "pinocchio") or not process.alive(), STARTUP, period=0.001)
    finally:
        code = interrupt(process)
    assert code in (0, 130), process.log()
    if code == 0:  # it had started: it stopped as after any Ctrl-C, summary written
        strict_json(tmp_path / "summary.json")


def test_ctrl_c_while_the_operator_waits_for_its_first_lease_stops_it_at_once(tmp_path: Path):
    """No robot there: the operator keeps asking for the lease (10 s); Ctrl-C ends the wait, not
    the timeout — exit code 0, said in its log."""
    process = Process.seiko(
        ["operator", "--input", "scenario:talos_reach_contact_lift", "--connect", f"tcp/127.0.0.1:{free_port()}"],
        tmp_path / "operator.log",
    )
    try:
        assert wait_until(lambda: "lease refused" in process.log() or not process.alive(), STARTUP), process.log()
    finally:
        code = interrupt(process)
    assert code == 0, process.log()
    assert "stopped while waiting for the lease" in process.log() and "could not acquire" not in process.log()
