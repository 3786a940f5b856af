"""Wrench-rate limits of a contact (§3.4): ``|λ̇_c,i| <= rate_i`` per component (N/s, Nm/s).

They set how fast a contact loads and unloads: 60 N/s on a Talos foot, so a switch takes
seconds and the load moves smoothly between contacts.
"""

from __future__ import annotations

from seiko.contact import EffectorState
from seiko.limits.limit import Bound
from seiko.linearization import Linearization, Variables


class WrenchRateLimit(Bound):
    constant = True  # the contact's rate limits
    def __init__(self, contact: EffectorState) -> None:
        self.contact = contact
        self.name = f"rate/{contact.name}"
        self._upper = contact.rate_limits()
        self._lower = -self._upper

    def columns(self, variables: Variables) -> slice:
        return variables.of_contact(self.contact.name)

    def bounds(self, lin: Linearization):
        return self._lower, self._upper

    def active_name(self, lin: Linearization, index: int, upper: bool) -> str:
        return self.name
