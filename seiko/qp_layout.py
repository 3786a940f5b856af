"""The one place the rows of a SEIKO QP are laid out: a composition of tasks and limits.

For one set of enabled contacts (one ``Variables``), a ``QPLayout`` gives every block its rows —
dense task rows in ``A`` (weights ``w``), equality rows, inequality rows — and assembles::

    minimize    ½ xᵀ P x + cᵀ x,   P = Aᵀ W A + Σ diag(w_d),   c = −Aᵀ W b − Σ w_d ∘ b_d
    subject to  A_eq x = b_eq,   lower <= G x <= upper,   x_lower <= x <= x_upper

in two parts: ``prepare`` — everything that depends on the state alone (the matrices, ``P``'s
dense part, the equalities), which a control loop computes right after publishing — and
``build`` — the targets, the diagonal terms and the bounds, on the command-to-reference path.
Buffers are allocated once per layout, those of the QP it builds included: a ``QPProblem`` is
valid until the layout's next ``build`` (a solver copies what it keeps). The blocks write their rows (and the diagonal tasks and
the bounds their values) into the layout's buffers; the stacking arithmetic — ``P``'s dense part,
then the diagonal terms, ``c``, the intersection of the bounds — is compiled
(``seiko/_qp_layout.cpp``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seiko._qp_layout import assemble_into, gram_into
from seiko.limits.limit import Bound, Equality, Inequality
from seiko.linearization import Linearization, Variables
from seiko.qp_problem import QPProblem, QPSolution
from seiko.tasks.task import DiagonalTask, Task


@dataclass(frozen=True)
class _Rows:
    """A block's rows: ``matrix`` and ``vector`` are views into the layout's buffers (the
    inequalities' ``vector`` is their lower bounds, ``upper`` their upper bounds)."""

    block: object
    matrix: np.ndarray
    vector: np.ndarray
    upper: np.ndarray | None = None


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
        n = variables.n
        sizes = [[block.rows(variables) for block in blocks] for blocks in (tasks, equalities, inequalities)]
        self.A, self.b = np.zeros((sum(sizes[0]), n)), np.zeros(sum(sizes[0]))
        self.w = np.concatenate([t.weights() for t in tasks]) if tasks else np.zeros(0)
        m_eq = sum(sizes[1])
        self.rows = np.zeros((m_eq + sum(sizes[2]), n))  # [A_eq; G], as solvers stack them
        self.A_eq, self.b_eq = self.rows[:m_eq], np.zeros(m_eq)
        self.G = self.rows[m_eq:]
        self.lower, self.upper = np.zeros(self.G.shape[0]), np.zeros(self.G.shape[0])
        self.P = np.zeros((n, n))  # the dense part Aᵀ W A
        self.tasks = self._place(tasks, sizes[0], self.A, self.b)
        self.equalities = self._place(equalities, sizes[1], self.A_eq, self.b_eq)
        self.inequalities = self._place(inequalities, sizes[2], self.G, self.lower, self.upper)
        # What depends on dt and the contact set alone (constant rows, weights and bounds) is
        # written at the first state of each dt; the rest at every state, or every build.
        self._state_inequalities = [e for e in self.inequalities if not e.block.constant_matrix]
        self._constant_inequalities = [e for e in self.inequalities if e.block.constant_matrix]
        self._constants_dt: float | None = None
        # Columns depend on the variables alone: found once per layout. Each diagonal task and
        # each bound gets a slice of a flat buffer, whose entries are its columns' values.
        self.diagonal, self._diagonal_columns = self._columns([(task, task.columns(variables)) for task in diagonal])
        self.bounds, self._box_columns = self._columns([(bound, bound.columns(variables)) for bound in bounds])
        self._diagonal_values = np.zeros((2, self._diagonal_columns.size))  # weights, targets
        self._box_values = np.zeros((2, self._box_columns.size))  # lower, upper
        self._no_box = (np.zeros(0, dtype=np.int64), np.zeros(0), np.zeros(0))
        self.names = [name for entry in self.inequalities for name in entry.block.names(variables)]
        # The bounds' values, as the last build (the constant ones: the last prepare) wrote them.
        self._box: list[tuple[Bound, slice, np.ndarray | None, np.ndarray | None]] = [
            (bound, columns, None, None) for bound, columns, _ in self.bounds
        ]
        self._constant_weights = [(task, entries) for task, _, entries in self.diagonal if task.constant_weights]
        self._varying_weights = [(task, entries) for task, _, entries in self.diagonal if not task.constant_weights]
        self._constant_bounds = [i for i, (bound, _, _) in enumerate(self.bounds) if bound.constant]
        self._varying_bounds = [i for i, (bound, _, _) in enumerate(self.bounds) if not bound.constant]
        self._P, self._c, self._x_lower, self._x_upper = np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n)
        self._no_rows = np.zeros((0, n))

    @staticmethod
    def _columns(blocks: list[tuple[object, slice]]) -> tuple[list[tuple[object, slice, slice]], np.ndarray]:
        """Each block with its columns and its entries' slice of the flat buffer; the columns of the entries."""
        placed, columns, start = [], [], 0
        for block, cols in blocks:
            size = cols.stop - cols.start
            placed.append((block, cols, slice(start, start + size)))
            columns.append(np.arange(cols.start, cols.stop))
            start += size
        return placed, np.concatenate(columns).astype(np.int64) if columns else np.zeros(0, dtype=np.int64)

    @staticmethod
    def _place(
        blocks: list, sizes: list[int], matrix: np.ndarray, vector: np.ndarray, upper: np.ndarray | None = None
    ) -> list[_Rows]:
        placed, row = [], 0
        for block, size in zip(blocks, sizes):
            rows = slice(row, row + size)
            placed.append(_Rows(block, matrix[rows], vector[rows], None if upper is None else upper[rows]))
            row += size
        return placed

    def prepare(self, lin: Linearization) -> None:
        """Matrices, the dense Hessian and the equalities at ``lin``'s state (and, at a new dt, what
        depends on dt and the contact set alone)."""
        for entry in self.tasks:
            entry.block.matrix(lin, entry.matrix)
        gram_into(self.A, self.w, self.P)
        for entry in self.equalities:
            entry.block.matrix(lin, entry.matrix)
            entry.block.rhs(lin, entry.vector)
        if self._constants_dt != lin.dt:
            for entry in self._constant_inequalities:
                entry.block.matrix(lin, entry.matrix)
            for task, entries in self._constant_weights:
                self._diagonal_values[0][entries] = task.weights(lin)
            self._write_bounds(lin, self._constant_bounds)
            self._constants_dt = lin.dt
        for entry in self._state_inequalities:
            entry.block.matrix(lin, entry.matrix)

    def _write_bounds(self, lin: Linearization, indices: list[int]) -> None:
        """The values of the bounds at ``indices`` into the flat buffers, kept for ``active``."""
        lower, upper = self._box_values
        for i in indices:
            bound, columns, entries = self.bounds[i]
            bound_lower, bound_upper = bound.bounds(lin)
            lower[entries], upper[entries] = bound_lower, bound_upper
            self._box[i] = (bound, columns, bound_lower, bound_upper)

    def build(self, lin: Linearization, inequalities: bool = True) -> QPProblem:
        """The QP at the current targets (``prepare`` done for this state)."""
        for entry in self.tasks:
            entry.block.target(lin, entry.vector)
        weights, targets = self._diagonal_values
        for task, entries in self._varying_weights:
            weights[entries] = task.weights(lin)
        for task, _, entries in self.diagonal:
            targets[entries] = task.target(lin)
        if inequalities:
            for entry in self.inequalities:
                entry.block.bounds(lin, entry.vector, entry.upper)
            self._write_bounds(lin, self._varying_bounds)
            box = (self._box_columns, *self._box_values)
        else:
            box = self._no_box
        P, c, x_lower, x_upper = self._P, self._c, self._x_lower, self._x_upper
        assemble_into(self.P, self.A, self.w, self.b, self._diagonal_columns, weights, targets, *box, P, c, x_lower, x_upper)
        if not inequalities:
            none = self._no_box[1]
            return QPProblem(P, c, self.A_eq, self.b_eq, self._no_rows, none, none, x_lower, x_upper, self.A_eq)
        return QPProblem(P, c, self.A_eq, self.b_eq, self.G, self.lower, self.upper, x_lower, x_upper, self.rows)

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
