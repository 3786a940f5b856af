"""Rejected input, counted per reason: none lost, memory bounded whatever a client sends.

Every refusal of the robot service (a malformed payload, a stale command, a stranger's command)
is counted under its reason. A hostile client can make reasons up by the thousand (its name is in
them), so at most ``max_reasons`` distinct ones are kept per period; the rest are counted under
``OTHER`` — nothing is dropped from the counts, only the wording of the rarest reasons.
"""

from __future__ import annotations

import threading
from collections import Counter

OTHER = "other rejections (more distinct reasons than the status carries)"


class Rejections:
    def __init__(self, max_reasons: int = 64) -> None:
        self.max_reasons = max_reasons
        self._lock = threading.Lock()
        self._period: Counter[str] = Counter()  # since the last drain (the status)
        self.total: Counter[str] = Counter()  # over the run (the summary), bounded the same way

    def add(self, reason: str, count: int = 1) -> None:
        with self._lock:
            self._count(self._period, reason, count)
            self._count(self.total, reason, count)

    def _count(self, counter: Counter[str], reason: str, count: int) -> None:
        if reason in counter or len(counter) < self.max_reasons - 1:
            counter[reason] += count
        else:
            counter[OTHER] += count

    def drain(self) -> list[tuple[str, int]]:
        """The counts since the last drain, most frequent first."""
        with self._lock:
            period, self._period = self._period, Counter()
        return period.most_common()

    def totals(self) -> dict[str, int]:
        with self._lock:
            return dict(self.total)
