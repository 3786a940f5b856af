"""An enabled contact stays where it was made (§3.3, 1–2)::

    plane:  J^W v = [ p_t − p ; log3(R_t Rᵀ) ] / dt      (6 rows)
    point:  J^W_lin v = (p_t − p) / dt                   (3 rows; it may turn about the point)

The right-hand side is a first-order drift correction: any numerical slip is undone at the
next step. No clamp.
"""

from __future__ import annotations

import math

from seiko.contact import EffectorState
from seiko.limits.limit import Equality
from seiko.linearization import Linearization, Variables
from seiko.pose_error import position_error_into, rotation_error_into


class ContactHold(Equality):
    def __init__(self, contact: EffectorState) -> None:
        self.contact = contact
        self.name = f"hold/{contact.name}"

    def rows(self, variables: Variables) -> int:
        return 6 if self.contact.is_plane else 3

    def matrix(self, lin: Linearization, out) -> None:
        J = lin.jacobians[self.contact.name]
        out[:, : lin.variables.nv] = J if self.contact.is_plane else J[:3]

    def rhs(self, lin: Linearization, out) -> None:
        contact, inv_dt = self.contact, 1.0 / lin.dt
        position, rotation = lin.pose(contact)
        position_error_into(contact.target_position, position, math.inf, inv_dt, out[:3])
        if contact.is_plane:
            rotation_error_into(contact.target_rotation, rotation, math.inf, inv_dt, out[3:])
