"""Joint velocity regularization (§3.2 term 2): ``v_j → 0``, weight ``velocity`` per joint.

With the Talos value (1000 against the posture's 10) it is what makes motions smooth.
"""

from __future__ import annotations

import numpy as np

from seiko.linearization import Linearization, Variables
from seiko.tasks.task import DiagonalTask


class JointVelocityTask(DiagonalTask):
    name = "joint_velocity"

    def __init__(self, weight: float) -> None:
        self.weight = weight
        self._weights = self._target = np.zeros(0)

    def columns(self, variables: Variables) -> slice:
        return variables.joints

    def weights(self, lin: Linearization) -> np.ndarray:
        nj = lin.variables.nv - lin.variables.nb
        if self._weights.shape[0] != nj:
            self._weights, self._target = np.full(nj, self.weight), np.zeros(nj)
            self._weights.flags.writeable = self._target.flags.writeable = False
        return self._weights

    def target(self, lin: Linearization) -> np.ndarray:
        self.weights(lin)
        return self._target
