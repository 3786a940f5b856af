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
    # ``[A; G]`` as one C-contiguous buffer, ``A`` and ``G`` its views, where the builder keeps
    # them so (``seiko.qp_layout``): a solver that stacks the rows (DAQP) takes it as is.
    rows: np.ndarray | None = None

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
        if self.rows is not None:
            expected["rows"], actual["rows"] = (self.b.shape[0] + self.g_lower.shape[0], n), self.rows.shape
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


def diagonally_scaled(problem: QPProblem) -> tuple[QPProblem, np.ndarray]:
    """The problem in ``y`` with ``x = d ⊙ y``, ``d_i = 1 / sqrt(P_ii)``: its Hessian has a unit
    diagonal (Jacobi scaling; ``d_i = 1`` where ``P_ii = 0``).

    SEIKO's costs span eight decades — wrench regularization ~1e-5, the wrench of a contact being
    unloaded 1e4 — and the Hessian's condition number reaches 1e9, where DAQP cycles and PIQP
    stalls on problems that are perfectly feasible; scaled, it is ~1e2.
    """
    diagonal = np.diag(problem.P)
    d = np.ones_like(diagonal)
    positive = diagonal > 0.0
    d[positive] = 1.0 / np.sqrt(diagonal[positive])
    scaled = QPProblem(
        P=problem.P * np.outer(d, d),
        c=problem.c * d,
        A=problem.A * d,
        b=problem.b,
        G=problem.G * d,
        g_lower=problem.g_lower,
        g_upper=problem.g_upper,
        x_lower=problem.x_lower / d,
        x_upper=problem.x_upper / d,
    )
    return scaled, d


def unscaled(solution: QPSolution, d: np.ndarray) -> QPSolution:
    """A solution of ``diagonally_scaled(problem)`` as one of ``problem``: ``x = d ⊙ y``; the
    bound multipliers scale by ``1 / d`` (the rows' are unchanged)."""
    solution.x = solution.x * d
    if solution.duals_box.shape == d.shape:
        solution.duals_box = solution.duals_box / d
    return solution
