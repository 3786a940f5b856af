"""``seiko up STACK.toml``: start the processes a stack file describes, watch them, stop them all.

The stack file (``seiko.services.launch.stack_file``; shipped ones by name: ``seiko up demo``)
names the robot, the adapter, the operator input and the dashboard. ``seiko up`` starts them
on one loopback endpoint — the CAN motor emulator first if asked, then the robot service, the
adapter, the monitor, and the operator once the robot publishes its status — and prints their
logs behind their names with one live status line (rate, step time, lease holder, state, the
scenario's clock). The run ends when the operator does (a scenario's end, ``q`` on the
keyboard), when any process exits, or on Ctrl-C or SIGTERM; then every process is stopped, the
last started first, and the run's summary is printed.

No orphans: the processes are stopped on SIGINT and SIGTERM (the signals are noted, not raised,
so a spawn or the shutdown is never cut short), and the kernel stops them if ``seiko up``
itself dies (``seiko.services.parent_death``).

Exit code: 0 when the run ended by itself with no fault, no infeasible reference, no fall and
every process exiting cleanly; 1 otherwise; 128 + N when stopped by signal N (130 for Ctrl-C,
143 for SIGTERM), the summary printed all the same; 2 for a stack file that cannot run.
"""

from __future__ import annotations

import argparse
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable
from pathlib import Path

from seiko.adapters.sim.balance import balance_rows
from seiko.protocol import Status
from seiko.services.launch.console import Console
from seiko.services.launch.local_stack import LocalStack, free_port
from seiko.services.launch.robot_status import StatusWatch, status_line
from seiko.services.launch.stack_file import (
    CanAdapterSection,
    SimAdapterSection,
    Stack,
    StackFileError,
    available_stacks,
    load_stack,
)

PERIOD = 0.1  # s between two looks at the processes (logs, status line, exits)
STOP_TIMEOUT = 30.0  # s for a process to stop cleanly (its summary written) before it is killed
READY_TIMEOUT = 120.0  # s for a process to get ready: imports and model loading take a minute on a busy machine


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("stack", metavar="STACK.toml",
                        help=f"a stack file, or a shipped stack by name ({', '.join(available_stacks())})")


def main(args: argparse.Namespace) -> int:
    try:
        stack = load_stack(args.stack)
    except StackFileError as error:
        print(f"seiko up: {error}", file=sys.stderr)
        return 2
    return run(stack, "up")


def run(stack: Stack, command: str) -> int:
    """Run ``stack`` to its end (see the module's docstring); ``command`` names the launcher in
    its messages (``up``, ``demo``). Call it from the main thread: it handles the signals."""
    if stack.operator.input == "keyboard" and not (sys.stdin.isatty() and sys.stdout.isatty()):
        print(f"seiko {command}: {stack.source}: operator.input: keyboard needs a terminal (stdin and stdout)", file=sys.stderr)
        return 2
    signals = StopSignals()
    signals.install()
    try:
        launch = Launch(stack, command, signals)
        try:
            if launch.start():
                launch.watch()
        finally:
            codes = launch.stop()
        return launch.report(codes)
    finally:
        signals.restore()


class StopSignals:
    """SIGINT and SIGTERM, noted rather than raised: the launcher looks between its steps, so a
    signal never lands between a spawn and its bookkeeping (an unrecorded child) or inside the
    shutdown. Later signals during the shutdown are ignored: it ends on its own (``stop`` kills
    a process that does not exit within ``STOP_TIMEOUT``)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self) -> None:
        self.event = threading.Event()
        self.signum: int | None = None
        self._previous: dict[int, object] = {}

    def install(self) -> None:
        for signum in self.SIGNALS:
            self._previous[signum] = signal.signal(signum, self._note)

    def restore(self) -> None:
        for signum, handler in self._previous.items():
            signal.signal(signum, handler)

    def _note(self, signum: int, _frame: object) -> None:
        if self.signum is None:
            self.signum = signum
        self.event.set()

    def wait(self, timeout: float) -> bool:
        """Sleep ``timeout`` s, or less if a signal comes; True once one came."""
        return self.event.wait(timeout)


class Launch:
    """One run of a stack: its processes (``LocalStack``), its console, the robot's status."""

    def __init__(self, stack: Stack, command: str, signals: StopSignals) -> None:
        self.stack = stack
        self.command = command
        self.signals = signals
        self.local = LocalStack(Path(tempfile.mkdtemp(prefix=f"seiko-{command}-")), stack.port or 0, stack.robot.id)
        self.console = Console()
        self.status: StatusWatch | None = None
        self.ended: str | None = None  # why the run ended early, if it did
        self.screen_taken = False  # a keyboard operator draws on the terminal: print nothing then
        self._scenario_origin: int | None = None  # robot ticks when the scenario operator took the lease

    # --- start -------------------------------------------------------------------------------

    def start(self) -> bool:
        """Start every process, each once the one it needs is ready; False if the run ended first."""
        stack, local = self.stack, self.local
        operator = stack.operator
        scenario = f", scenario {operator.scenario_path.name} ({operator.scenario.duration:.0f} s)" if operator.scenario else ""
        self.console.print(f"seiko {self.command}: {stack.source.name}: {Path(stack.robot.preset).stem}{scenario}, "
                           f"robot service on {local.endpoint}, logs in {local.workdir}")
        gateway = None
        if isinstance(stack.adapter, CanAdapterSection) and stack.adapter.emulator:
            gateway = f"tcp/127.0.0.1:{free_port()}"
            self._launch("emulator", lambda: local.start_program("emulator", "seiko.adapters.can.emulator", [
                "--map", str(stack.adapter.map), "--interface", "zenoh", "--listen", gateway,
                "--posture", stack.robot.preset,
            ]))
            if not self._wait("the motor emulator", lambda: "emulator ready" in self._log("emulator")):
                return False
        self._launch("robot", lambda: local.robot(stack.robot.preset, "--rate", f"{stack.robot.rate:g}"))
        self._launch("adapter", lambda: local.start("adapter", self._adapter_arguments(gateway), summary=True))
        self.status = StatusWatch(local.endpoint, stack.robot.id)
        if stack.monitor.enabled:
            self._start_monitor()
            # So that the recording starts with the script.
            if not self._wait("the monitor", lambda: "monitoring" in self._log("monitor")):
                return False
        # The robot publishes status once initialized (from the adapter's first joint state).
        if not self._wait("the robot's status", lambda: self.status.latest is not None):
            return False
        if operator.input != "none":
            self._start_operator()
        return True

    def _launch(self, name: str, start: Callable[[], object]) -> None:
        start()
        self.console.follow(name, self.local.workdir / f"{name}.log")
        self.console.print(f"seiko {self.command}: started {name} (pid {self.local.processes[name].pid})")

    def _adapter_arguments(self, gateway: str | None) -> list[str]:
        adapter, preset = self.stack.adapter, self.stack.robot.preset
        if isinstance(adapter, SimAdapterSection):
            args = ["adapter", "sim", "--preset", preset, "--backend", adapter.backend]
            if adapter.backend == "mujoco" and self.stack.operator.scenario_path:  # the scenario's props
                args += ["--scenario", str(self.stack.operator.scenario_path)]
        else:
            args = ["adapter", "can", "--preset", preset, "--map", str(adapter.map)]
            if adapter.interface:
                args += ["--interface", adapter.interface, "--channel-prefix", adapter.channel_prefix]
            if gateway:
                args += ["--bus-connect", gateway]
            if adapter.driver_rate:
                args += ["--driver-rate", f"{adapter.driver_rate:g}"]
            if adapter.reply_timeout:
                args += ["--reply-timeout", f"{adapter.reply_timeout:g}"]
        return args + (["--rate", f"{adapter.rate:g}"] if adapter.rate else [])

    def _start_monitor(self) -> None:
        monitor, scenario = self.stack.monitor, self.stack.operator.scenario_path
        args = ["monitor", *(["--scenario", str(scenario)] if scenario else [])]
        if monitor.save:
            args += ["--save", str(monitor.save)]
        if monitor.serve:
            from seiko.services.monitor.monitor import viewer_urls

            grpc_port, web_port = free_port(), free_port()
            args += ["--serve", "--grpc-port", str(grpc_port), "--web-port", str(web_port)]
            web, grpc = viewer_urls(grpc_port, web_port)
            self.console.print(f"seiko {self.command}: dashboard {web}  (native viewer: rerun {grpc})")
        self._launch("monitor", lambda: self.local.start("monitor", args))

    def _start_operator(self) -> None:
        operator = self.stack.operator
        rate = ["--rate", f"{operator.rate:g}"]
        if operator.input == "scenario":
            self._launch("operator", lambda: self.local.operator(operator.scenario_path, operator.name, *rate))
            return
        args = ["operator", "--input", operator.input, "--name", operator.name, *rate]
        terminal = operator.input == "keyboard"
        self._launch("operator", lambda: self.local.start("operator", args, terminal=terminal))
        self.screen_taken = terminal

    # --- run ---------------------------------------------------------------------------------

    def watch(self) -> None:
        """Until the operator ends, a process exits, a signal comes or a scenario overruns."""
        operator = self.local.processes.get("operator")
        scenario = self.stack.operator.scenario
        # A scenario operator gets READY_TIMEOUT to take the lease, then its script twice its length.
        deadline = time.monotonic() + READY_TIMEOUT if scenario else float("inf")
        while True:
            if self.signals.signum is not None:
                return
            if operator is not None and operator.poll() == 0:
                self.screen_taken = False
                return  # its script ended, or its person quit
            exited = self._exited()
            if exited:
                self.screen_taken = False
                self.ended = exited
                return
            if scenario and self._scenario_began():
                deadline = time.monotonic() + 2 * scenario.duration + 60
            if time.monotonic() > deadline:
                self.ended = "timed out: " + (
                    "the scenario ran for twice its duration" if self._scenario_origin is not None
                    else "the operator never took the lease")
                return
            self._show()
            self.signals.wait(PERIOD)

    def _scenario_began(self) -> bool:
        """True once, when the robot's status first names the scenario operator as the lease
        holder: the scenario's clock starts at that tick, as the operator plays it."""
        status = self.status.latest
        if self._scenario_origin is not None or status is None or status.lease_holder != self.stack.operator.name:
            return False
        self._scenario_origin = status.ticks
        return True

    def _show(self) -> None:
        if self.screen_taken:
            return
        if self.status is not None:  # once the robot service is started
            status = self.status.latest
            self.console.set_status(status_line(status, self.status.rate(), self._progress(status)))
        self.console.pump()

    def _progress(self, status: Status | None) -> str:
        """The scenario's own clock (the robot's ticks since its operator took the lease), never
        past its duration: the script ends on that clock, and it may run slower than the wall's."""
        scenario = self.stack.operator.scenario
        if scenario is None or status is None:
            return ""
        elapsed = 0.0 if self._scenario_origin is None else (status.ticks - self._scenario_origin) / self.stack.robot.rate
        return f"scenario {min(elapsed, scenario.duration):.1f} / {scenario.duration:.0f} s"

    def _wait(self, what: str, ready: Callable[[], bool]) -> bool:
        """Until ``ready()``; False (``ended`` says why) on a signal, an exit or a timeout."""
        deadline = time.monotonic() + READY_TIMEOUT
        while not ready():
            self._show()
            if self.signals.signum is not None:
                return False
            exited = self._exited()
            if exited:
                self.ended = exited
                return False
            if time.monotonic() > deadline:
                self.ended = f"timed out waiting for {what}"
                return False
            self.signals.wait(PERIOD)
        return True

    def _exited(self) -> str | None:
        """Which process exited when it should not have (the operator may, with code 0)."""
        for name, process in self.local.processes.items():
            code = process.poll()
            if code is not None and not (name == "operator" and code == 0):
                return f"the {name} exited (code {code})"
        return None

    def _log(self, name: str) -> str:
        return (self.local.workdir / f"{name}.log").read_text(errors="replace")

    # --- stop --------------------------------------------------------------------------------

    def stop(self) -> dict[str, int]:
        """Stop every process, the last started first; their exit codes."""
        signum = self.signals.signum
        why = f"{signal.Signals(signum).name}" if signum is not None else self.ended or "the operator finished"
        self.screen_taken = False
        self.console.set_status("")  # a run's line: what follows is the shutdown
        self.console.pump()
        self.console.print(f"seiko {self.command}: stopping ({why})")
        codes = self.local.stop(STOP_TIMEOUT)
        if self.status is not None:
            self.status.close()
        self.console.finish()
        return codes

    def report(self, codes: dict[str, int]) -> int:
        """Print the summary; the exit code (see the module's docstring)."""
        if self.ended:
            print(f"the run ended early: {self.ended}", file=sys.stderr)
        robot, adapter = self.local.summary("robot"), self.local.summary("adapter")
        if robot is None or adapter is None:
            print(f"summaries missing; see the logs in {self.local.workdir}\n{self.local.log_tails()}", file=sys.stderr)
            return 128 + self.signals.signum if self.signals.signum is not None else 1
        print(format_summary(robot, adapter))
        if self.stack.operator.input == "scenario":  # the other inputs show rejections on their screen
            rejected = self._log("operator").count("robot rejected")
            print(f"  operator rejections logged        {rejected}")
        if self.stack.monitor.save:
            print(f"  dashboard recording               {self.stack.monitor.save}  (open it: rerun {self.stack.monitor.save})")
        if self.signals.signum is not None:
            return 128 + self.signals.signum
        ok = robot["faults"] == 0 and robot["infeasible"] == 0 and all(code == 0 for code in codes.values())
        ok = ok and not adapter.get("sim", {}).get("balance", {}).get("fell", False)
        return 0 if ok and self.ended is None else 1


def figure(value: float | None, spec: str, unit: str = "") -> str:
    """One figure of a summary; ``n/a`` where the run did not measure it (written as null: JSON has no NaN)."""
    return "n/a" if value is None else f"{value:{spec}}{unit}"


def median_and_p99(pair: list, unit: str, decimals: int) -> str:
    return f"p50 {figure(pair[0], f'.{decimals}f', ' ' + unit)}   p99 {figure(pair[1], f'.{decimals}f', ' ' + unit)}"


def format_summary(robot: dict, adapter: dict) -> str:
    """The robot service's and the adapter's JSON summaries of a run, as a table."""
    worst = robot["worst"]
    rows = [
        ("control steps", f"{robot['ticks']}  (references published: {robot['published']}, overruns: {robot['overruns']})"),
        ("step time (retargeting)", median_and_p99(robot["step_time_us"], "us", 0)),
        ("QP solve time", median_and_p99(robot["solve_time_us"], "us", 0)),
        ("end-to-end latency", f"{median_and_p99(adapter['latency_ms'], 'ms', 2)}   ({adapter['commands_seen']} commands)"),
        ("loop period jitter", f"p99 {figure(robot['period_jitter_p99_us'], '.0f', ' us')}"),
        ("worst torque ratio", figure(worst["torque_ratio"], ".4f")),
        ("worst friction ratio", figure(worst["friction_ratio"], ".4f")),
        ("worst CoP ratio", figure(worst["cop_ratio"], ".4f")),
        ("worst base residual", figure(worst["base_residual"], ".2e", " N")),
        ("infeasible references", f"{robot['infeasible']}"),
        ("faults", f"{robot['faults']}"),
        ("QP solver fallbacks", f"{robot['solver_fallbacks']}  (solved by the fallback unless also a fault)"),
        ("adapter watchdog trips", f"{adapter['watchdog_trips']}"),
    ]
    if "sim" in adapter:
        rows += balance_rows(adapter["sim"]["balance"])
        rows.append(("physics: CPU cost", figure(adapter["sim"]["cpu_per_sim_second"], ".2f", " s per simulated s")))
    width = max(len(name) for name, _ in rows)
    return "\n".join(["summary"] + [f"  {name:<{width}}   {value}" for name, value in rows])
