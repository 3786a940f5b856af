"""``seiko router``: a Zenoh router, the hub that every other process connects to as a client.

Zenoh peers do not forward for one another and there is no ``zenohd`` on PyPI, but a Python
session opened in router mode routes publications, queries and liveliness between its clients.
Across machines it is also the one place where TLS, authentication and access control are
enforced (``deploy/zenoh/router.json5``).

Defaults are loopback-only (``tcp/127.0.0.1:7447``, no multicast scouting, 1 s lease).
``--zenoh-config`` replaces them; ``--listen``/``--connect`` still override its endpoints. The
session is always a router, whatever mode the file says. Every link that opens or closes is
logged with its remote address, interface and authenticated identity: the first place to look
when a client cannot connect.
"""

from __future__ import annotations

import argparse
import json
import logging
import threading

import zenoh

from seiko.services import session as zsession
from seiko.stop_signals import stop_on_signals

log = logging.getLogger("seiko.router")


def describe(link: zenoh.Link) -> str:
    identity = link.auth_identifier or "no certificate"
    return f"{link.dst} via {','.join(link.interfaces) or '?'} ({identity}, zid {link.zid})"


def _on_link(event: zenoh.LinkEvent) -> None:
    opened = event.kind == zenoh.SampleKind.PUT
    log.info("%s %s", "link from" if opened else "link closed:", describe(event.link))


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # robot_side: listen on the well-known port by default, connect to nothing.
    zsession.add_arguments(parser, robot_side=True)


def main(args: argparse.Namespace) -> int:
    stop = threading.Event()
    stop_on_signals(stop)
    config = zsession.config_from_arguments(args)
    config.insert_json5("mode", json.dumps("router"))
    session = zsession.open_config(config)
    listener = session.info.declare_link_events_listener(_on_link)
    log.info("router %s up: %s", session.zid(), json.loads(config.get_json("listen/endpoints")))
    try:
        stop.wait()
    finally:
        listener.undeclare()
        zsession.close_session(session)
    log.info("router stopped")
    return 0
