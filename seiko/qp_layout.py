"""The one place the rows of a SEIKO QP are laid out: a composition of tasks and limits.

For one set of enabled contacts (one ``Variables``), a ``QPLayout`` gives every block its rows —
dense task rows in ``A`` (weights ``w``), equality rows, inequality rows — and assembles::

    minimize    ½ xᵀ P x + cᵀ x,   P = Aᵀ W A + Σ diag(w_d),   c = −Aᵀ W b − Σ w_d ∘ b_d
    subject to  A_eq x = b_eq,   lower <= G x <= upper,   x_lower <= x <= x_upper

in two parts: ``prepare`` — everything that depends on the state alone (the matrices, ``P``'s
dense part, the equalities), which a control loop computes right after publishing — and
``build`` — the targets, the diagonal terms and the bounds, on the command-to-reference path.
Buffers are allocated once per layout.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seiko.limits.limit import Bound, Equality, Inequality
from seiko.linearization import Linearization, Variables
from seiko.qp_problem import QPProblem, QPSolution
from seiko.tasks.task import DiagonalTask, Task


@dataclass(frozen=True)
class _Rows:
    block: object
    rows: slice


class QPLayout:
    def __init__(
        self,
        variables: Variables,
        tasks: list[Task],
        diagonal: list[DiagonalTask],
        equalities: list[Equality],
        inequalities: list[Inequality],
        bounds: list[Bound],
    ) -> None:
        self.variables = variables
        self.diagonal, self.bounds = diagonal, bounds
        self.tasks = self._place(tasks)
        self.equalities = self._place(equalities)
        self.inequalities = self._place(inequalities)
        n = variables.n
        self.A = np.zeros((self._end(self.tasks), n))
        self.w = np.concatenate([t.weights() for t in tasks]) if tasks else np.zeros(0)
        self.b = np.zeros(self.A.shape[0])
        self.A_eq = np.zeros((self._end(self.equalities), n))
        self.b_eq = np.zeros(self.A_eq.shape[0])
        self.G = np.zeros((self._end(self.inequalities), n))
        self.lower = np.zeros(self.G.shape[0])
        self.upper = np.zeros(self.G.shape[0])
        self.Aw = np.zeros((n, self.A.shape[0]))
        self.P = np.zeros((n, n))
        self.names = [name for entry in self.inequalities for name in entry.block.names(variables)]
        self._box: list[tuple[Bound, slice, np.ndarray, np.ndarray]] = []  # the last build's bounds

    def _place(self, blocks: list) -> list[_Rows]:
        placed, row = [], 0
        for block in blocks:
            size = block.rows(self.variables)
            placed.append(_Rows(block, slice(row, row + size)))
            row += size
        return placed

    @staticmethod
    def _end(placed: list[_Rows]) -> int:
        return placed[-1].rows.stop if placed else 0

    def prepare(self, lin: Linearization) -> None:
        """Matrices, the dense Hessian and the equalities at ``lin``'s state."""
        for entry in self.tasks:
            entry.block.matrix(lin, self.A[entry.rows])
        np.multiply(self.A.T, self.w, out=self.Aw)
        np.matmul(self.Aw, self.A, out=self.P)
        for entry in self.equalities:
            entry.block.matrix(lin, self.A_eq[entry.rows])
            entry.block.rhs(lin, self.b_eq[entry.rows])
        for entry in self.inequalities:
            entry.block.matrix(lin, self.G[entry.rows])

    def build(self, lin: Linearization, inequalities: bool = True) -> QPProblem:
        """The QP at the current targets (``prepare`` done for this state)."""
        for entry in self.tasks:
            entry.block.target(lin, self.b[entry.rows])
        c = -(self.Aw @ self.b)
        P = self.P.copy()
        n = self.variables.n
        diagonal = P.reshape(-1)[:: n + 1]
        for task in self.diagonal:
            columns, weights = task.columns(self.variables), task.weights(lin)
            diagonal[columns] += weights
            c[columns] -= weights * task.target(lin)
        x_lower, x_upper = np.full(n, -np.inf), np.full(n, np.inf)
        self._box = []
        if not inequalities:
            return QPProblem(P, c, self.A_eq, self.b_eq, np.zeros((0, n)), np.zeros(0), np.zeros(0), x_lower, x_upper)
        for entry in self.inequalities:
            entry.block.bounds(lin, self.lower[entry.rows], self.upper[entry.rows])
        for bound in self.bounds:
            columns = bound.columns(self.variables)
            lower, upper = bound.bounds(lin)
            np.maximum(x_lower[columns], lower, out=x_lower[columns])
            np.minimum(x_upper[columns], upper, out=x_upper[columns])
            self._box.append((bound, columns, lower, upper))
        return QPProblem(P, c, self.A_eq, self.b_eq, self.G, self.lower.copy(), self.upper.copy(), x_lower, x_upper)

    def active(self, lin: Linearization, solution: QPSolution, tolerance: float = 1e-9) -> list[str]:
        """Names of the rows and bounds the solution's multipliers show active."""
        names = [self.names[i] for i in np.nonzero(np.abs(solution.duals_ineq) > tolerance)[0]]
        box = solution.duals_box
        for i in np.nonzero(np.abs(box) > tolerance)[0]:
            upper = box[i] > 0
            # The bound that set the limit (the tightest of those on this variable) names it.
            candidates = [(bound, columns, lo, hi) for bound, columns, lo, hi in self._box if columns.start <= i < columns.stop]
            if not candidates:
                continue
            pick = (min if upper else max)(candidates, key=lambda c: c[3][i - c[1].start] if upper else c[2][i - c[1].start])
            name = pick[0].active_name(lin, i - pick[1].start, upper)
            if name not in names:
                names.append(name)
        return names
