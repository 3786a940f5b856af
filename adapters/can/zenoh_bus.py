"""``ZenohCanBus``: a python-can interface that carries CAN frames over Zenoh.

It plays the part of a networked CAN gateway, so emulated motors can run in
another process (python-can's ``virtual`` bus works inside one process only).
Registered as python-can interface ``"zenoh"``::

    bus = can.Bus(interface="zenoh", channel="can0", connect=["tcp/127.0.0.1:7447"])

**Key expression:** ``<key_prefix>/<channel>/frames``, ``key_prefix`` defaulting
to ``seiko/can``. Every bus on a channel publishes and subscribes there, so
all of them see each other's frames, like nodes on one wire.

**Frame encoding** (one Zenoh sample per frame, little-endian, 24-byte header)::

    offset size  field
    0      u8    version = 1
    1      u8    flags: 0x01 extended id, 0x02 remote, 0x04 error frame,
                        0x08 CAN FD, 0x10 bitrate switch, 0x20 error state indicator
    2      u8    dlc (python-can's: number of data bytes, or the requested length of a remote frame)
    3      u8    reserved, 0
    4      u32   arbitration id (11 or 29 bits; error class bits for error frames)
    8      u64   sender id (random per bus object)
    16     f64   timestamp: sender's time.time() at send, s
    24     n     data, n = 0..64

Samples that do not decode into a valid :class:`can.Message` are dropped and
counted (:attr:`ZenohCanBus.malformed`). A bus does not receive its own frames
unless ``receive_own_messages=True`` (then they arrive with ``is_rx=False``);
the sender id tells them apart because buses of one process with the same
Zenoh settings share one session, the way one gateway serves several channels.

**Zenoh session** (default, loopback only): peer mode, listening on
``tcp/127.0.0.1:0`` (an ephemeral port), multicast scouting off, gossip on so
peers that connect to a common one mesh with each other (peers do not forward
for each other), lease 1000 ms so a frozen peer is dropped within about a
second. Keyword arguments: ``listen`` and ``connect`` (endpoint strings, a list
or one comma-separated string), ``lease_ms``, ``zenoh_config`` (path of a
JSON5 Zenoh config file used instead of the defaults; ``listen``/``connect``
still override it when given), ``key_prefix``, ``rx_queue_size`` (frames kept
when nobody reads; the oldest are dropped, like a socket buffer).

Publishing uses priority REAL_TIME and congestion control BLOCK: like a CAN
controller, a full link delays frames rather than silently dropping them
(``send``'s timeout is therefore not applied). Express is off so Zenoh may
batch frames sent in a burst: measured across two processes on loopback, a
command → reply round trip took the same (~350 µs median) either way, while
12 joints at 1 kHz (24 k frames/s) ran faster with batching.
"""

from __future__ import annotations

import json
import logging
import secrets
import struct
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any, Final

import can
import zenoh
from can.bus import CanProtocol

log = logging.getLogger(__name__)

HEADER: Final = struct.Struct("<BBBxIQd")
VERSION: Final = 1
FLAG_EXTENDED: Final = 0x01
FLAG_REMOTE: Final = 0x02
FLAG_ERROR: Final = 0x04
FLAG_FD: Final = 0x08
FLAG_BRS: Final = 0x10
FLAG_ESI: Final = 0x20
_FLAGS_KNOWN: Final = 0x3F


def encode_frame(msg: can.Message, sender: int, timestamp: float) -> bytes:
    """The Zenoh payload of ``msg`` (layout in the module docstring)."""
    if len(msg.data) > 64:
        raise ValueError(f"CAN frame data is at most 64 bytes, got {len(msg.data)}")
    flags = (
        FLAG_EXTENDED * msg.is_extended_id
        | FLAG_REMOTE * msg.is_remote_frame
        | FLAG_ERROR * msg.is_error_frame
        | FLAG_FD * msg.is_fd
        | FLAG_BRS * msg.bitrate_switch
        | FLAG_ESI * msg.error_state_indicator
    )
    return HEADER.pack(VERSION, flags, msg.dlc, msg.arbitration_id, sender, timestamp) + bytes(msg.data)


def decode_frame(payload: bytes, channel: str | None = None) -> tuple[int, can.Message]:
    """``(sender id, message)`` from a payload; ValueError if it is not a valid frame."""
    if len(payload) < HEADER.size:
        raise ValueError(f"payload of {len(payload)} bytes is shorter than the {HEADER.size}-byte header")
    version, flags, dlc, arb_id, sender, timestamp = HEADER.unpack_from(payload)
    if version != VERSION:
        raise ValueError(f"unknown frame encoding version {version}")
    if flags & ~_FLAGS_KNOWN:
        raise ValueError(f"unknown flag bits {flags:#04x}")
    msg = can.Message(
        timestamp=timestamp,
        arbitration_id=arb_id,
        is_extended_id=bool(flags & FLAG_EXTENDED),
        is_remote_frame=bool(flags & FLAG_REMOTE),
        is_error_frame=bool(flags & FLAG_ERROR),
        is_fd=bool(flags & FLAG_FD),
        bitrate_switch=bool(flags & FLAG_BRS),
        error_state_indicator=bool(flags & FLAG_ESI),
        dlc=dlc,
        data=payload[HEADER.size :],
        channel=channel,
        check=True,  # raises ValueError on inconsistent fields
    )
    return sender, msg


def _endpoints(value: str | Sequence[str]) -> list[str]:
    if isinstance(value, str):
        return [e.strip() for e in value.split(",") if e.strip()]
    return [str(e) for e in value]


def session_config(
    listen: str | Sequence[str] | None = None,
    connect: str | Sequence[str] | None = None,
    lease_ms: int = 1000,
    zenoh_config: str | None = None,
) -> zenoh.Config:
    """The Zenoh config a bus opens its session with (see the module docstring)."""
    if zenoh_config is not None:
        cfg = zenoh.Config.from_file(zenoh_config)
    else:
        cfg = zenoh.Config()
        cfg.insert_json5("mode", json.dumps("peer"))
        cfg.insert_json5("scouting/multicast/enabled", "false")
        cfg.insert_json5("scouting/gossip/enabled", "true")
        cfg.insert_json5("transport/link/tx/lease", str(int(lease_ms)))
        if listen is None:
            listen = ["tcp/127.0.0.1:0"]
    if listen is not None:
        cfg.insert_json5("listen/endpoints", json.dumps(_endpoints(listen)))
    if connect is not None:
        cfg.insert_json5("connect/endpoints", json.dumps(_endpoints(connect)))
    return cfg


class _Sessions:
    """Zenoh sessions shared by the buses of one process that use the same settings."""

    def __init__(self) -> None:
        self._lock = threading.Lock()
        self._open: dict[str, tuple[zenoh.Session, int]] = {}

    def acquire(self, key: str, make_config: Callable[[], zenoh.Config]) -> zenoh.Session:
        with self._lock:
            session, users = self._open.get(key, (None, 0))
            if session is None:
                session = zenoh.open(make_config())
            self._open[key] = (session, users + 1)
            return session

    def release(self, key: str) -> None:
        with self._lock:
            session, users = self._open[key]
            if users > 1:
                self._open[key] = (session, users - 1)
                return
            del self._open[key]
        try:
            session.close()
        except Exception as exc:  # close times out while a peer is frozen (SIGSTOP)
            log.warning("zenoh session close failed: %s", exc)


_SESSIONS = _Sessions()


class ZenohCanBus(can.BusABC):
    """A CAN channel carried over Zenoh (see the module docstring for the wire format)."""

    def __init__(
        self,
        channel: str = "can0",
        can_filters: can.typechecking.CanFilters | None = None,
        receive_own_messages: bool = False,
        *,
        key_prefix: str = "seiko/can",
        listen: str | Sequence[str] | None = None,
        connect: str | Sequence[str] | None = None,
        lease_ms: int = 1000,
        zenoh_config: str | None = None,
        rx_queue_size: int = 10000,
        **kwargs: Any,
    ) -> None:
        channel = str(channel)
        if not channel or any(c in channel for c in "/*$?#"):
            raise ValueError(f"channel {channel!r} must be a non-empty key-expression chunk (no / * $ ? #)")
        self.channel = channel
        self.key = f"{key_prefix}/{channel}/frames"
        self.channel_info = f"zenoh CAN channel {channel!r} on {self.key}"
        self._can_protocol = CanProtocol.CAN_FD
        self._receive_own = receive_own_messages
        self._sender = secrets.randbits(64)
        self._rx: deque[can.Message] = deque(maxlen=rx_queue_size)
        self._cond = threading.Condition()
        self._closed = False
        #: Samples dropped because they were not valid frames.
        self.malformed = 0

        self._session_key = json.dumps([zenoh_config, listen, connect, lease_ms], default=list)
        try:
            self._session = _SESSIONS.acquire(
                self._session_key, lambda: session_config(listen, connect, lease_ms, zenoh_config)
            )
        except zenoh.ZError as exc:
            raise can.CanInitializationError(f"cannot open zenoh session: {exc}") from exc
        try:
            self._pub = self._session.declare_publisher(
                self.key,
                congestion_control=zenoh.CongestionControl.BLOCK,
                priority=zenoh.Priority.REAL_TIME,
                express=False,
            )
            self._sub = self._session.declare_subscriber(self.key, self._on_sample)
        except zenoh.ZError as exc:
            _SESSIONS.release(self._session_key)
            raise can.CanInitializationError(f"cannot declare {self.key}: {exc}") from exc
        super().__init__(channel=channel, can_filters=can_filters, **kwargs)

    def _on_sample(self, sample: zenoh.Sample) -> None:
        try:
            sender, msg = decode_frame(sample.payload.to_bytes(), self.channel)
        except ValueError as exc:
            self.malformed += 1
            log.debug("%s: dropped malformed sample: %s", self.channel_info, exc)
            return
        own = sender == self._sender
        if own and not self._receive_own:
            return
        msg.is_rx = not own
        with self._cond:
            self._rx.append(msg)
            self._cond.notify()

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        with self._cond:
            self._cond.wait_for(lambda: self._rx or self._closed, timeout)
            if self._closed:
                raise can.CanOperationError(f"{self.channel_info} is shut down")
            return (self._rx.popleft() if self._rx else None), False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if self._closed:
            raise can.CanOperationError(f"{self.channel_info} is shut down")
        try:
            payload = encode_frame(msg, self._sender, time.time())
        except (ValueError, struct.error) as exc:
            raise can.CanOperationError(f"cannot encode {msg}: {exc}") from exc
        try:
            self._pub.put(payload)
        except zenoh.ZError as exc:
            raise can.CanOperationError(f"zenoh put failed: {exc}") from exc

    def shutdown(self) -> None:
        if self._is_shutdown:
            return
        super().shutdown()
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        for entity in (self._sub, self._pub):
            try:
                entity.undeclare()
            except zenoh.ZError as exc:
                log.debug("undeclare failed: %s", exc)
        _SESSIONS.release(self._session_key)
