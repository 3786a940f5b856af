"""What the robot service receives, sorted as it arrives: kept, or rejected with its reason.

Each arriving message (the robot service drains them from Zenoh's ring buffers while it waits
for its tick) gets only what is cheap, before any message body is decoded: read the header,
check its kind, and for operator keys (``cmd/*``) check the lease — sender *and* token of a
holder (``seiko.services.robot.lease``) — and a rate limit per key and holder (so that one
operator's flood never throttles another's commands). A stranger's flood then costs
a header read per message and never displaces a lease holder's commands. Which effectors a holder
may command is the loop's check, against the lease as it is when the command is applied. What is
kept waits for the control loop, bounded:

- ``cmd/effectors``: the newest accepted message of each holder (each supersedes its last);
- ``cmd/contacts``, ``cmd/base_wrench``: in order, up to a queue length (overflow is rejected);
- ``wrench/<effector>``: the newest per known effector; ``joints/state``: the newest.

The loop decodes and validates the bodies (``RobotService``). The inbox is fed from the loop's
thread (``RobotService.collect``); joint states, which wake the lock-step loop, come from a
Zenoh callback, hence the lock.
"""

from __future__ import annotations

import threading
import time
from collections import Counter, deque
from dataclasses import dataclass

import zenoh

from seiko.protocol import SCHEMA_VERSION, Header, Kind, ProtocolError, peek_header
from seiko.services.robot.lease import Lease
from seiko.services.robot.rejections import Rejections

BUCKETS_KEPT = 64  # rate-limit buckets before those of senders no longer holding a lease are dropped


# Offsets in a header (seiko.protocol): version u8, kind u8, seq u64, stamp f64, lease u64, sender.
_LEASE, _SENDER = 18, 26


@dataclass
class Received:
    """A message kept for the loop: its bytes, its header and when it arrived (``perf_counter``)."""

    payload: bytes
    header: Header
    arrival: float


class TokenBucket:
    """At most ``rate`` messages per second on average, ``burst`` at once."""

    def __init__(self, rate: float, burst: float) -> None:
        self.rate, self.burst = rate, burst
        self.tokens, self.last = burst, time.perf_counter()

    def take(self, now: float) -> bool:
        # An arrival stamped before the bucket existed (made for a new holder) adds nothing.
        self.tokens = min(self.burst, self.tokens + max(0.0, now - self.last) * self.rate)
        self.last = max(self.last, now)
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class Inbox:
    def __init__(
        self, lease: Lease, rejections: Rejections, effectors: set[str], command_rate: float = 1000.0,
        queue: int = 256,
    ) -> None:
        self.lease, self.rejections, self.effectors = lease, rejections, effectors
        self._lock = threading.Lock()
        self._effector_commands: dict[str, Received] = {}  # by sender: holders only
        self._contacts: deque[Received] = deque()
        self._base_wrenches: deque[Received] = deque()
        self._wrenches: dict[str, Received] = {}
        self._joint_state: Received | None = None
        self.joint_state_arrived = threading.Event()  # the lock-step tick
        self.queue = queue
        self.command_rate = command_rate
        self._buckets: dict[tuple[str, str], TokenBucket] = {}  # by (key, holder)
        self._refused: Counter[tuple[str, bytes]] = Counter()  # the flood path, worded at flush

    # --- sorting what arrives ------------------------------------------------------------------------

    def _header(self, sample: zenoh.Sample, key: str, kind: Kind, payload: bytes | None = None) -> Received | None:
        payload = sample.payload.to_bytes() if payload is None else payload
        try:
            header = peek_header(payload)
        except ProtocolError as error:
            self.rejections.add(f"malformed {key}: {error}")
            return None
        if header.kind is not kind:
            self.rejections.add(f"{key}: expected {kind.name}, got {header.kind.name}")
            return None
        return Received(payload, header, time.perf_counter())

    def _operator(self, sample: zenoh.Sample, key: str, kind: Kind) -> Received | None:
        """An operator command: from a lease holder, with its token, within the rate limit."""
        payload = sample.payload.to_bytes()
        tokens = self.lease.tokens  # a frozenset the lease replaces, never mutates: no lock needed
        if len(payload) > _SENDER and payload[0] == SCHEMA_VERSION and payload[1] == kind and (
            int.from_bytes(payload[_LEASE:_SENDER], "little") not in tokens
        ):
            # The flood path: no holder's token. Counted by (key, sender bytes); the reason is
            # worded once per status (``flush``), not per message.
            size = payload[_SENDER]
            self._refused[(key, payload[_SENDER + 1 : _SENDER + 1 + min(size, 64)] if size < 0x80 else b"?")] += 1
            return None
        received = self._header(sample, key, kind, payload)
        if received is None:
            return None
        header = received.header
        refused = self.lease.admit(header.sender, header.lease, received.arrival)
        if refused is not None:
            self.rejections.add(f"{key} from {header.sender or '?'}: {refused}")
            return None
        with self._lock:
            allowed = self._bucket(key, header.sender).take(received.arrival)
        if not allowed:
            self.rejections.add(f"{key} from {header.sender}: rate limit ({self.command_rate:.0f}/s)")
            return None
        return received

    def _bucket(self, key: str, sender: str) -> TokenBucket:
        """The rate limit of ``sender`` (a holder) on ``key``; under the lock."""
        bucket = self._buckets.get((key, sender))
        if bucket is None:
            if len(self._buckets) >= BUCKETS_KEPT:
                # Holders come and go (a client may cycle names): keep the current ones' only.
                holders = set(self.lease.holders().values())
                self._buckets = {k: b for k, b in self._buckets.items() if k[1] in holders}
            bucket = self._buckets[(key, sender)] = TokenBucket(self.command_rate, self.command_rate / 10.0)
        return bucket

    def on_effector_commands(self, sample: zenoh.Sample) -> None:
        received = self._operator(sample, "cmd/effectors", Kind.EFFECTOR_COMMANDS)
        if received is not None:
            with self._lock:
                self._effector_commands[received.header.sender] = received

    def on_contact_command(self, sample: zenoh.Sample) -> None:
        self._enqueue(self._operator(sample, "cmd/contacts", Kind.CONTACT_COMMAND), self._contacts, "cmd/contacts")

    def on_base_wrench(self, sample: zenoh.Sample) -> None:
        self._enqueue(self._operator(sample, "cmd/base_wrench", Kind.WRENCH), self._base_wrenches, "cmd/base_wrench")

    def _enqueue(self, received: Received | None, queue: deque[Received], key: str) -> None:
        if received is None:
            return
        with self._lock:
            if len(queue) < self.queue:
                queue.append(received)
                return
        self.rejections.add(f"{key} from {received.header.sender}: queue full ({self.queue}), the loop is behind")

    def on_wrench(self, sample: zenoh.Sample) -> None:
        name = str(sample.key_expr).rsplit("/", 1)[-1]
        if name not in self.effectors:
            self.rejections.add(f"wrench for unknown effector {name[:64]!r}")
            return
        received = self._header(sample, f"wrench/{name}", Kind.WRENCH)
        if received is not None:
            with self._lock:
                self._wrenches[name] = received

    def on_joint_state(self, sample: zenoh.Sample) -> None:
        received = self._header(sample, "joints/state", Kind.JOINT_STATE)
        if received is not None:
            with self._lock:
                self._joint_state = received
            self.joint_state_arrived.set()

    def flush(self) -> None:
        """Word and count the commands refused on the flood path since the last flush."""
        if not self._refused:
            return
        refused, self._refused = self._refused, Counter()
        for (key, sender), count in refused.items():
            name = sender.decode(errors="replace") or "?"
            self.rejections.add(f"{key} from {name}: {self.lease.refusal(name)}", count)

    # --- the loop's side -------------------------------------------------------------------------

    def effector_commands(self) -> list[Received]:
        """The newest effector command of each holder kept since the last call."""
        with self._lock:
            received, self._effector_commands = self._effector_commands, {}
            return list(received.values())

    def contact_commands(self) -> list[Received]:
        with self._lock:
            received, self._contacts = list(self._contacts), deque()
            return received

    def base_wrenches(self) -> list[Received]:
        with self._lock:
            received, self._base_wrenches = list(self._base_wrenches), deque()
            return received

    def wrenches(self) -> dict[str, Received]:
        with self._lock:
            received, self._wrenches = self._wrenches, {}
            return received

    def joint_state(self) -> Received | None:
        with self._lock:
            received, self._joint_state = self._joint_state, None
            return received
