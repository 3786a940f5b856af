"""QP backends: same answers, failures reported (never raised), DAQP's fallbacks (scaled, PIQP)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from seiko.qp_problem import (
    QPProblem,
    QPSolution,
    QPStatus,
    diagonally_scaled,
    unscaled,
)
from seiko.solvers import FallbackSolver, make_solver
from seiko.solvers.daqp_solver import DaqpSolver
from seiko.solvers.piqp_solver import PiqpSolver

DATA = Path(__file__).with_name("data")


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


def test_a_problem_with_bounds_only_is_solved_again_and_again():
    """A QP with no rows at all (a fixed base without equalities or inequalities) is solved, again and again."""
    solver, n = DaqpSolver(), 4
    for step in range(3):
        problem = QPProblem(np.eye(n), np.full(n, 1.0 + step), np.zeros((0, n)), np.zeros(0), np.zeros((0, n)),
                            np.zeros(0), np.zeros(0), np.full(n, -1.5), np.full(n, 1.5))
        solution = solver.solve(problem)
        assert solution.ok and np.allclose(solution.x, -min(1.0 + step, 1.5))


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


def test_a_daqp_solution_off_its_equalities_is_a_numerical_failure_the_chain_solves():
    problem = random_problem(2)
    plain = DaqpSolver().solve(problem)
    residual = np.abs(problem.A @ plain.x - problem.b).max()
    assert plain.ok and 0.0 < residual < 1e-8
    strict = DaqpSolver(equality_tolerance=residual / 10).solve(problem)
    assert strict.status is QPStatus.NUMERICS and "equalities are not met" in strict.message
    chained = FallbackSolver(DaqpSolver(equality_tolerance=residual / 10), PiqpSolver()).solve(problem)
    assert chained.ok and chained.message.startswith("daqp failed")


def test_the_fallback_solves_what_the_primary_cannot():
    solver = FallbackSolver(Failing(), PiqpSolver())
    solution = solver.solve(random_problem(3))
    assert solution.ok and "failing failed (cycling)" in solution.message and solver.fallbacks == 1


def test_a_wrong_shape_raises_before_reaching_the_solver():
    problem = random_problem(4)
    problem.c = problem.c[:-1]
    with pytest.raises(ValueError):
        PiqpSolver().solve(problem)


def test_diagonal_scaling_keeps_the_solution_and_its_multipliers():
    problem = random_problem(3)
    stretch = np.ones(problem.n)
    stretch[:4] = 100.0
    problem.P *= np.outer(stretch, stretch)  # badly scaled, still symmetric positive definite
    problem.c *= 100.0  # pressing the optimum onto the bounds
    plain = DaqpSolver().solve(problem)
    scaled, d = diagonally_scaled(problem)
    assert np.allclose(np.diag(scaled.P), 1.0)
    mapped = unscaled(DaqpSolver().solve(scaled), d)
    assert plain.ok and mapped.ok
    assert np.allclose(mapped.x, plain.x, atol=1e-8)
    assert np.allclose(mapped.duals_box, plain.duals_box, atol=1e-6)
    assert np.allclose(mapped.duals_ineq, plain.duals_ineq, atol=1e-6)
    assert np.any(np.abs(plain.duals_box) > 1e-6)  # bounds are active: their mapping is tested


def test_a_badly_conditioned_seiko_problem_is_solved():
    """Recorded from the robot service: Talos unloading a foot while its hand rests at the
    feasibility boundary (wrench weights 2e-5 … 1e4, Hessian condition number ~1e9). Unscaled,
    DAQP cycled on it and PIQP ran out of iterations, every tick, while the service held its state."""
    data = np.load(DATA / "talos_unloading_qp.npz")
    problem = QPProblem(**{name: data[name] for name in data.files})
    eigenvalues = np.linalg.eigvalsh(problem.P)
    assert eigenvalues.max() / eigenvalues.min() > 1e8
    solution = make_solver("daqp").solve(problem)
    assert solution.ok, solution.message
    x = solution.x
    assert np.abs(problem.A @ x - problem.b).max() < 1e-8
    assert np.all(problem.G @ x >= problem.g_lower - 1e-6) and np.all(problem.G @ x <= problem.g_upper + 1e-6)
    assert np.all(x >= problem.x_lower - 1e-5) and np.all(x <= problem.x_upper + 1e-5)
