"""The secured deployment on loopback: mutual TLS, user/password and access control at the router.

One router and one robot service (``seiko router`` / ``seiko robot`` with the configs rendered
by ``make-dev-certs.sh``) serve every test of the module; the clients are sessions of the test
process, opened with the same configs, altered per case (no certificate, another CA's
certificate, a wrong password, another identity's credentials).
"""

from __future__ import annotations

import json
import socket
import threading
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import zenoh

from deploy_stack import Credentials, wait_for
from harness import Process, free_port
from seiko.protocol import EffectorCommand, Keys, PoseMode, Reference, Status
from seiko.services.operator.client import OperatorClient

pytestmark = pytest.mark.integration

KEYS = Keys("robot")


@dataclass
class Secured:
    """The router's endpoint, the credentials, and the sessions opened by a test."""

    endpoint: str
    credentials: Credentials
    processes: list[Process]
    sessions: list[zenoh.Session] = field(default_factory=list)

    def config(self, identity: str, *, user: str | None = None, password: str | None = None,
               certificate_of: Credentials | None = None, certificate: bool = True,
               endpoint: str | None = None) -> zenoh.Config:
        """``identity``'s rendered config; the other arguments swap a part of it."""
        config = zenoh.Config.from_file(self.credentials.config(identity))
        config.insert_json5("connect/endpoints", json.dumps([endpoint or self.endpoint]))
        config.insert_json5("connect/timeout_ms", "1500")  # refusals are reported after this
        if user is not None:
            config.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
            config.insert_json5("transport/auth/usrpwd/password", json.dumps(self.credentials.password(user)))
        if password is not None:
            config.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
        if certificate_of is not None:
            config.insert_json5("transport/link/tls/connect_certificate", json.dumps(certificate_of.file(f"{identity}.pem")))
            config.insert_json5("transport/link/tls/connect_private_key", json.dumps(certificate_of.file(f"{identity}.key")))
        if not certificate:
            config.insert_json5("transport/link/tls/connect_certificate", "null")
            config.insert_json5("transport/link/tls/connect_private_key", "null")
        return config

    def open(self, config: zenoh.Config) -> zenoh.Session:
        session = zenoh.open(config)
        self.sessions.append(session)
        return session

    def close_sessions(self) -> None:
        for session in self.sessions:
            try:
                session.close()
            except Exception:  # noqa: BLE001
                pass
        self.sessions.clear()


@pytest.fixture(scope="module")
def secured(credentials: Credentials, tmp_path_factory: pytest.TempPathFactory) -> Iterator[Secured]:
    logs = tmp_path_factory.mktemp("secured")
    port = free_port()
    # 127.0.0.2 is loopback too, but not a name in the router's certificate.
    router = Process.seiko(
        ["router", "--zenoh-config", str(credentials.config("router")),
         "--listen", f"tls/127.0.0.1:{port}", "--listen", f"tls/127.0.0.2:{port}"],
        logs / "router.log",
    )
    # The robot's client gives up after 10 s without a router: the router listens first.
    wait_for(lambda: listening(port), 60.0, "the router's port", [router])
    robot = Process.seiko(
        ["robot", "--preset", "talos", "--zenoh-config", str(credentials.config("robot")),
         "--connect", f"tls/localhost:{port}", "--summary", str(logs / "robot.json")],
        logs / "robot.log",
    )
    stack = Secured(f"tls/localhost:{port}", credentials, [router, robot])
    try:
        yield stack
    finally:
        stack.close_sessions()
        robot.stop()
        router.stop()


@pytest.fixture
def observer(secured: Secured) -> Iterator[OperatorClient]:
    """A genuine monitor: it sees the robot's status and references."""
    client = OperatorClient(secured.open(secured.config("monitor")), KEYS, "observer")
    wait_for(lambda: client.latest_status() is not None, 40.0, "the robot's status", secured.processes)
    yield client
    secured.close_sessions()


def refused(secured: Secured, config: zenoh.Config) -> str:
    """The error of a connection attempt that must fail."""
    with pytest.raises(zenoh.ZError) as error:
        secured.open(config)
    return str(error.value)


def test_a_client_without_a_certificate_of_our_ca_cannot_connect(secured: Secured, tmp_path: Path):
    assert "Unable to connect" in refused(secured, secured.config("operator", certificate=False))
    # Same CN, same user and password, but a certificate from another CA.
    impostor = Credentials.make(tmp_path / "impostor")
    assert "Unable to connect" in refused(secured, secured.config("operator", certificate_of=impostor))
    # The router logged no link for either (a link means TLS and authentication succeeded).
    assert "seiko-operator" not in secured.processes[0].log()


def test_a_client_refuses_a_router_that_is_not_the_name_it_dialled(secured: Secured):
    """The router's certificate names localhost and 127.0.0.1: dialling 127.0.0.2 reaches the
    same router, but the name check fails, as it would for a man in the middle."""
    port = secured.endpoint.rsplit(":", 1)[1]
    assert "Unable to connect" in refused(secured, secured.config("operator", endpoint=f"tls/127.0.0.2:{port}"))


def test_the_router_accepts_no_unencrypted_link(credentials: Credentials):
    config = zenoh.Config.from_file(credentials.config("router"))
    config.insert_json5("listen/endpoints", json.dumps(["tcp/127.0.0.1:0"]))
    with pytest.raises(zenoh.ZError, match="Unsupported protocol: tcp"):
        zenoh.open(config)


def test_a_client_with_a_wrong_password_cannot_connect(secured: Secured):
    assert "Unable to connect" in refused(secured, secured.config("operator", password="guessed"))
    # The operator's certificate with the monitor's (valid) password: the user is operator.
    assert "Unable to connect" in refused(
        secured, secured.config("operator", password=secured.credentials.password("monitor")))


def hand(reference: Reference):
    return next(e for e in reference.effectors if e.name == "left_hand")


class References:
    """Every reference a session receives."""

    def __init__(self, session: zenoh.Session) -> None:
        self.lock = threading.Lock()
        self.received: list[Reference] = []
        self.subscriber = session.declare_subscriber(KEYS.reference, self._on_sample)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        with self.lock:
            self.received.append(Reference.decode(sample.payload.to_bytes()))

    def since(self, count: int) -> list[Reference]:
        with self.lock:
            return self.received[count:]


def listening(port: int) -> bool:
    with socket.socket() as probe:
        return probe.connect_ex(("127.0.0.1", port)) == 0


def try_to_command(client: OperatorClient, status: Status, seconds: float) -> bool:
    """Ask for the lease (its token kept for the commands), then stream a target 0.1 m above the
    hand; returns "granted"."""
    granted = client.acquire(timeout=1.0)
    pose = status.effector("left_hand")
    command = EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, pose.position + [0.0, 0.0, 0.1], pose.orientation)
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        client.send_effectors([command])
        time.sleep(0.01)
    return granted


@pytest.mark.parametrize(
    "identity, swap",
    [
        ("monitor", {}),  # authenticated, but a read-only role
        ("operator", {"user": "monitor"}),  # the operator's certificate, the monitor's user
        ("monitor", {"user": "operator"}),  # the monitor's certificate, the operator's user
        ("robot", {"user": "operator"}),  # the robot's key, on loopback, with the operator's user
    ],
    ids=["monitor", "operator-cert-monitor-user", "monitor-cert-operator-user", "robot-cert-operator-user"],
)
def test_an_unauthorised_client_cannot_command_the_robot(secured: Secured, observer: OperatorClient, identity, swap):
    references = References(observer.session)
    intruder = OperatorClient(secured.open(secured.config(identity, **swap)), KEYS, "intruder")
    time.sleep(0.5)  # declarations reach the router
    status = observer.latest_status()
    start = hand(references.since(0)[-1]).target_position
    count = len(references.since(0))

    granted = try_to_command(intruder, status, seconds=1.0)

    assert not granted
    # The robot publishes on, unharmed (how many references reach this process is the machine's
    # business: the key drops what a starved subscriber cannot take; run 71 got 91 of ~750).
    seq = references.since(0)[-1].header.seq
    wait_for(lambda: references.since(0)[-1].header.seq > seq, 30.0, "a reference after the attempt", secured.processes)
    after = references.since(count)
    # Nothing it sent reached the robot: no lease, no command applied, not even a rejection.
    assert observer.latest_status().lease_holder == ""
    assert {r.command_seq for r in after} == {0}
    assert np.linalg.norm(hand(after[-1]).target_position - start) < 1e-6
    assert not [reason for reason, _ in observer.drain_rejections() if "intruder" in reason]


def test_the_operator_identity_commands_the_robot(secured: Secured, observer: OperatorClient):
    """The positive control of the test above: the same client code, with the right credentials."""
    references = References(observer.session)
    operator = OperatorClient(secured.open(secured.config("operator")), KEYS, "alice")
    wait_for(lambda: references.since(0), 30.0, "a reference", secured.processes)
    status = observer.latest_status()
    start = hand(references.since(0)[-1]).target_position
    count = len(references.since(0))

    assert try_to_command(operator, status, seconds=1.5)

    def on_its_way_up() -> bool:
        # Streaming on: on a busy machine the references carrying the commands come late.
        try_to_command(operator, status, seconds=0.05)
        after = references.since(count)
        return bool(after) and after[-1].command_seq > 0 and hand(after[-1]).target_position[2] - start[2] > 0.01

    wait_for(on_its_way_up, 30.0, "the hand on its way up, by alice's commands", secured.processes)
    assert observer.latest_status().lease_holder == "alice"
    operator.release()
    wait_for(lambda: observer.latest_status().lease_holder == "", 30.0, "the lease released")


# Who may put what (the router's access control). Keys under another robot id, so that the
# robot service of the module sees none of this.
PROBE = Keys("acl-probe")
MAY_PUT = {
    "operator": {PROBE.cmd_effectors, PROBE.cmd_contacts},
    "robot": {PROBE.reference, PROBE.status},
    "adapter": {PROBE.joints_state, PROBE.wrench("left_hand")},
    "monitor": set(),
}


def test_each_identity_may_put_only_the_keys_of_its_role(secured: Secured, observer: OperatorClient):
    received: set[tuple[str, str]] = set()
    observer.session.declare_subscriber(
        PROBE.everything, lambda sample: received.add((sample.payload.to_string(), str(sample.key_expr))))
    keys = sorted(set().union(*MAY_PUT.values()))
    sessions = {identity: secured.open(secured.config(identity)) for identity in MAY_PUT}

    def delivered() -> dict[str, set[str]]:
        return {identity: {key for sender, key in received if sender == identity} for identity in MAY_PUT}

    def allowed_arrived() -> bool:
        # Every identity puts on every key, again each time: a put before the router knows the
        # subscriber is lost. Until each allowed put has arrived (the denied ones never do).
        for identity, session in sessions.items():
            for key in keys:
                session.put(key, identity)
        return all(MAY_PUT[identity] <= got for identity, got in delivered().items())

    wait_for(allowed_arrived, 30.0, "the allowed puts")
    assert delivered() == MAY_PUT


def test_only_the_robot_identity_may_answer_the_control_lease(secured: Secured, observer: OperatorClient):
    """An impostor queryable on control (or info) would hand out fake leases: it is never reached."""
    impostor = secured.open(secured.config("operator"))
    impostor.declare_queryable(PROBE.control, lambda query: query.reply(PROBE.control, b"granted"))
    genuine = secured.open(secured.config("robot"))
    genuine.declare_queryable(PROBE.info, lambda query: query.reply(PROBE.info, b"robot"))
    operator = secured.open(secured.config("operator"))
    # The genuine queryable answers once the declarations have reached the router; the impostor's
    # was declared before it, and is never reached.
    wait_for(lambda: [r.ok.payload.to_bytes() for r in operator.get(PROBE.info, timeout=1.0) if r.ok] == [b"robot"],
             30.0, "the genuine queryable")
    assert [r.ok.payload.to_bytes() for r in operator.get(PROBE.control, timeout=1.0) if r.ok] == []
