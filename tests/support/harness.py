"""The test harness for runs through real processes: ``seiko`` subcommands in their own
processes on one loopback Zenoh port per test (``Stack`` and its ``stack`` fixture), and the
helpers every such test needs (free ports, polling, the feasibility check of received references).

On ``pythonpath`` (see pyproject.toml): ``from harness import ...`` from any test directory.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator, Sequence
from pathlib import Path

import pinocchio as pin
import pytest
import zenoh

from seiko.contact import ContactPhase
from seiko.feasibility import ContactSample, FeasibilityChecker
from seiko.preset import Preset
from seiko.protocol import Keys, Reference, Status
from seiko.services.launch.local_stack import free_port
from seiko.services.operator.client import OperatorClient
from seiko.services.robot.service import RobotConfig
from seiko.services.session import zenoh_config
# The suite runs its processes at normal priority (SEIKO_REALTIME=0, tests/conftest.py). A test
# of the loop's rate under hostile input gives the robot the product's real-time loop: it is
# what keeps the rate while another process takes a core.
REALTIME_ROBOT = ("--priority", str(RobotConfig.realtime_priority))


def wait_until(predicate, timeout: float, period: float = 0.02) -> bool:
    """Poll ``predicate`` until it is true or ``timeout`` s passed; returns its last value."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(period)
    return bool(predicate())


def keep_lease(client: OperatorClient, status: Status | None) -> None:
    """What the operator's ``LeaseKeeper`` does, for a test's bare client: a test process starved
    by a busy machine can stay silent past the robot's 2 s lease timeout, and the robot then
    ends its lease (rightly); once a status stamped after the grant says so, take it back."""
    if status is not None and status.header.stamp > client.lease_stamp and not client.holds_its_lease(status):
        client.drop_lease()
        # Beside two CPU hogs the robot's answer took more than 10 s (run 80): give it 30.
        assert client.acquire(timeout=30.0), "the lease could not be taken back"


def rejected(client: OperatorClient, *fragments: str, seen: list[str] | None = None, timeout: float = 20.0) -> bool:
    """Whether, for each of ``fragments``, a rejection whose reason contains it comes on the
    client's status within ``timeout`` s. They are looked for together (one status may carry
    several); ``seen`` keeps what was drained, across calls and for a failure message."""
    seen = [] if seen is None else seen

    def found() -> bool:
        seen.extend(reason for reason, _ in client.drain_rejections())
        return all(any(fragment in reason for reason in seen) for fragment in fragments)

    return wait_until(found, timeout)


class Process:
    """A command in its own process group (optionally behind a ``prefix`` such as
    ``ip netns exec HOST``), its output in a log file."""

    def __init__(self, args: Sequence[str], log_path: Path, prefix: Sequence[str] = (), stdin=None) -> None:
        self.args = list(args)
        self.log_path = log_path
        self._log = open(log_path, "w")
        self.popen = subprocess.Popen(
            [*prefix, *args], stdin=stdin, stdout=self._log, stderr=subprocess.STDOUT,
            start_new_session=True, env={**os.environ, "PYTHONUNBUFFERED": "1"}, text=True,
        )

    @classmethod
    def seiko(cls, subcommand: Sequence[str], log_path: Path, prefix: Sequence[str] = ()) -> Process:
        """``seiko SUBCOMMAND ...`` with this interpreter."""
        return cls([sys.executable, "-m", "seiko.services.cli", *subcommand], log_path, prefix)

    def alive(self) -> bool:
        return self.popen.poll() is None

    def stop(self, sig: int = signal.SIGINT, timeout: float = 15.0) -> int:
        """Signal our own child (never a process group or a name), wait, kill if it hangs."""
        if self.popen.poll() is None:
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self._log.close()
        return self.popen.returncode

    def log(self) -> str:
        return self.log_path.read_text()


class Stack:
    """Processes of one test, all on one port; stopped at the end of the test."""

    def __init__(self, tmp_path: Path) -> None:
        self.port = free_port()
        self.endpoint = f"tcp/127.0.0.1:{self.port}"
        self.tmp = tmp_path
        self.processes: list[Process] = []
        self.sessions: list[zenoh.Session] = []
        self.keys = Keys("robot")

    def robot(self, *extra: str, name: str = "robot", preset: str = "talos") -> Process:
        process = Process.seiko(
            ["robot", "--preset", preset, "--listen", self.endpoint, "--summary", str(self.tmp / f"{name}.json"),
             *extra],
            self.tmp / f"{name}.log",
        )
        self.processes.append(process)
        return process

    def adapter(self) -> Process:
        process = Process.seiko(
            ["adapter", "sim", "--preset", "talos", "--rate", "500", "--connect", self.endpoint,
             "--summary", str(self.tmp / "adapter.json")],
            self.tmp / "adapter.log",
        )
        self.processes.append(process)
        return process

    def operator(self, scenario: Path, name: str, *extra: str) -> Process:
        process = Process.seiko(
            ["operator", "--input", f"scenario:{scenario}", "--name", name, "--exit-at-end", "--connect", self.endpoint,
             *extra],
            self.tmp / f"{name}.log",
        )
        self.processes.append(process)
        return process

    def session(self) -> zenoh.Session:
        """A session connected to the stack's endpoint — linked before it is returned once the
        stack runs a process: a put sent before the link is up is lost (on a busy machine the
        link takes a while)."""
        config = zenoh_config(listen=("tcp/127.0.0.1:0",), connect=(self.endpoint,))
        session = zenoh.open(zenoh.Config.from_json5(json.dumps(config)))
        self.sessions.append(session)
        if any(process.alive() for process in self.processes):
            wait_until(lambda: bool(list(session.info.peers_zid())), timeout=30.0)
        return session

    def client(self, identity: str, effectors: Sequence[str] = (), supervisor_key: str | None = None) -> OperatorClient:
        """An operator client on its own session (``effectors``: the lease it asks for; empty: all)."""
        return OperatorClient(self.session(), self.keys, identity, effectors, supervisor_key)

    def wait_ready(self, client: OperatorClient, timeout: float = 30.0) -> Status:
        """Until the robot answers ``info`` and publishes status."""
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if client.info(timeout=0.5) is not None and client.wait_for_status(0.5) is not None:
                return client.latest_status()
            for process in self.processes:
                assert process.alive(), f"{process.args[0]} exited:\n{process.log()}"
        raise AssertionError("the robot service did not come up:\n" + self.processes[0].log())

    Process = Process

    def recorder(self) -> ReferenceRecorder:
        return ReferenceRecorder(self.session(), self.keys)

    @staticmethod
    def assert_feasible(references, preset: Preset) -> None:
        assert_feasible(FeasibilityChecker(preset.robot(), com_margin=preset.support.com_margin), preset, references)

    wait_until = staticmethod(lambda predicate, timeout, period=0.02: wait_until(predicate, timeout, period))

    def close(self) -> None:
        for session in self.sessions:
            try:
                session.close()
            except Exception:  # noqa: BLE001
                pass
        for process in reversed(self.processes):
            process.stop()


@pytest.fixture
def stack(tmp_path: Path) -> Iterator[Stack]:
    s = Stack(tmp_path)
    try:
        yield s
    finally:
        s.close()


class ReferenceRecorder:
    """Subscribes to ``reference`` and keeps every message, decoded."""

    def __init__(self, session: zenoh.Session, keys: Keys) -> None:
        self.lock = threading.Lock()
        self.references: list[tuple[float, Reference]] = []
        self.subscriber = session.declare_subscriber(keys.reference, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        reference = Reference.decode(sample.payload.to_bytes())
        with self.lock:
            self.references.append((time.monotonic(), reference))

    def snapshot(self) -> list[tuple[float, Reference]]:
        with self.lock:
            return list(self.references)


def contact_samples(preset: Preset, reference: Reference) -> list[ContactSample]:
    """The enabled contacts of a received reference, as the feasibility check takes them."""
    return [
        ContactSample(
            spec=preset.effector(effector.name),
            wrench=effector.wrench,
            target_position=effector.target_position,
            target_rotation=pin.Quaternion(effector.target_orientation).toRotationMatrix(),
            rotation=pin.Quaternion(effector.contact_orientation).toRotationMatrix(),
        )
        for effector in reference.effectors
        if effector.phase is not ContactPhase.DISABLED
    ]


def assert_feasible(checker: FeasibilityChecker, preset: Preset, references) -> None:
    """Every received ``(time, reference)`` passes the independent feasibility check."""
    for _, reference in references:
        report = checker.check(reference.q, reference.tau, contact_samples(preset, reference), reference.base_wrench)
        assert report.feasible, report.summary()
