"""The orientation of an enabled point contact toward its target (§3.2 term 5)::

    J^W_ang v = clampNorm(log3(R_t Rᵀ), c_R) / dt

A point contact holds its position (``seiko.limits.ContactHold``) but not its orientation: the
effector may turn about the contact point, and this term keeps it near the target.
"""

from __future__ import annotations

import numpy as np

from seiko.contact import EffectorState
from seiko.linearization import Linearization, Variables
from seiko.pose_error import rotation_error_into
from seiko.tasks.task import Task


class PointOrientationTask(Task):
    def __init__(self, effector: EffectorState) -> None:
        self.effector = effector
        self.name = f"orientation/{effector.name}"
        self._weights = np.full(3, effector.spec.weight_orientation)

    def rows(self, variables: Variables) -> int:
        return 3

    def weights(self) -> np.ndarray:
        return self._weights

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        out[:, : lin.variables.nv] = lin.jacobians[self.effector.name][3:]

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        effector = self.effector
        rotation = lin.pose(effector)[1]
        rotation_error_into(effector.target_rotation, rotation, effector.spec.clamp_orientation, 1.0 / lin.dt, out)
