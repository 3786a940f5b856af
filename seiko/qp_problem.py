"""The quadratic program every SEIKO step solves, in solver-neutral form.

    minimize    ½ xᵀ P x + cᵀ x
    subject to  A x = b                   (equalities)
                g_lower <= G x <= g_upper (two-sided inequalities; ±inf for one-sided)
                x_lower <= x <= x_upper   (box bounds; ±inf where unbounded)
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import Enum

import numpy as np


@dataclass
class QPProblem:
    P: np.ndarray
    c: np.ndarray
    A: np.ndarray
    b: np.ndarray
    G: np.ndarray
    g_lower: np.ndarray
    g_upper: np.ndarray
    x_lower: np.ndarray
    x_upper: np.ndarray

    @property
    def n(self) -> int:
        return self.c.shape[0]

    def check_shapes(self) -> None:
        """Raise ``ValueError`` on inconsistent dimensions (some solvers only print them)."""
        n = self.n
        expected = {
            "P": (n, n), "A": (self.b.shape[0], n), "G": (self.g_lower.shape[0], n),
            "g_upper": self.g_lower.shape, "x_lower": (n,), "x_upper": (n,),
        }
        actual = {
            "P": self.P.shape, "A": self.A.shape, "G": self.G.shape,
            "g_upper": self.g_upper.shape, "x_lower": self.x_lower.shape, "x_upper": self.x_upper.shape,
        }
        for key, shape in expected.items():
            if actual[key] != shape:
                raise ValueError(f"QP {key} has shape {actual[key]}, expected {shape}")


class QPStatus(str, Enum):
    SOLVED = "solved"
    INFEASIBLE = "infeasible"
    MAX_ITER = "max_iterations"
    NUMERICS = "numerical_error"
    INVALID = "invalid_problem"


@dataclass
class QPSolution:
    """A solver's answer. Multipliers are signed: < 0 at an active lower bound, > 0 at an upper.

    ``x`` is only meaningful when ``status`` is ``SOLVED``.
    """

    status: QPStatus
    x: np.ndarray
    iterations: int = 0
    duals_eq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    duals_ineq: np.ndarray = field(default_factory=lambda: np.zeros(0))
    duals_box: np.ndarray = field(default_factory=lambda: np.zeros(0))
    message: str = ""

    @property
    def ok(self) -> bool:
        return self.status is QPStatus.SOLVED
