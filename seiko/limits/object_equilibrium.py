"""Equilibrium of an object carried by two grasps (bimanual, §9): its next wrenches balance it::

    Σ_i X_i (λ_i + dt·λ̇_i) = w_obj,    X_i = [[R_i, 0], [[p_i − c]× R_i, R_i]]

``λ_i`` is the wrench the object applies on hand ``i``, local to its grasp frame ``[f; τ]``;
``X_i`` moves it to world axes about the object's CoM ``c``; ``w_obj`` is the object's own load
(its weight, plus any external wrench) on the hands. ``X_i``'s dependence on q is not
linearized (as in the reference): the right-hand side's bias corrects it at every step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from seiko.contact import EffectorState
from seiko.equilibrium import skew
from seiko.limits.limit import Equality
from seiko.linearization import Linearization, Variables


def wrench_to_object(rotation: np.ndarray, position: np.ndarray, com: np.ndarray) -> np.ndarray:
    """``X``: a wrench local to a frame at ``(rotation, position)`` → world axes about ``com``."""
    X = np.zeros((6, 6))
    X[:3, :3] = rotation
    X[3:, 3:] = rotation
    X[3:, :3] = skew(position - com) @ rotation
    return X


class ObjectEquilibrium(Equality):
    name = "object_equilibrium"

    def __init__(
        self, hands: list[EffectorState], com: Callable[[], np.ndarray], load: Callable[[], np.ndarray]
    ) -> None:
        """``com()``: the object's CoM now (world); ``load()``: ``w_obj`` (world [f; τ] about it)."""
        self.hands, self.com, self.load = hands, com, load
        self.residual = 0.0  # ‖Σ X_i λ_i − w_obj‖∞ at the last state (N, Nm)
        self._X: list[np.ndarray] = []

    def rows(self, variables: Variables) -> int:
        return 6

    def matrix(self, lin: Linearization, out) -> None:
        com = self.com()
        self._X = [wrench_to_object(rotation, position, com) for position, rotation in map(lin.pose, self.hands)]
        for hand, X in zip(self.hands, self._X):
            out[:, lin.variables.of_contact(hand.name)] = lin.dt * X

    def rhs(self, lin: Linearization, out) -> None:
        out[:] = self.load() - sum(X @ hand.wrench for X, hand in zip(self._X, self.hands))
        self.residual = float(np.max(np.abs(out)))
