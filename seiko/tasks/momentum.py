"""Centroidal momentum regularization (§3.2 term 1): ``A_G v → 0``.

``A_G`` is the centroidal momentum matrix (6 × nv, rows [linear; angular] in Pinocchio's
convention, the reference's [angular; linear] reordered). With a tiny weight it only keeps the
floating base well-posed when few contacts hold it.
"""

from __future__ import annotations

import numpy as np

from seiko.linearization import Linearization, Variables
from seiko.tasks.task import Task


class MomentumTask(Task):
    name = "momentum"

    def __init__(self, linear: float, angular: float) -> None:
        self._weights = np.array([linear] * 3 + [angular] * 3)

    def rows(self, variables: Variables) -> int:
        return 6

    def weights(self) -> np.ndarray:
        return self._weights

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        out[:, : lin.variables.nv] = lin.momentum_map

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        out[:] = 0.0
