"""The secured two-machine deployment of ``docs/deploy.md``, on the hosts of a ``netns_lab.Lab``.

Robot host: ``seiko router`` (``router.json5`` as shipped: TLS and QUIC on 0.0.0.0:7447),
``seiko robot`` (``robot.json5``: TLS to localhost) and a status recorder (``monitor``).
Operator host: ``seiko operator`` (``operator.json5``) and a recorder of status and references,
both dialling the relay in ``wan``, which passes their traffic on to the robot host with faults.
"""

from __future__ import annotations

import json
import signal
import sys
from dataclasses import dataclass, field
from pathlib import Path

from deploy_stack import HERE, Credentials, Received, Relay, read_references, read_statuses, wait_for
from harness import Process
from netns_lab import RELAY_OPERATOR_SIDE, ROBOT_ADDRESS, Lab

PORT = 7447
OPERATOR = "op"


@dataclass
class Run:
    """What a deployment recorded, read after it stopped."""

    robot_statuses: list[dict]  # seen on the robot host
    operator_statuses: list[dict]  # seen on the operator host, through the relay
    references: list[Received]  # seen on the operator host, through the relay
    robot_summary: dict
    relay_stats: dict
    logs: dict[str, str]


@dataclass
class Deployment:
    lab: Lab
    credentials: Credentials
    directory: Path
    transport: str = "tls"  # how the operator host dials the router: "tls" or "quic"
    processes: dict[str, Process] = field(default_factory=dict)
    relay: Relay | None = None

    def _on(self, host: str, name: str, args: list[str], seiko: bool = True) -> Process:
        prefix = self.lab.exec_prefix(host)
        log = self.directory / f"{name}.log"
        process = Process.seiko(args, log, prefix) if seiko else Process([sys.executable, *args], log, prefix)
        self.processes[name] = process
        return process

    def _recorder(self, host: str, name: str, endpoint: str, references: bool) -> Process:
        args = [str(HERE / "ns_recorder.py"), "--zenoh-config", str(self.credentials.config("monitor")),
                "--connect", endpoint, "--out", str(self.directory / name)]
        return self._on(host, name, args + (["--references"] if references else []), seiko=False)

    def robot_statuses(self) -> list[dict]:
        return read_statuses(self.directory / "robot-recorder.status.jsonl")

    def start(self, profile: dict[str, float], scenario: Path) -> None:
        """Everything up, the relay with ``profile``, the operator playing ``scenario``;
        returns once the operator holds the lease and the robot runs its commands."""
        forward = f"{RELAY_OPERATOR_SIDE}:{PORT}={ROBOT_ADDRESS}:{PORT}"
        self.relay = Relay(["--tcp", forward, "--udp", forward], profile, self.directory / "relay.log",
                           self.lab.exec_prefix(self.lab.wan))
        router = self._on(self.lab.robot, "router", ["router", "--zenoh-config", str(self.credentials.config("router"))])
        wait_for(lambda: "up:" in router.log(), 20.0, "the router", [router])
        self._on(self.lab.robot, "robot", ["robot", "--preset", "talos", "--zenoh-config", str(self.credentials.config("robot")),
                                           "--summary", str(self.directory / "robot.json")])
        self._recorder(self.lab.robot, "robot-recorder", f"tls/localhost:{PORT}", references=False)
        running = list(self.processes.values())
        wait_for(lambda: self.robot_statuses(), 180.0, "the robot's first status", running)
        endpoint = f"{self.transport}/{RELAY_OPERATOR_SIDE}:{PORT}"
        self._recorder(self.lab.operator, "operator-recorder", endpoint, references=True)
        self._on(self.lab.operator, "operator", ["operator", "--input", f"scenario:{scenario}", "--name", OPERATOR,
                                                 "--zenoh-config", str(self.credentials.config("operator")),
                                                 "--connect", endpoint])
        # Start-up, not a product latency: beside two CPU hogs the operator process (Zenoh, TLS,
        # Pinocchio) took ~70 s to reach the router (run 101).
        wait_for(self.commanded_now, 180.0, "the operator's commands at the robot", list(self.processes.values()))

    @staticmethod
    def commanded(status: dict) -> bool:
        return status["lease_holder"] == OPERATOR and status["state"] == "running"

    def commanded_now(self) -> bool:
        statuses = self.robot_statuses()
        return bool(statuses) and self.commanded(statuses[-1])

    def stop(self) -> Run:
        """Stop everything (operator first, router last) and read what was recorded."""
        for name in ("operator", "operator-recorder", "robot-recorder", "robot", "router"):
            if name in self.processes:
                self.processes[name].stop(signal.SIGINT)
        relay_stats = self.relay.stop() if self.relay else {}
        summary_path = self.directory / "robot.json"
        return Run(
            robot_statuses=self.robot_statuses(),
            operator_statuses=read_statuses(self.directory / "operator-recorder.status.jsonl"),
            references=read_references(self.directory / "operator-recorder.refs")
            if (self.directory / "operator-recorder.refs").exists() else [],
            robot_summary=json.loads(summary_path.read_text()) if summary_path.exists() else {},
            relay_stats=relay_stats,
            logs={name: process.log() for name, process in self.processes.items()},
        )
