"""Joint torque minimization (§3.2 term 6): the predicted torques ``τ⁺ = r0_j + dt·E_j x → 0``::

    E_j x = −r0_j / dt

``E_j`` are the joint rows of the equilibrium's linearization: torques are not decision
variables, they are an affine function of the velocities and the wrench rates. Per-joint weights
(the preset's ``torque`` and ``torque_per_joint``: Talos weighs its arms 250× its legs).
"""

from __future__ import annotations

import numpy as np

from seiko.linearization import Linearization, Variables
from seiko.tasks.task import Task


class JointTorqueTask(Task):
    name = "torque"

    def __init__(self, weights: np.ndarray) -> None:
        self._weights = np.asarray(weights, dtype=float)

    def rows(self, variables: Variables) -> int:
        return variables.nv - variables.nb

    def weights(self) -> np.ndarray:
        return self._weights

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        out[:] = lin.E_joint

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        np.multiply(lin.r0_joint, -1.0 / lin.dt, out=out)
