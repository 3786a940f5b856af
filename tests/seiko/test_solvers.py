"""QP backends: same answers, failures reported (never raised), DAQP's fallback to PIQP."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.qp_problem import QPProblem, QPSolution, QPStatus
from seiko.solvers import FallbackSolver, make_solver
from seiko.solvers.daqp_solver import DaqpSolver
from seiko.solvers.piqp_solver import PiqpSolver


def random_problem(seed: int, infeasible: bool = False) -> QPProblem:
    rng = np.random.default_rng(seed)
    n = 12
    M = rng.normal(size=(n, n))
    A = rng.normal(size=(3, n))
    G = rng.normal(size=(8, n))
    x0 = rng.uniform(-0.3, 0.3, size=n)  # a feasible point
    lower, upper = G @ x0 - rng.uniform(0, 1, 8), G @ x0 + rng.uniform(0, 1, 8)
    if infeasible:
        lower[0], upper[0] = 1.0, 2.0
        G[0] = 0.0
    return QPProblem(M @ M.T + np.eye(n), rng.normal(size=n), A, A @ x0, G, lower, upper,
                     np.full(n, -0.5), np.full(n, 0.5))


@pytest.mark.parametrize("seed", range(5))
def test_daqp_and_piqp_find_the_same_optimum(seed):
    problem = random_problem(seed)
    a, b = DaqpSolver().solve(problem), PiqpSolver().solve(problem)
    assert a.ok and b.ok
    assert np.allclose(a.x, b.x, atol=1e-5)
    assert np.allclose(problem.A @ a.x, problem.b, atol=1e-8)
    assert np.all(problem.G @ a.x >= problem.g_lower - 1e-8) and np.all(problem.G @ a.x <= problem.g_upper + 1e-8)
    # Active set from the multipliers agrees between the two methods.
    assert np.array_equal(np.abs(a.duals_ineq) > 1e-6, np.abs(b.duals_ineq) > 1e-6)


def test_warm_restarts_reuse_the_active_set():
    solver = DaqpSolver()
    problem = random_problem(1)
    first = solver.solve(problem)
    problem.c = problem.c + 1e-3
    second = solver.solve(problem)
    assert second.ok and second.iterations <= first.iterations


@pytest.mark.parametrize("name", ["daqp", "piqp"])
def test_an_infeasible_problem_is_reported_not_raised(name):
    solution = make_solver(name).solve(random_problem(2, infeasible=True))
    assert not solution.ok and solution.status in (QPStatus.INFEASIBLE, QPStatus.NUMERICS, QPStatus.MAX_ITER)


class Failing:
    name = "failing"

    def solve(self, problem):
        return QPSolution(QPStatus.NUMERICS, np.zeros(problem.n), message="cycling")

    def reset(self):
        pass


def test_the_fallback_solves_what_the_primary_cannot():
    solver = FallbackSolver(Failing(), PiqpSolver())
    solution = solver.solve(random_problem(3))
    assert solution.ok and "failing failed (cycling)" in solution.message and solver.fallbacks == 1


def test_a_wrong_shape_raises_before_reaching_the_solver():
    problem = random_problem(4)
    problem.c = problem.c[:-1]
    with pytest.raises(ValueError):
        PiqpSolver().solve(problem)
