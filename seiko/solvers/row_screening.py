"""Solve with only the constraints that can become active; check the others at the solution.

SEIKO's inequality rows (``lower <= G x <= upper``) and variable bounds are mostly far from
their limits: a joint at 30 % of its torque limit or of its velocity limit, a foot at a tenth of
its friction pyramid. A dense active-set solver still pays for every row on every step (DAQP
factors ``G R⁻¹``, ``m n²/2`` flops), so the constraints that cannot matter are left out::

    constraint i is kept  ⇔  active at the last solution,  or  s_i ≤ κ |g_i|
    s_i = min(g_i − lower_i, upper_i − g_i),   g = G x_prev  (for a bound, g_i = x_prev,i)

with ``x_prev`` the last solution: a constraint is kept when the last step moved it by more than
``1/κ`` of the room it has left. A kept one is dropped again only when its room exceeds ``2κ``
such moves (hysteresis: the kept set, hence the solver's warm start, changes rarely).

The result is the full QP's optimum, not an approximation: the solution of the reduced QP is
checked against *every* constraint, and when one is violated it is added and the QP solved
again. The reduced feasible set contains the full one, so a reduced optimum that satisfies every
constraint is the full optimum (and a reduced QP that is infeasible proves the full one is).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from seiko.qp_problem import QPProblem, QPSolution

FEASIBILITY_TOLERANCE = 1e-6  # a left-out constraint violated by more than this is added (DAQP's primal tolerance)


class RowScreening:
    """``inner`` on the constraints that can become active (see the module docstring)."""

    def __init__(self, inner, reach: float = 20.0, max_rounds: int = 3) -> None:
        self.inner = inner
        self.name = inner.name
        self.reach = reach
        self.max_rounds = max_rounds
        self.kept = 0  # constraints (rows and bounds) of the last solve, for benchmarks and tests
        self.rounds = 0
        self._keep: np.ndarray | None = None  # rows of G, then bounds of x
        self._x: np.ndarray | None = None
        self._active: np.ndarray | None = None

    def reset(self) -> None:
        self._keep = self._x = self._active = None
        self.inner.reset()

    def _screen(self, problem: QPProblem, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
        keep = self._keep
        if keep is None or keep.shape[0] != lower.shape[0] or self._x.shape[0] != problem.n:
            return np.ones(lower.shape[0], dtype=bool)
        g = np.concatenate((problem.G @ self._x, self._x))
        slack = np.minimum(g - lower, upper - g)
        moved = self.reach * np.abs(g)
        return (slack <= moved) | (keep & (slack <= 2.0 * moved)) | self._active

    def solve(self, problem: QPProblem) -> QPSolution:
        m, n = problem.g_lower.shape[0], problem.n
        lower = np.concatenate((problem.g_lower, problem.x_lower))
        upper = np.concatenate((problem.g_upper, problem.x_upper))
        keep = self._screen(problem, lower, upper)
        if self._keep is not None and (keep.shape != self._keep.shape or (keep != self._keep).any()):
            self.inner.reset()  # another constraint set: the warm start's row indices no longer apply
        for round_ in range(1, self.max_rounds + 2):
            if round_ > self.max_rounds:
                keep = np.ones_like(keep)  # the last round has every constraint
            rows = np.flatnonzero(keep[:m])
            dropped = ~keep[m:]
            reduced = dataclasses.replace(
                problem, G=problem.G[rows], g_lower=problem.g_lower[rows], g_upper=problem.g_upper[rows],
                x_lower=np.where(dropped, -np.inf, problem.x_lower), x_upper=np.where(dropped, np.inf, problem.x_upper),
            )
            solution = self.inner.solve(reduced)
            if not solution.ok:
                self.reset()
                return solution
            g = np.concatenate((problem.G @ solution.x, solution.x))
            violated = ~keep & ((g < lower - FEASIBILITY_TOLERANCE) | (g > upper + FEASIBILITY_TOLERANCE))
            if not violated.any():
                break
            keep = keep | violated
            self.inner.reset()
        duals = np.zeros(m)
        duals[rows] = solution.duals_ineq
        self._keep, self._x = keep, solution.x
        self._active = np.concatenate((duals, solution.duals_box)) != 0.0
        self.kept, self.rounds = int(keep.sum()), round_
        return dataclasses.replace(solution, duals_ineq=duals)
