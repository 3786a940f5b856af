"""The robot's status against the lease it reports: what an operator concludes from it holds."""

from __future__ import annotations

import time

from harness import wait_until

from seiko.protocol import Status
from seiko.services.robot.service import RobotService


def test_a_status_stamped_after_a_grant_shows_the_grant(service: RobotService):
    """Grants are answered on Zenoh's query thread while the loop builds a status. An operator
    drops its lease when a status stamped after the grant's reply does not show it holding
    (``LeaseKeeper``), so such a status must show the grant. Here the grant lands at the worst
    moment — right after the status has read the lease — as the query thread may (run 132: a
    test's operator, beside two CPU hogs, dropped and re-asked a lease granted a moment earlier,
    over and over, until the robot stopped answering within 30 s)."""
    received: list[Status] = []
    subscriber = service.session.declare_subscriber(service.keys.status, lambda s: received.append(Status.decode(s.payload.to_bytes())))
    token = service.session.liveliness().declare_token(service.keys.alive("operator", "alice"))
    lease, holders = service.lease, service.lease.holders
    assert wait_until(lambda: service.sort_liveliness() or "alice" in lease.alive, 10.0)
    granted_at: list[float] = []

    def holders_then_a_grant() -> dict[str, str]:
        seen = holders()
        if not granted_at:
            assert lease.acquire("alice", 0).granted
            granted_at.append(time.time())  # the reply's stamp is taken after the grant
        return seen

    lease.holders = holders_then_a_grant
    service.publish_status()
    assert wait_until(lambda: received, 10.0)
    status = received[0]
    shows_alice = all(e.holder == "alice" for e in status.effectors)
    assert status.header.stamp <= granted_at[0] or shows_alice, (status.header.stamp, granted_at[0], status.effectors)
    del subscriber, token
