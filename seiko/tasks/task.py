"""The two shapes of a SEIKO objective term.

A **Task** is ``rows`` weighted least-squares rows over the decision variables::

    ½ Σ_i w_i (a_iᵀ x − b_i)²,   A = [a_iᵀ] (rows × n),  b (rows),  w (rows)

``matrix`` writes ``A`` (it depends on the state: Jacobians), ``target`` writes ``b`` (it also
depends on the targets): a control loop computes the first after publishing a reference and the
second on the command-to-reference path. ``weights`` are constant while the contact set is.

A **DiagonalTask** acts on one slice of ``x`` directly, ``½ Σ_i w_i (x_i − b_i)²``: cheaper
(it only adds to the Hessian's diagonal), and its weights may change at every step (unless it
says ``constant_weights``: the layout then reads them once per contact set).

Both read the step's ``Linearization`` (``seiko.linearization``). To add a task of your own,
subclass ``Task`` and pass it to ``SeikoQP.add_task``; it is then part of every QP.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from seiko.linearization import Linearization, Variables


class Task:
    name = "task"

    def rows(self, variables: Variables) -> int:
        raise NotImplementedError

    def weights(self) -> np.ndarray:
        raise NotImplementedError

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        """Write ``A`` into ``out`` (rows × n, zero on entry)."""
        raise NotImplementedError

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        """Write ``b`` into ``out`` (rows)."""
        raise NotImplementedError


class DiagonalTask:
    name = "diagonal task"
    constant_weights = False

    def columns(self, variables: Variables) -> slice:
        raise NotImplementedError

    def weights(self, lin: Linearization) -> np.ndarray:
        raise NotImplementedError

    def target(self, lin: Linearization) -> np.ndarray:
        raise NotImplementedError


@lru_cache(maxsize=64)
def constant(size: int, value: float) -> np.ndarray:
    """A read-only vector of ``size`` times ``value``, made once: the diagonal tasks' constant
    weights and targets, read at every step."""
    vector = np.full(size, value)
    vector.flags.writeable = False
    return vector
