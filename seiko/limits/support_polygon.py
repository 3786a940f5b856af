"""The centre of mass keeps a margin inside a support polygon (flat ground; ``seiko.support``).

With the polygon ``A c <= b`` and the margin ``m``, as a barrier like the joint limits — a step
covers at most ``k`` of the room left, so the CoM slows down into the margin instead of
stopping there in one tick::

    A J_c,xy v <= k · max(b − m − A c_xy, 0) / dt

(where the room is negative — a contact being released — it may not get worse).
"""

from __future__ import annotations

import math

from seiko.limits.limit import Inequality
from seiko.linearization import Linearization, Variables
from seiko.support import SupportPolygon


class SupportPolygonLimit(Inequality):
    def __init__(self, polygon: SupportPolygon, margin: float, gain: float, name: str = "support") -> None:
        self.polygon, self.margin, self.gain, self.name = polygon, margin, gain, name

    def rows(self, variables: Variables) -> int:
        return len(self.polygon.b)

    def matrix(self, lin: Linearization, out) -> None:
        out[:, : lin.variables.nv] = self.polygon.A.dot(lin.com_jacobian[:2])

    def bounds(self, lin: Linearization, lower, upper) -> None:
        rate = self.gain / lin.dt
        lower.fill(-math.inf)
        # max(room, 0.0) in this order: a NaN room stays NaN (the solver refuses it).
        upper[:] = [rate * max(room, 0.0) for room in self.polygon.rooms(lin.com, self.margin)]

    def names(self, variables: Variables) -> list[str]:
        return [f"{self.name}/edge_{i}" for i in range(len(self.polygon.b))]
