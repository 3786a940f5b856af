"""The horizontal position of the centre of mass toward a point::

    J_c,xy v = clampNorm(c* − c_xy, s·dt) / dt

``J_c`` is the CoM Jacobian (the linear rows of the centroidal map over the mass); the clamp
makes it a speed ``s`` at most — a quasi-static model moving a body with inertia. While a contact
unloads, SEIKO pulls the CoM this way over the support that will remain (``seiko.support``);
``goal`` (a function of the step) says where.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from seiko.filters import clamp_norm
from seiko.linearization import Linearization, Variables
from seiko.tasks.task import Task


class CentreOfMassTask(Task):
    name = "centre_of_mass"

    def __init__(self, weight: float, speed: float, goal: Callable[[Linearization], np.ndarray]) -> None:
        self._weights = np.full(2, weight)
        self.speed, self.goal = speed, goal

    def rows(self, variables: Variables) -> int:
        return 2

    def weights(self) -> np.ndarray:
        return self._weights

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        out[:, : lin.variables.nv] = lin.com_jacobian[:2]

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        out[:] = clamp_norm(self.goal(lin) - lin.com[:2], self.speed * lin.dt) / lin.dt
