"""Processes of a secured deployment, on loopback or on the hosts of a ``netns_lab.Lab``.

Every process uses the Zenoh configs that ``deploy/tls/make-dev-certs.sh`` renders from
``deploy/zenoh/``, exactly as a deployment would; only the endpoints are overridden.
"""

from __future__ import annotations

import json
import struct
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from harness import Process

from seiko.protocol import Reference

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
MAKE_CERTS = REPO / "deploy" / "tls" / "make-dev-certs.sh"
RECORD = struct.Struct("<ddI")  # ns_recorder.py's record header


@dataclass(frozen=True)
class Credentials:
    """The output of make-dev-certs.sh: certificates, users.txt and rendered configs."""

    directory: Path

    @classmethod
    def make(cls, directory: Path, *sans: str) -> Credentials:
        subprocess.run(["bash", str(MAKE_CERTS), str(directory), *sans], check=True, capture_output=True, text=True)
        return cls(directory)

    def config(self, name: str) -> Path:
        return self.directory / "zenoh" / f"{name}.json5"

    def password(self, user: str) -> str:
        lines = (self.directory / "users.txt").read_text().split()
        return dict(line.split(":", 1) for line in lines)[user]

    def file(self, name: str) -> str:
        return str(self.directory / name)


class Relay:
    """``fault_relay.py`` in a process, driven through its stdin; answers carry its clock."""

    def __init__(self, forwards: list[str], profile: dict[str, float], log_path: Path, prefix: list[str] = ()) -> None:
        args = [sys.executable, str(HERE / "fault_relay.py"), *forwards]
        for name, value in profile.items():
            args += [f"--{name}", str(value)]
        self._stderr = open(log_path, "w")
        self.popen = subprocess.Popen(
            [*prefix, *args], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr, text=True,
            start_new_session=True,
        )
        self.ready = self._answer()

    def _answer(self) -> dict:
        line = self.popen.stdout.readline()
        if not line:
            raise RuntimeError(f"the relay exited: {Path(self._stderr.name).read_text()}")
        return json.loads(line)

    def command(self, line: str) -> dict:
        self.popen.stdin.write(line + "\n")
        self.popen.stdin.flush()
        return self._answer()

    def stop(self) -> dict:
        """Quit; returns the relay's final statistics."""
        stats: dict = {}
        if self.popen.poll() is None:
            stats = self.command("quit").get("stats", {})
            try:
                self.popen.wait(5.0)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        self._stderr.close()
        return stats


@dataclass(frozen=True)
class Received:
    t: float  # monotonic receive time
    wall: float  # wall-clock receive time (compares with send stamps: one machine, one clock)
    reference: Reference


def read_references(path: Path) -> list[Received]:
    data, offset, received = path.read_bytes(), 0, []
    while offset + RECORD.size <= len(data):
        t, wall, length = RECORD.unpack_from(data, offset)
        offset += RECORD.size
        if offset + length > len(data):
            break  # the recorder was stopped mid-record
        received.append(Received(t, wall, Reference.decode(data[offset : offset + length])))
        offset += length
    return received


def read_statuses(path: Path) -> list[dict]:
    if not path.exists():
        return []
    lines = path.read_text().splitlines()
    return [json.loads(line) for line in lines if line.endswith("}")]


def wait_for(predicate, timeout: float, what: str, processes: list[Process] = (), period: float = 0.05) -> None:
    """Until ``predicate()``; fails naming ``what`` (and any process that died meanwhile)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        for process in processes:
            assert process.alive(), f"{process.log_path.stem} exited while waiting for {what}:\n{process.log()[-3000:]}"
        time.sleep(period)
    if predicate():  # a test process starved past the deadline still sees what happened meanwhile
        return
    raise AssertionError(f"timed out after {timeout:.0f} s waiting for {what}")


def sweep_scenario(path: Path, start: np.ndarray, duration: float, period: float, amplitude: float) -> Path:
    """A scenario that moves the left hand from ``start`` sideways (world y) and back every
    ``period`` s: the target always changes, so whenever commands get through, the references
    move. Absolute targets, so that events fired while the operator's view of the robot is
    stale (a partition) cannot make the sweep drift; sideways and small, because larger or
    up/down sweeps drive the shoulders into their position limits, where they stop within one
    tick (a 70 rad/s² step on any network) and would hide what the network does to smoothness."""
    lines = [f'robot = "talos"\nduration = {duration}\n']
    for k, t in enumerate(np.arange(0.3, duration, period)):
        target = start + [0.0, amplitude if k % 2 == 0 else 0.0, 0.0]
        lines.append(f'[[events]]\nt = {t:.2f}\neffector = "left_hand"\nposition = {target.tolist()}\n')
    path.write_text("\n".join(lines))
    return path
