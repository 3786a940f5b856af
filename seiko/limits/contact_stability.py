"""Contact stability of the next wrench (§4): ``lower <= M_c (λ_c + dt λ̇_c) <= upper``.

``M_c`` is the contact's cone (``seiko.contact``): for a plane the inscribed friction pyramid,
the centre of pressure in its rectangle and the yaw-torque bounds (17 rows); for a point the
pyramid (5 rows). The first row is the normal force, kept in ``[f_min, f_max]`` — bounds that
the contact-switching state machine moves (the floor ratchets up while a contact loads).
"""

from __future__ import annotations

import math


from seiko.contact import EffectorState
from seiko.limits.limit import Inequality
from seiko.linearization import Linearization, Variables


class ContactStability(Inequality):
    constant_matrix = True  # dt·M, M the contact's own
    def __init__(self, contact: EffectorState) -> None:
        self.contact = contact
        self.name = contact.name
        self._negated = -contact.stability_matrix

    def rows(self, variables: Variables) -> int:
        return self.contact.stability_matrix.shape[0]

    def matrix(self, lin: Linearization, out) -> None:
        out[:, lin.variables.of_contact(self.contact.name)] = lin.dt * self.contact.stability_matrix

    def bounds(self, lin: Linearization, lower, upper) -> None:
        contact = self.contact
        # lower = −M λ in place (ndarray.dot: a third of np.matmul's call cost at this size),
        # then its first (normal force) row moved into [f_min, f_max].
        self._negated.dot(contact.wrench, out=lower)
        upper.fill(math.inf)
        normal = lower[0]
        upper[0] = contact.normal_force_max + normal
        lower[0] = normal + contact.normal_force_min

    def names(self, variables: Variables) -> list[str]:
        return [f"{self.contact.name}/{row}" for row in self.contact.row_names]
