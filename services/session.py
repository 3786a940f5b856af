"""Opening Zenoh sessions the same way in every process, and publishing with each key's QoS.

Defaults are loopback-only: every process listens on ``tcp/127.0.0.1`` (the robot service on
the well-known port, the others on an ephemeral one), multicast scouting is off, gossip is on so
that processes which connect to the robot also mesh with each other, and the lease is 1 s. A
standard Zenoh JSON5 file (``--zenoh-config``) replaces these defaults entirely; ``--connect``
and ``--listen`` then still override its endpoints, so the same binaries run across machines.

These are transport settings, beside the session code: the wire protocol itself (keys, messages)
is ``seiko.protocol``, which knows nothing of Zenoh. ``docs/protocol.md`` documents both.
"""

from __future__ import annotations

import argparse
import json
import logging
from dataclasses import dataclass

import zenoh

log = logging.getLogger(__name__)

DEFAULT_ROBOT_PORT = 7447
ROBOT_ENDPOINT = f"tcp/127.0.0.1:{DEFAULT_ROBOT_PORT}"


@dataclass(frozen=True)
class QoS:
    """How a key is published; ``declare_publisher`` maps these names onto Zenoh's enums.

    ``congestion``: "block" (never dropped: the publisher waits) or "drop" (the oldest data is
    dropped under congestion). ``express``: sent at once, not batched.
    """

    reliable: bool
    congestion: str
    priority: str
    express: bool


QOS = {
    "cmd/effectors": QoS(reliable=True, congestion="drop", priority="interactive_high", express=True),
    "cmd/contacts": QoS(reliable=True, congestion="block", priority="interactive_high", express=True),
    "cmd/base_wrench": QoS(reliable=True, congestion="block", priority="interactive_high", express=True),
    "reference": QoS(reliable=True, congestion="drop", priority="real_time", express=True),
    "joints/state": QoS(reliable=True, congestion="drop", priority="real_time", express=True),
    "wrench": QoS(reliable=True, congestion="drop", priority="real_time", express=True),
    "status": QoS(reliable=True, congestion="drop", priority="data", express=False),
}

_PRIORITY = {
    "real_time": zenoh.Priority.REAL_TIME,
    "interactive_high": zenoh.Priority.INTERACTIVE_HIGH,
    "data": zenoh.Priority.DATA,
}
_CONGESTION = {"block": zenoh.CongestionControl.BLOCK, "drop": zenoh.CongestionControl.DROP}


def zenoh_config(
    mode: str = "peer",
    listen: tuple[str, ...] = ("tcp/127.0.0.1:0",),
    connect: tuple[str, ...] = (),
    lease_ms: int = 1000,
    gossip: bool = True,
) -> dict:
    """A loopback-only Zenoh configuration (JSON5-compatible dict).

    Defaults: listen on an ephemeral loopback port, multicast scouting off, gossip on (so
    peers that connect to one well-known peer mesh with each other: Zenoh peers do not route
    for one another), and a 1 s lease so that a frozen peer is detected within ~1 s.
    """
    return {
        "mode": mode,
        "listen": {"endpoints": list(listen)},
        "connect": {"endpoints": list(connect)},
        "scouting": {"multicast": {"enabled": False}, "gossip": {"enabled": gossip}},
        "transport": {"link": {"tx": {"lease": int(lease_ms)}}},
    }


def add_arguments(parser: argparse.ArgumentParser, robot_side: bool = False) -> None:
    """``--zenoh-config``, ``--connect``, ``--listen`` and ``--robot-id``."""
    group = parser.add_argument_group("network")
    group.add_argument("--robot-id", default="robot", help="key prefix seiko/<robot-id>/ (default: robot)")
    group.add_argument("--zenoh-config", metavar="FILE", help="a Zenoh JSON5 configuration file")
    group.add_argument(
        "--connect", action="append", metavar="ENDPOINT",
        help=f"endpoint to connect to, repeatable (default: {'none' if robot_side else ROBOT_ENDPOINT})",
    )
    group.add_argument(
        "--listen", action="append", metavar="ENDPOINT",
        help=f"endpoint to listen on, repeatable (default: {ROBOT_ENDPOINT if robot_side else 'tcp/127.0.0.1:0'})",
    )
    parser.set_defaults(robot_side=robot_side)


def config_from_arguments(args: argparse.Namespace) -> zenoh.Config:
    robot_side = getattr(args, "robot_side", False)
    if args.zenoh_config:
        config = zenoh.Config.from_file(args.zenoh_config)
        if args.connect:
            config.insert_json5("connect/endpoints", json.dumps(args.connect))
        if args.listen:
            config.insert_json5("listen/endpoints", json.dumps(args.listen))
        return config
    listen = args.listen or ([ROBOT_ENDPOINT] if robot_side else ["tcp/127.0.0.1:0"])
    connect = args.connect or ([] if robot_side else [ROBOT_ENDPOINT])
    return zenoh.Config.from_json5(json.dumps(zenoh_config(listen=tuple(listen), connect=tuple(connect))))


def open_session(args: argparse.Namespace) -> zenoh.Session:
    return zenoh.open(config_from_arguments(args))


def close_session(session: zenoh.Session) -> None:
    """Close, tolerating a peer that is frozen (close then times out)."""
    try:
        session.close()
    except Exception as error:  # noqa: BLE001 - shutting down: nothing else to do
        log.debug("zenoh session close: %s", error)


def declare_publisher(session: zenoh.Session, key: str, qos_name: str) -> zenoh.Publisher:
    qos = QOS[qos_name]
    return session.declare_publisher(
        key,
        congestion_control=_CONGESTION[qos.congestion],
        priority=_PRIORITY[qos.priority],
        express=qos.express,
    )
