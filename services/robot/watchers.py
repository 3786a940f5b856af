"""What the robot service tells its log: changes, not ticks.

At 500 Hz a line per tick drowns what matters. Each watcher takes what the loop sees every tick
and returns a line only when something changed: a contact's phase, the adapter's joint states
stopping or coming back, a burst of overruns. Overruns can recur every few ticks on a busy
machine, so their lines are rate-limited. Watchers only return text (the service logs it, at
the level it chooses), so they are tested without a loop, a clock or a network: times are
passed in, in seconds of one monotonic clock.
"""

from __future__ import annotations

from collections.abc import Mapping

from seiko.contact import ContactPhase

_D, _EG, _E, _DG = ContactPhase.DISABLED, ContactPhase.ENABLING, ContactPhase.ENABLED, ContactPhase.DISABLING
# The contact-switching state machine's transitions (seiko.contact_switching), in words.
TRANSITIONS: dict[tuple[ContactPhase, ContactPhase], str] = {
    (_D, _EG): "contact enabling",
    (_EG, _E): "contact enabled",
    (_E, _DG): "contact releasing",
    (_EG, _DG): "contact releasing",  # a release asked for while the contact was still loading
    (_DG, _D): "contact released",
    (_DG, _EG): "release timed out: contact kept",
}


class ContactPhases:
    """Contact phase changes, one line each: ``left_hand: contact enabled``."""

    def __init__(self) -> None:
        self._phases: dict[str, ContactPhase] = {}

    def update(self, phases: Mapping[str, ContactPhase]) -> list[str]:
        """Lines for the effectors whose phase differs from the last update's (none for the
        first phase seen of an effector: that is where it starts, not a change)."""
        lines = []
        for name, phase in phases.items():
            before = self._phases.get(name)
            self._phases[name] = phase
            if before is not None and phase is not before:
                lines.append(f"{name}: {TRANSITIONS.get((before, phase), f'contact {before.value} -> {phase.value}')}")
        return lines


class JointStateWatch:
    """The adapter's joint states: reported lost after ``timeout`` s without one, and back."""

    def __init__(self, timeout: float) -> None:
        self.timeout = timeout
        self._last: float | None = None  # arrival of the newest valid joint state
        self._sender = ""
        self._lost = False

    def arrived(self, now: float, sender: str) -> str | None:
        """A valid joint state from ``sender`` arrived at ``now``: a line for the first one, and
        for the first one after a loss."""
        line = None
        if self._last is None:
            line = f"joint states from {sender} arriving"
        elif self._lost:
            line = f"joint states from {sender} back after {now - self._last:.1f} s"
        self._last, self._sender, self._lost = now, sender, False
        return line

    def check(self, now: float) -> str | None:
        """A line, once, when the joint states stopped ``timeout`` s ago (not before the first)."""
        if self._last is None or self._lost or now - self._last <= self.timeout:
            return None
        self._lost = True
        return (f"no joint state from {self._sender} for {self.timeout * 1e3:.0f} ms: is the adapter running? "
                f"(SEIKO goes on from its own state)")


class OverrunBursts:
    """Late ticks of the control loop, one line per burst: how many, over how long, the worst
    period.

    A burst ends once the loop has kept time for ``quiet`` s. Lines are at least ``interval``
    s apart: bursts closer together than that are counted into one line, and overruns that never
    stop (a machine too slow for the rate) make one line every ``interval`` s.
    """

    def __init__(self, period: float, quiet: float = 1.0, interval: float = 5.0) -> None:
        self.period, self.quiet, self.interval = period, quiet, interval
        self._seen = 0  # the loop's overrun count at the last update
        self._first: float | None = None  # the first overrun not yet reported
        self._latest = 0.0
        self._count = 0
        self._worst = 0.0
        self._reported = -float("inf")  # when the last line was made

    def update(self, now: float, overruns: int, period: float) -> str | None:
        """``overruns``: the loop's count so far; ``period``: the last tick's period (s)."""
        late, self._seen = overruns - self._seen, overruns
        if late > 0:
            if self._first is None:
                self._first, self._count, self._worst = now, 0, 0.0
            self._count += late
            self._worst = max(self._worst, period)
            self._latest = now
        if self._first is None or now - self._reported < self.interval:
            return None
        if now - self._latest < self.quiet and now - self._first < self.interval:
            return None  # still in the burst, and not long enough in it to say so
        nominal = f"(nominal {self.period * 1e3:.1f} ms)"
        if self._count == 1:
            line = f"overrun: 1 late tick, period {self._worst * 1e3:.1f} ms {nominal}"
        else:
            line = (f"overruns: {self._count} late ticks in {self._latest - self._first:.1f} s, "
                    f"worst period {self._worst * 1e3:.1f} ms {nominal}")
        self._first, self._reported = None, now
        return line
