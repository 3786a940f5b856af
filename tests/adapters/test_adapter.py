"""The adapter node on a real Zenoh session, with the kinematic backend."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
import zenoh

from seiko.adapters.adapter import AdapterConfig, AdapterNode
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
