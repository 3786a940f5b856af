"""Opening Zenoh sessions the same way in every process, and publishing with each key's QoS.

Defaults are loopback-only: every process listens on ``tcp/127.0.0.1`` (the robot service on
the well-known port, the others on an ephemeral one), multicast scouting is off, gossip is on so
that processes which connect to the robot also mesh with each other, and the lease is 1 s. A
standard Zenoh JSON5 file (``--zenoh-config``) replaces these defaults entirely; ``--connect``
and ``--listen`` then still override its endpoints, so the same binaries run across machines.

These are transport settings, beside the session code: the wire protocol itself (keys, messages)
is ``seiko.protocol``, which knows nothing of Zenoh. ``docs/protocol.md`` documents both.

A session Zenoh cannot open — a port already in use, a missing configuration file, certificate
or password file — is the user's to fix: a ``UsageError`` that names the port, the file and the
setting, where Zenoh's own message names a Rust source file.
"""

from __future__ import annotations

import argparse
import json
import logging
import re
from dataclasses import dataclass
from pathlib import Path

import zenoh

from seiko.protocol import Keys
from seiko.services.usage import UsageError, port_in_use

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

# The settings of a Zenoh configuration that name files (TLS and QUIC share the tls section).
FILE_SETTINGS = (
    "transport/link/tls/root_ca_certificate",
    "transport/link/tls/listen_certificate",
    "transport/link/tls/listen_private_key",
    "transport/link/tls/connect_certificate",
    "transport/link/tls/connect_private_key",
    "transport/auth/usrpwd/dictionary_file",
)
_ADDRESS_IN_USE = re.compile(r"(\[[0-9A-Fa-f:.]+\]:\d+|[\w.-]+:\d+): Address already in use")
_RUST_LOCATION = re.compile(r"\s+at \S+\.rs:\d+\.?")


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


def robot_id(text: str) -> str:
    """``--robot-id``: one plain key chunk, checked where it is typed (argparse's one clean line)."""
    try:
        Keys(text)
    except ValueError as error:
        raise argparse.ArgumentTypeError(str(error)) from None
    return text


def add_arguments(parser: argparse.ArgumentParser, robot_side: bool = False) -> None:
    """``--zenoh-config``, ``--connect``, ``--listen`` and ``--robot-id``."""
    group = parser.add_argument_group("network")
    group.add_argument("--robot-id", default="robot", type=robot_id, help="key prefix seiko/<robot-id>/ (default: robot)")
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
    """The session's configuration; a ``UsageError`` for a bad file or an endpoint Zenoh cannot parse."""
    robot_side = getattr(args, "robot_side", False)
    config = load_config_file(args.zenoh_config) if args.zenoh_config else None
    try:
        if config is not None:
            if args.connect:
                config.insert_json5("connect/endpoints", json.dumps(args.connect))
            if args.listen:
                config.insert_json5("listen/endpoints", json.dumps(args.listen))
            return config
        listen = args.listen or ([ROBOT_ENDPOINT] if robot_side else ["tcp/127.0.0.1:0"])
        connect = args.connect or ([] if robot_side else [ROBOT_ENDPOINT])
        return zenoh.Config.from_json5(json.dumps(zenoh_config(listen=tuple(listen), connect=tuple(connect))))
    except zenoh.ZError as error:
        raise UsageError(zenoh_reason(error)) from None


def load_config_file(path: str) -> zenoh.Config:
    """A Zenoh configuration file whose files (certificates, keys, passwords) all exist."""
    if not Path(path).is_file():
        raise UsageError(f"no such Zenoh configuration file: {path}")
    try:
        config = zenoh.Config.from_file(path)
    except zenoh.ZError as error:
        raise UsageError(f"{path}: {zenoh_reason(error)}") from None
    for setting in FILE_SETTINGS:
        try:
            named = json.loads(config.get_json(setting))
        except zenoh.ZError:  # the section is absent altogether
            continue
        if isinstance(named, str) and not Path(named).is_file():
            raise UsageError(f"{path}: {setting}: no such file: {named}")
    return config


def zenoh_reason(error: zenoh.ZError) -> str:
    """Zenoh's message for a person: a busy port said so, the Rust source locations left out."""
    text = str(error)
    busy = _ADDRESS_IN_USE.search(text)
    if busy:
        return port_in_use(busy.group(1))
    return _RUST_LOCATION.sub("", text).strip()


def open_config(config: zenoh.Config) -> zenoh.Session:
    """A session; a ``UsageError`` when Zenoh refuses the configuration (every input to it is the
    user's: endpoints, certificates, the port it listens on)."""
    try:
        return zenoh.open(config)
    except zenoh.ZError as error:
        raise UsageError(zenoh_reason(error)) from None


def open_session(args: argparse.Namespace) -> zenoh.Session:
    return open_config(config_from_arguments(args))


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
