"""PIQP backend (dense proximal interior point).

PIQP has no primal/dual warm start: ``update`` only saves the allocation when the dimensions are
unchanged, so every step is a cold interior-point solve (~12-15 iterations).
"""

from __future__ import annotations

import numpy as np
import piqp

from seiko.qp_problem import QPProblem, QPSolution, QPStatus

_STATUS = {
    piqp.PIQP_SOLVED: QPStatus.SOLVED,
    piqp.PIQP_MAX_ITER_REACHED: QPStatus.MAX_ITER,
    piqp.PIQP_PRIMAL_INFEASIBLE: QPStatus.INFEASIBLE,
    piqp.PIQP_DUAL_INFEASIBLE: QPStatus.INFEASIBLE,
    piqp.PIQP_NUMERICS: QPStatus.NUMERICS,
}


class PiqpSolver:
    name = "piqp"

    def __init__(self, eps_abs: float = 1e-7, max_iter: int = 100) -> None:
        self.eps_abs = eps_abs
        self.max_iter = max_iter
        self._solver: piqp.DenseSolver | None = None
        self._dims: tuple[int, int, int] | None = None

    def reset(self) -> None:
        self._solver = None
        self._dims = None

    def solve(self, problem: QPProblem) -> QPSolution:
        problem.check_shapes()
        dims = (problem.n, problem.b.shape[0], problem.g_lower.shape[0])
        args = (
            problem.P, problem.c, problem.A, problem.b, problem.G,
            problem.g_lower, problem.g_upper, problem.x_lower, problem.x_upper,
        )
        if self._solver is None or dims != self._dims:
            self._solver = piqp.DenseSolver()
            self._solver.settings.eps_abs = self.eps_abs
            self._solver.settings.eps_rel = 0.0
            self._solver.settings.max_iter = self.max_iter
            self._solver.settings.verbose = False
            self._solver.setup(*args)
            self._dims = dims
        else:
            self._solver.update(
                P=problem.P, c=problem.c, A=problem.A, b=problem.b, G=problem.G,
                h_l=problem.g_lower, h_u=problem.g_upper, x_l=problem.x_lower, x_u=problem.x_upper,
            )
        status = _STATUS.get(self._solver.solve(), QPStatus.NUMERICS)
        result = self._solver.result
        x = np.array(result.x)
        if status is QPStatus.SOLVED and not np.all(np.isfinite(x)):
            status = QPStatus.NUMERICS
        return QPSolution(
            status=status,
            x=x,
            iterations=int(result.info.iter),
            duals_eq=np.array(result.y),
            duals_ineq=np.array(result.z_u) - np.array(result.z_l),
            duals_box=np.array(result.z_bu) - np.array(result.z_bl),
            message=str(status.value),
        )
