"""The adapter node on a real Zenoh session: the references it follows, and its log (what it
waits for, watchdog holds without flapping)."""

from __future__ import annotations

import itertools
import json
import logging
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest
import zenoh
from harness import wait_until

from seiko.adapters import adapter as adapter_module
from seiko.adapters.adapter import AdapterConfig, AdapterNode, Measurement
from seiko.adapters.sim.kinematic import KinematicBackend
from seiko.protocol import Header, Keys, Kind, Reference
from seiko.services.launch.local_stack import free_port
from seiko.services.session import zenoh_config

DT = 0.002


@pytest.fixture
def sessions():
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    adapter_side = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(listen=(endpoint,)))))
    robot_side = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(listen=(), connect=(endpoint,)))))
    yield adapter_side, robot_side
    robot_side.close()
    adapter_side.close()


def reference(seq: int, stamp: float, positions) -> bytes:
    positions = np.asarray(positions, float)
    return Reference(Header(Kind.REFERENCE, seq, stamp, "robot/robot"), 0, 0.0, np.zeros(7 + len(positions)),
                     np.zeros(6 + len(positions)), np.zeros(len(positions)), positions, []).encode()


def test_a_reference_delivered_late_never_takes_the_joints_back(sessions):
    """A reference older than the one applied (lower seq, earlier stamp) is dropped; a restarted
    robot service (seq from 1 again, later stamps) is followed."""
    adapter_side, robot_side = sessions
    keys = Keys("robot")
    backend = KinematicBackend(np.zeros(2))
    adapter = AdapterNode(adapter_side, keys, backend, np.full(2, -3.0), np.full(2, 3.0), np.full(2, 1e3),
                          AdapterConfig(rate=1 / DT))
    publisher = robot_side.declare_publisher(keys.reference)

    def until(predicate, timeout: float = 10.0) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            adapter.tick(DT)
            if predicate():
                return True
            time.sleep(0.005)
        return False

    now = time.time()
    assert until(lambda: publisher.put(reference(500, now, [0.2, 0.2])) or np.allclose(backend.positions, 0.2))
    publisher.put(reference(499, now - 0.002, [0.1, 0.1]))
    assert until(lambda: adapter.out_of_order == 1)
    adapter.tick(DT)
    assert np.allclose(backend.positions, 0.2) and adapter.received >= 1
    assert until(lambda: publisher.put(reference(1, now + 1.0, [0.3, 0.3])) or np.allclose(backend.positions, 0.3))
    assert adapter.out_of_order == 1
    adapter.close()


# --- the log --------------------------------------------------------------------------------------


JOINTS = 2
KEYS = Keys("robot")


class StillBackend:
    """A backend that takes commands and measures nothing (no joint states are published)."""

    def command(self, positions: np.ndarray, torques: np.ndarray, reference: Reference) -> None:
        pass

    def hold(self) -> None:
        pass

    def step(self, dt: float) -> Measurement:
        return Measurement(np.zeros(JOINTS), np.zeros(JOINTS), np.zeros(JOINTS), valid=False)


@pytest.fixture
def session() -> Iterator[zenoh.Session]:
    session = zenoh.open(zenoh.Config.from_json5(json.dumps(zenoh_config(listen=(f"tcp/127.0.0.1:{free_port()}",)))))
    try:
        yield session
    finally:
        session.close()


def adapter_lines(caplog: pytest.LogCaptureFixture, text: str) -> list[str]:
    return [r.getMessage() for r in caplog.records if r.name == "seiko.adapter" and text in r.getMessage()]


def test_the_adapter_says_what_it_waits_for_and_logs_holds_without_flapping(
    session: zenoh.Session, caplog: pytest.LogCaptureFixture, monkeypatch: pytest.MonkeyPatch,
):
    caplog.set_level(logging.INFO, logger="seiko.adapter")
    monkeypatch.setattr(adapter_module, "HOLD_LOG_INTERVAL", 3600.0)  # every hold of this test falls within one interval
    node = AdapterNode(
        session, KEYS, StillBackend(), -np.ones(JOINTS), np.ones(JOINTS), np.ones(JOINTS),
        # A watchdog long enough that a stall of this test's thread on a busy machine rarely trips
        # it; when one does, that is one more hold, and only the counts below grow.
        AdapterConfig(rate=500.0, watchdog_timeout=0.2, identity="test"),
    )
    publisher = session.declare_publisher(KEYS.reference)
    seq = itertools.count(1)

    def track() -> None:
        """References until the node tracks them."""
        def flowing() -> bool:
            publisher.put(reference(next(seq), time.time(), np.zeros(JOINTS)))
            time.sleep(DT)  # the robot's period
            return not node.holding

        assert wait_until(flowing, 30.0, period=0.0)

    stop = threading.Event()
    runner = threading.Thread(target=node.run, args=(stop,))
    runner.start()
    try:
        assert wait_until(lambda: adapter_lines(caplog, "waiting for references on seiko/robot/reference"), 30.0)
        for _ in range(3):  # references come and go: the watchdog trips each time
            track()
            assert wait_until(lambda: node.holding, 30.0)
        trips = node.watchdog_trips
        assert trips >= 3
        assert len(adapter_lines(caplog, "references flowing: tracking")) == 1
        # The first hold and its end; the next two holds only counted.
        assert adapter_lines(caplog, ": holding") == ["no reference for 200 ms: holding"]
        assert len(adapter_lines(caplog, "references back after")) == 1
        # Past the interval, the next hold is logged with the ones that were not.
        monkeypatch.setattr(adapter_module, "HOLD_LOG_INTERVAL", 0.0)
        track()
        assert wait_until(lambda: node.holding, 30.0)
        track()
        holds = adapter_lines(caplog, ": holding")
        assert holds[1] == f"no reference for 200 ms: holding ({trips - 1} more holds since the last such line)"
        assert len(adapter_lines(caplog, "references back after")) >= 2
    finally:
        stop.set()
        runner.join(30.0)
        node.close()
        publisher.undeclare()
