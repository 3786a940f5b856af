"""DAQP backend (dual active set), warm-started from the previous step's active set.

DAQP stacks its constraints as ``[simple bounds on x | equality rows | inequality rows]`` with
``blower <= · <= bupper``; equality rows carry sense 5. Infinite bounds are passed as ±1e30.
When the problem dimensions are unchanged, ``Model.update`` keeps the working set of the last
solve, so a re-solve usually needs only a few active-set iterations.

Most of a warm solve is ``update`` re-deriving DAQP's least-distance form (the Cholesky factor
of ``P`` and every constraint row mapped through it), not the iterations. DAQP's equality
reduction first eliminates the equality rows (the base equilibrium and the contact holds, 18 of
Talos' 46 variables with two plane feet): measured side by side, that takes the Talos solve from
~106 to ~80 µs, with the same solution within the solver's tolerance.

On a badly conditioned Hessian (condition ~1e9: weights from 2e-5 to 1e4) that reduction can
return "solved" with the equalities off by ~1e-7, where a well-posed step leaves them at ~1e-11:
a solution whose equality residual exceeds ``equality_tolerance`` (2-norm, so every row is within
it) counts as a numerical failure, and the next solver of the chain takes the problem.
"""

from __future__ import annotations

import math

import daqp
import numpy as np

from seiko.qp_problem import QPProblem, QPSolution, QPStatus

_INF = 1e30
_SENSE_INEQUALITY = 0
_SENSE_EQUALITY = 5


class DaqpSolver:
    name = "daqp"

    def __init__(self, iter_limit: int = 2000, equality_tolerance: float = 1e-8) -> None:
        self.iter_limit = iter_limit
        self.equality_tolerance = equality_tolerance
        self._model: daqp.Model | None = None
        self._dims: tuple[int, int, int] | None = None
        self._sense: np.ndarray | None = None

    def reset(self) -> None:
        self._model = None
        self._dims = None

    def solve(self, problem: QPProblem) -> QPSolution:
        """Warm-started solve; a warm start that fails (e.g. cycling) is retried cold once."""
        warm = self._model is not None
        solution = self._solve(problem)
        if not solution.ok and warm:
            retry = self._solve(problem)
            retry.message = f"{solution.message}, cold retry: {retry.message}"
            return retry
        return solution

    def _solve(self, problem: QPProblem) -> QPSolution:
        n, m_eq, m_in = problem.n, problem.b.shape[0], problem.g_lower.shape[0]
        dims = (n, m_eq, m_in)
        if dims != self._dims:
            problem.check_shapes()
            # Stacked buffers, reused while the structure is unchanged (no per-step allocation).
            self._rows = np.empty((m_eq + m_in, n))
            self._residual = np.empty(m_eq)
            self._limits = np.empty((2, n + m_eq + m_in))  # upper, lower
        rows, limits = problem.rows, self._limits
        if rows is None:
            rows = self._rows
            rows[:m_eq] = problem.A
            rows[m_eq:] = problem.G
        upper, lower = limits
        np.concatenate((problem.x_upper, problem.b, problem.g_upper), out=upper)
        np.concatenate((problem.x_lower, problem.b, problem.g_lower), out=lower)
        # ±inf to DAQP's ±1e30, by ufuncs in place (np.clip's wrapper costs more than the work).
        np.minimum(np.maximum(limits, -_INF, out=limits), _INF, out=limits)
        H, f = problem.P, problem.c  # DAQP's binding makes them C-contiguous float64 if they are not
        # DAQP's update reads A's first row: a problem without rows (a fixed base in plain IK)
        # is set up anew each time, which is cheap there.
        if self._model is None or dims != self._dims or m_eq + m_in == 0:
            self._model = daqp.Model()
            self._sense = np.concatenate(
                (
                    np.full(n, _SENSE_INEQUALITY, dtype=np.int32),
                    np.full(m_eq, _SENSE_EQUALITY, dtype=np.int32),
                    np.full(m_in, _SENSE_INEQUALITY, dtype=np.int32),
                )
            )
            exitflag, _ = self._model.setup(H, f, rows, upper, lower, self._sense)
            self._model.settings = {"iter_limit": self.iter_limit, "eq_reduction": daqp.EQ_REDUCTION_ON}
            self._dims = dims
        else:
            exitflag = self._model.update(H=H, f=f, A=rows, bupper=upper, blower=lower)
        if exitflag < 0:
            self.reset()
            return QPSolution(QPStatus.NUMERICS, np.zeros(n), message=f"daqp setup failed ({exitflag})")
        x, _, exitflag, info = self._model.solve()
        status = _status(exitflag)
        if status is not QPStatus.SOLVED:
            # A failed solve leaves a useless working set: start the next one cold.
            self.reset()
        x = np.asarray(x)
        message = f"daqp exitflag {exitflag}"
        if status is QPStatus.SOLVED and not self._accurate(problem, x):
            status, message = QPStatus.NUMERICS, f"{message}, but the equalities are not met"
        lam = np.asarray(info["lam"])
        return QPSolution(
            status=status,
            x=x,
            iterations=int(info["iterations"]),
            duals_box=lam[:n],
            duals_eq=lam[n : n + m_eq],
            duals_ineq=lam[n + m_eq :],
            message=message,
        )


    def _accurate(self, problem: QPProblem, x: np.ndarray) -> bool:
        """``x`` finite and the equalities met within ``equality_tolerance``."""
        residual = problem.A.dot(x, out=self._residual)  # ndarray.dot: cheaper calls than np.matmul
        residual -= problem.b
        # Sums of squares: NaN and ±inf propagate (an overflow errs safe), and fail the comparison.
        return math.isfinite(x.dot(x)) and residual.dot(residual) <= self.equality_tolerance**2


def _status(exitflag: int) -> QPStatus:
    if exitflag in (1, 2):
        return QPStatus.SOLVED
    if exitflag == -1:
        return QPStatus.INFEASIBLE
    if exitflag == -4:
        return QPStatus.MAX_ITER
    return QPStatus.NUMERICS
