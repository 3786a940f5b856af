"""Joint velocity regularization (§3.2 term 2): ``v_j → 0``, weight ``velocity`` per joint.

With the Talos value (1000 against the posture's 10) it is what makes motions smooth.
"""

from __future__ import annotations

import numpy as np

from seiko.linearization import Linearization, Variables
from seiko.tasks.task import DiagonalTask, constant


class JointVelocityTask(DiagonalTask):
    constant_weights = True
    name = "joint_velocity"

    def __init__(self, weight: float) -> None:
        self.weight = weight

    def columns(self, variables: Variables) -> slice:
        return variables.joints

    def weights(self, lin: Linearization) -> np.ndarray:
        return constant(lin.variables.nv - lin.variables.nb, self.weight)

    def target(self, lin: Linearization) -> np.ndarray:
        return constant(lin.variables.nv - lin.variables.nb, 0.0)
