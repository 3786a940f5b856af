"""The operator lease, per effector: who may command which effector, each holder bound to a
token only it knows.

Several operators command one robot at once (one person per arm), each the effectors it holds.
A name is not an identity — anyone on the network can write any ``sender`` into a header — so a
holder is known by a random 64-bit token the robot hands out in its ``ControlReply`` and
requires in the header of every command and of the release. The rules:

- **acquire** names effectors (none named: all of them) and is all or nothing: granted when
  none of them is held by anybody else, and only to a sender whose liveliness token
  ``alive/operator/<sender>`` is live (so that the lease ends when that process does). A holder
  has one token for all it holds: acquiring more with it extends its set (same token), asking
  again for what it holds returns the same token (idempotent). Its name without the token is
  anybody, refused like anybody;
- **release**, with the token, of effectors the sender holds (none named: all it holds);
- the **supervisor** — an acquire with the robot's supervisor key (``supervisor_key``) — takes
  the effectors it names (none: all) whoever holds them: their holders lose them, preempted
  (the emergency freeze). Without a key configured there is no supervisor;
- a holder's liveliness token disappearing (process killed, network lost past the lease) ends
  its grant, and so does its silence: no command for ``idle_timeout`` s (operators stream
  commands at a steady rate, so only a client that took the lease and went quiet loses it).
  Either ends that holder's grant only: the others keep theirs.

Every change is recorded (``drain_changes``) with the effectors it concerns: the control loop
holds their targets where they are, so that an effector's new holder (or none) starts from
where it stands, never from its previous holder's target. Why a holder lost its grant is kept
(``refusal``), to tell it when it commands on.

Thread-safe: the control queryable, the liveliness subscriber, the inbox and the control loop
all use it. ``tokens`` is replaced, never mutated, so the inbox may read it without the lock.
"""

from __future__ import annotations

import hmac
import secrets
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass

LOST_KEPT = 64  # holders whose loss is remembered for ``refusal`` (a hostile client invents names)


@dataclass
class Grant:
    """One holder's lease: its token, its effectors, and when it was last heard (``clock``)."""

    holder: str
    token: int
    effectors: set[str]
    supervisor: bool
    last_heard: float

    @property
    def who(self) -> str:
        """The holder with its role, as the robot's events and reasons name it."""
        return f"{'supervisor' if self.supervisor else 'operator'} {self.holder}"


@dataclass(frozen=True)
class Decision:
    """The answer to a control request: ``effectors`` are what the requester holds after it."""

    granted: bool
    reason: str
    token: int = 0
    effectors: tuple[str, ...] = ()


@dataclass(frozen=True)
class Change:
    """A lease change: the effectors whose holder changed, and what happened, in words."""

    effectors: tuple[str, ...]
    text: str


class Lease:
    """The per-effector lease of one robot, whose effectors are ``effectors`` (in preset order).

    ``supervisor_key``: the secret a supervisor request must carry (None: no supervisor).
    ``clock``: the time ``idle_timeout`` is measured in (``perf_counter``, as the inbox's arrivals).
    """

    def __init__(
        self, effectors: Sequence[str], idle_timeout: float = 2.0, supervisor_key: str | None = None,
        clock: Callable[[], float] = time.perf_counter,
    ) -> None:
        self.effectors = tuple(effectors)
        self.idle_timeout = idle_timeout
        self.supervisor_key = supervisor_key
        self.clock = clock
        self.alive: set[str] = set()  # identities whose liveliness token is live
        self.tokens: frozenset[int] = frozenset()  # every holder's token, for the inbox's header check
        self._lock = threading.Lock()
        self._grants: dict[str, Grant] = {}  # by holder name
        self._holder: dict[str, Grant] = {}  # by effector
        self._lost: dict[str, str] = {}  # holder name -> why its last grant ended, oldest first
        self._changes: list[Change] = []

    # --- control requests --------------------------------------------------------------------

    def acquire(
        self, sender: str, token: int, effectors: Sequence[str] = (), supervisor: bool = False, key: str = ""
    ) -> Decision:
        """Grant ``effectors`` (empty: all) to ``sender`` presenting ``token`` (0 if it has none)."""
        with self._lock:
            wanted, unknown = self._resolve(effectors)
            if unknown:
                return Decision(False, f"unknown effector {unknown[:64]!r}", 0, self._held_by(sender, token))
            if supervisor:
                refused = self._supervisor_refusal(key)
                if refused:
                    return Decision(False, refused, 0, self._held_by(sender, token))
            own = self._grants.get(sender)
            mine = own is not None and own.token == token
            if not supervisor:
                taken = [e for e in wanted if e in self._holder and not (mine and self._holder[e] is own)]
                if taken:
                    return Decision(False, self._held_text(taken), 0, self._held_by(sender, token))
                if own is not None and not mine:
                    # Its name without its token: never extend that grant (nor hand out its token).
                    return Decision(False, f"{own.who} holds a lease: a request in its name needs its token", 0, ())
            if sender not in self.alive:
                return Decision(
                    False, f"no live liveliness token alive/operator/{sender}: declare it before acquiring", 0,
                    self._held_by(sender, token),
                )
            if supervisor:
                self._preempt(wanted, sender, token)
                own = self._grants.get(sender)
            if own is None:
                own = self._grants[sender] = Grant(sender, self._new_token(), set(), supervisor, self.clock())
                self._lost.pop(sender, None)
                self._retoken()
            own.supervisor = own.supervisor or supervisor
            own.last_heard = self.clock()
            new = [e for e in wanted if e not in own.effectors]
            if not new:
                return Decision(True, "granted (already held)", own.token, self._ordered(own.effectors))
            own.effectors.update(new)
            for name in new:
                self._holder[name] = own
            self._changes.append(Change(tuple(new), f"lease: {', '.join(new)} granted to {own.who}"))
            return Decision(True, "granted", own.token, self._ordered(own.effectors))

    def release(self, sender: str, token: int, effectors: Sequence[str] = ()) -> Decision:
        """Release ``effectors`` (empty: all ``sender`` holds); needs the holder's token."""
        with self._lock:
            own = self._grants.get(sender)
            if own is None or own.token != token:
                return Decision(False, f"{sender} holds no lease", 0, ())
            wanted, unknown = self._resolve(effectors) if effectors else (self._ordered(own.effectors), None)
            if unknown:
                return Decision(False, f"unknown effector {unknown[:64]!r}", 0, self._ordered(own.effectors))
            foreign = [e for e in wanted if e not in own.effectors]
            if foreign:
                return Decision(False, f"{sender} does not hold {', '.join(foreign)}", 0, self._ordered(own.effectors))
            self._take(own, wanted, f"lease: {own.who} released {', '.join(wanted)}")
            return Decision(True, "released", 0, self._ordered(own.effectors))

    # --- what ends a grant ---------------------------------------------------------------------

    def liveliness(self, identity: str, alive: bool) -> None:
        """``alive/operator/<identity>`` appeared or disappeared: the latter ends its grant."""
        with self._lock:
            if alive:
                self.alive.add(identity)
                return
            self.alive.discard(identity)
            grant = self._grants.get(identity)
            if grant is not None:
                self._end(grant, "liveliness token gone")

    def restart_idle_clocks(self, now: float) -> None:
        """Count every holder as heard at ``now`` (``clock`` time): the control loop starts, and a
        grant answered while the robot was still initializing must not expire for a silence that
        was the robot's (no loop yet to take commands), not its holder's."""
        with self._lock:
            for grant in self._grants.values():
                grant.last_heard = max(grant.last_heard, now)

    def expire_idle(self, now: float) -> None:
        """End the grants of holders silent for more than ``idle_timeout`` (``clock`` time)."""
        with self._lock:
            for grant in [g for g in self._grants.values() if now - g.last_heard > self.idle_timeout]:
                self._end(grant, f"no command for {self.idle_timeout:.1f} s")

    # --- commands --------------------------------------------------------------------------------

    def admit(self, sender: str, token: int, when: float) -> str | None:
        """Why a command from ``sender`` with ``token`` is refused, or None if it holds a lease
        (then it was heard at ``when``: its grant does not expire)."""
        with self._lock:
            grant = self._grants.get(sender)
            if grant is None or grant.token != token:
                return self._refusal(sender)
            grant.last_heard = max(grant.last_heard, when)
            return None

    def effectors_of(self, sender: str, token: int) -> frozenset[str]:
        """What ``sender`` with ``token`` holds now (empty: nothing, or not its token)."""
        with self._lock:
            grant = self._grants.get(sender)
            return frozenset(grant.effectors) if grant is not None and grant.token == token else frozenset()

    def refusal(self, sender: str) -> str:
        """Why ``sender`` (with a token that is not its holder's) may command nothing."""
        with self._lock:
            return self._refusal(sender)

    def not_held(self, effector: str) -> str:
        """Why a command for ``effector`` from someone not holding it is refused."""
        with self._lock:
            grant = self._holder.get(effector)
            return f"{effector} is held by {grant.who}" if grant else f"nobody holds {effector}: acquire it first"

    # --- who holds what ------------------------------------------------------------------------

    def holders(self) -> dict[str, str]:
        """Effector -> its holder's name, for the effectors somebody holds (in preset order)."""
        with self._lock:
            return {name: self._holder[name].holder for name in self.effectors if name in self._holder}

    def summary(self) -> str:
        """The holders' names, sorted, for display ("" for nobody)."""
        with self._lock:
            return self._summary()

    def drain_changes(self) -> list[Change]:
        with self._lock:
            changes, self._changes = self._changes, []
            return changes

    # --- under the lock ------------------------------------------------------------------------

    def _resolve(self, effectors: Sequence[str]) -> tuple[tuple[str, ...], str | None]:
        """The named effectors in preset order (none named: all), and the first unknown name."""
        if not effectors:
            return tuple(self.effectors), None
        unknown = next((name for name in effectors if name not in self.effectors), None)
        return tuple(name for name in self.effectors if name in effectors), unknown

    def _ordered(self, names: Iterable[str]) -> tuple[str, ...]:
        names = set(names)
        return tuple(name for name in self.effectors if name in names)

    def _held_by(self, sender: str, token: int) -> tuple[str, ...]:
        grant = self._grants.get(sender)
        return self._ordered(grant.effectors) if grant is not None and grant.token == token else ()

    def _held_text(self, effectors: Sequence[str]) -> str:
        by: dict[str, list[str]] = {}
        for name in effectors:
            by.setdefault(self._holder[name].who, []).append(name)
        return "; ".join(f"{', '.join(names)} held by {who}" for who, names in by.items())

    def _supervisor_refusal(self, key: str) -> str | None:
        if self.supervisor_key is None:
            return "no supervisor on this robot: it was started without a supervisor key (seiko robot --supervisor-key)"
        # Constant time: the comparison must not tell a guesser how much of the key it has right.
        if not hmac.compare_digest(key.encode(), self.supervisor_key.encode()):
            return "wrong supervisor key"
        return None

    def _preempt(self, effectors: Sequence[str], sender: str, token: int) -> None:
        """The supervisor ``sender`` takes ``effectors``: every other holder of one loses it (a
        grant under the supervisor's own name but another token is another holder: all of it)."""
        own = self._grants.get(sender)
        if own is not None and own.token != token:
            self._end(own, f"preempted by supervisor {sender}")
        others = {self._holder[e].holder: self._holder[e] for e in effectors if e in self._holder}
        for grant in others.values():
            if grant.holder == sender:
                continue
            lost = [e for e in effectors if self._holder.get(e) is grant]
            self._take(grant, lost, f"lease: {grant.who} lost {', '.join(lost)} (preempted by supervisor {sender})")
            if grant.holder not in self._grants:
                self._remember(grant.holder, f"preempted by supervisor {sender}")

    def _end(self, grant: Grant, why: str) -> None:
        """The whole grant ends (its holder is gone or silent, or its name was preempted)."""
        lost = self._ordered(grant.effectors)
        self._take(grant, lost, f"lease: {grant.who} lost {', '.join(lost)} ({why})")
        self._remember(grant.holder, why)

    def _take(self, grant: Grant, effectors: Sequence[str], text: str) -> None:
        """Take ``effectors`` from ``grant``, recording the change ``text``; a grant left with
        no effector ends (its token is void)."""
        for name in effectors:
            grant.effectors.discard(name)
            del self._holder[name]
        self._changes.append(Change(tuple(effectors), text))
        if not grant.effectors:
            del self._grants[grant.holder]
            self._retoken()

    def _remember(self, holder: str, why: str) -> None:
        self._lost.pop(holder, None)
        self._lost[holder] = why
        while len(self._lost) > LOST_KEPT:
            del self._lost[next(iter(self._lost))]

    def _refusal(self, sender: str) -> str:
        if sender in self._grants:
            return "wrong lease token"
        holders = self._summary() or "nobody holds it"
        lost = self._lost.get(sender)
        return f"not the lease holder ({holders}); {sender} lost its lease: {lost}" if lost else f"not the lease holder ({holders})"

    def _summary(self) -> str:
        return ", ".join(sorted(self._grants))

    def _new_token(self) -> int:
        token = secrets.randbits(63) | 1  # never 0: the header's "no lease"
        while token in self.tokens:
            token = secrets.randbits(63) | 1
        return token

    def _retoken(self) -> None:
        self.tokens = frozenset(grant.token for grant in self._grants.values())
