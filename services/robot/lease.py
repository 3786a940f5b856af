"""The operator lease: who may command the robot, bound to a token only its holder knows.

A name is not an identity — anyone on the network can write any ``sender`` into a header — so
the lease is a random 64-bit token the robot hands out in its ``ControlReply`` and requires in
the header of every command and of the release:

- **acquire** is granted when nobody holds the lease, and only to a sender whose liveliness
  token ``alive/operator/<sender>`` is live (so that the lease ends when that process does); the
  holder asking again with its token gets the same token back (idempotent); anyone else is told
  who commands the robot;
- **release** needs the holder's token;
- the holder's liveliness token disappearing (process killed, network lost past the lease)
  releases the lease;
- so does the holder's silence: no command for ``idle_timeout`` s (operators stream commands
  at a steady rate, so only a client that took the lease and went quiet loses it). Without
  authenticated sessions anyone can write a live operator's name into a request; this bounds
  what such a ghost can do to a lease it then does not use.

Thread-safe: the control queryable, the liveliness subscriber and the control loop all use it.
"""

from __future__ import annotations

import secrets
import threading
import time


class Lease:
    def __init__(self, idle_timeout: float = 2.0) -> None:
        self._lock = threading.Lock()
        self.holder: str | None = None
        self.token = 0
        self.alive: set[str] = set()
        self.changes: list[str] = []
        self.idle_timeout = idle_timeout
        self.last_heard = 0.0  # perf_counter of the holder's last command (or of the grant)

    def acquire(self, sender: str, token: int) -> tuple[bool, str, int]:
        """``(granted, reason, token)`` for ``sender`` presenting ``token`` (0 if it has none)."""
        with self._lock:
            if self.holder is not None:
                if self.holder == sender and token == self.token:
                    return True, "granted (already held)", self.token
                return False, f"the robot is commanded by {self.holder}", 0
            if sender not in self.alive:
                return False, f"no live liveliness token alive/operator/{sender}: declare it before acquiring", 0
            self.holder, self.token = sender, secrets.randbits(63) | 1
            self.last_heard = time.perf_counter()
            self.changes.append(f"lease granted to {sender}")
            return True, "granted", self.token

    def release(self, sender: str, token: int) -> tuple[bool, str]:
        with self._lock:
            if self.holder is None or self.holder != sender or token != self.token:
                return False, f"{sender} does not hold the lease"
            self.changes.append(f"lease released by {sender}")
            self.holder, self.token = None, 0
            return True, "released"

    def liveliness(self, identity: str, alive: bool) -> None:
        with self._lock:
            if alive:
                self.alive.add(identity)
                return
            self.alive.discard(identity)
            if self.holder == identity:
                self.holder, self.token = None, 0
                self.changes.append(f"operator {identity} lost: lease released, targets frozen")

    def check(self, sender: str, token: int) -> str | None:
        """Why a command from ``sender`` with ``token`` is refused, or None if it holds the lease."""
        with self._lock:
            if self.holder is None:
                return "not the lease holder (nobody holds it)"
            if sender != self.holder:
                return f"not the lease holder ({self.holder})"
            if token != self.token:
                return "wrong lease token"
            return None

    def heard(self, when: float) -> None:
        """The holder sent a command at ``when`` (perf_counter)."""
        self.last_heard = max(self.last_heard, when)

    def expire_idle(self, now: float) -> str | None:
        """Release the lease of a holder silent for ``idle_timeout``; returns who lost it."""
        with self._lock:
            if self.holder is None or now - self.last_heard <= self.idle_timeout:
                return None
            holder, self.holder, self.token = self.holder, None, 0
            self.changes.append(f"lease of {holder} expired: no command for {self.idle_timeout:.1f} s")
            return holder

    def current(self) -> str | None:
        with self._lock:
            return self.holder

    def drain_changes(self) -> list[str]:
        with self._lock:
            changes, self.changes = self.changes, []
            return changes
