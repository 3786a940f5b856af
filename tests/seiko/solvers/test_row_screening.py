"""Row screening: the screened solve is the full QP's, on SEIKO's own problems and when a
left-out row turns out to be violated."""

from __future__ import annotations

import numpy as np

from seiko.preset import load_preset
from seiko.qp_problem import QPProblem
from seiko.retargeter import Retargeter
from seiko.solvers.daqp_solver import DaqpSolver
from seiko.solvers.row_screening import RowScreening


def talos_problems(steps: int) -> list[QPProblem]:
    """The QPs of a Talos step sequence, both hands moving on circles."""
    retargeter = Retargeter(load_preset("talos"), fade_in=0.0)
    retargeter.reset()
    free = [n for n in retargeter.effector_names if not retargeter.seiko.effectors[n].enabled]
    origins = {n: retargeter.effector_pose(n)[0] for n in free}
    problems = []
    for k in range(steps):
        phase = 2 * np.pi * 0.5 * k * 0.002
        for name in free:
            retargeter.set_pose_target(name, origins[name] + 0.05 * np.array([np.cos(phase) - 1, np.sin(phase), 0.0]))
        retargeter.update(0.002)
        problems.append(retargeter.seiko.build(0.002))
    return problems


def test_the_screened_solves_of_a_talos_motion_are_the_full_ones_with_fewer_rows():
    screened, full = RowScreening(DaqpSolver()), DaqpSolver()
    kept = []
    for problem in talos_problems(150):
        a, b = screened.solve(problem), full.solve(problem)
        assert a.ok and b.ok
        assert np.allclose(a.x, b.x, atol=1e-7)
        assert np.allclose(a.duals_ineq, b.duals_ineq, atol=1e-6)
        kept.append(screened.kept)
    constraints = problem.G.shape[0] + problem.n
    # After the first solve (every constraint), most of them are left out.
    assert kept[0] == constraints and np.median(kept[10:]) < 0.5 * constraints


def test_a_left_out_row_that_the_solution_violates_is_added_and_the_qp_solved_again():
    rng = np.random.default_rng(3)
    n = 6
    M = rng.normal(size=(n, n))
    P, c = M @ M.T + np.eye(n), np.zeros(n)
    G = np.eye(n)
    problem = QPProblem(P, c, np.zeros((0, n)), np.zeros(0), G, np.full(n, -1.0), np.full(n, 1.0),
                        np.full(n, -np.inf), np.full(n, np.inf))
    solver = RowScreening(DaqpSolver())
    assert solver.solve(problem).ok  # at x = 0: every row far away, none moved; next time all are left out
    problem.c = -50.0 * P @ np.ones(n)  # the unconstrained optimum is x = 50·1, far out of the box
    solution = solver.solve(problem)
    reference = DaqpSolver().solve(problem)
    assert solution.ok and solver.rounds > 1
    assert np.allclose(solution.x, reference.x, atol=1e-8)
    assert np.all(G @ solution.x <= 1.0 + 1e-8)


def test_an_infeasible_problem_is_reported_whatever_was_screened():
    n = 3
    problem = QPProblem(np.eye(n), np.zeros(n), np.zeros((0, n)), np.zeros(0), np.eye(n), np.full(n, -1.0),
                        np.full(n, 1.0), np.full(n, -np.inf), np.full(n, np.inf))
    solver = RowScreening(DaqpSolver())
    assert solver.solve(problem).ok
    problem.G = np.vstack((np.eye(n), [[1.0, 0.0, 0.0]]))
    problem.g_lower, problem.g_upper = np.append(problem.g_lower, 2.0), np.append(problem.g_upper, 3.0)
    assert not solver.solve(problem).ok
