"""``seiko router`` with its loopback defaults: it routes between clients and stops cleanly."""

from __future__ import annotations

import json
import signal
from pathlib import Path

import pytest
import zenoh

from deploy_stack import wait_for
from harness import Process, free_port

pytestmark = pytest.mark.integration


def client(endpoint: str) -> zenoh.Session:
    config = {"mode": "client", "connect": {"endpoints": [endpoint]}, "scouting": {"multicast": {"enabled": False}}}
    return zenoh.open(zenoh.Config.from_json5(json.dumps(config)))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_the_router_routes_between_two_clients_and_stops_on_a_signal(tmp_path: Path, sig):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    router = Process.seiko(["router", "--listen", endpoint], tmp_path / "router.log")
    try:
        wait_for(lambda: "up:" in router.log(), 20.0, "the router", [router])
        # Clients do not talk to each other: everything between them goes through the router.
        publisher, subscriber = client(endpoint), client(endpoint)
        received: list[str] = []
        subscriber.declare_subscriber("seiko/robot/status", lambda sample: received.append(sample.payload.to_string()))
        # Until the router has the subscription: a publication before it is not routed.
        wait_for(lambda: publisher.put("seiko/robot/status", "through the router") or received, 20.0,
                 "the publication through the router", [router], period=0.1)
        assert received[0] == "through the router"
        assert "link from tcp/127.0.0.1" in router.log()  # each client's link is logged
        for session in (publisher, subscriber):
            session.close()
    finally:
        code = router.stop(sig)
    assert code == 0 and "router stopped" in router.log()
