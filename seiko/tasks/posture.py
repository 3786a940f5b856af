"""Posture (§3.2 term 3): joints toward the reference posture, per joint clamped::

    v_j → clampEach(q_ref − q_j, c) / dt     weight ``posture`` on every joint

A diagonal term: it only adds to the Hessian's diagonal.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from seiko.linearization import Linearization, Variables
from seiko.tasks.task import DiagonalTask, constant


class PostureTask(DiagonalTask):
    constant_weights = True
    name = "posture"

    def __init__(self, weight: float, clamp: float, reference: Callable[[], np.ndarray], nq_base: int) -> None:
        """``reference()``: the joint posture (nj) at this step (the owner may change it)."""
        self.weight, self.clamp, self.reference, self.nq_base = weight, clamp, reference, nq_base

    def columns(self, variables: Variables) -> slice:
        return variables.joints

    def weights(self, lin: Linearization) -> np.ndarray:
        return constant(lin.variables.nv - lin.variables.nb, self.weight)

    def target(self, lin: Linearization) -> np.ndarray:
        error = self.reference() - lin.q[self.nq_base :]
        # minimum/maximum in place: np.clip's Python wrapper costs more than the clipping here.
        np.minimum(np.maximum(error, -self.clamp, out=error), self.clamp, out=error)
        return np.divide(error, lin.dt, out=error)
