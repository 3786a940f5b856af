"""QP solver backends behind one small interface.

A backend turns a ``QPProblem`` into a ``QPSolution`` and may keep state between calls to warm
start the next solve (SEIKO's problems change little from one 2 ms step to the next).

- ``daqp``: dual active-set, warm-started from the previous active set (the default: the
  benchmark measures it several times faster than PIQP on SEIKO's problems). Active-set methods
  can fail numerically (cycling) on badly conditioned problems: a failed DAQP solve is retried
  cold, then on the diagonally scaled problem (``seiko.qp_problem.diagonally_scaled``), then
  handed to PIQP, so a step fails only if all of them fail. Scaling every solve would cost
  ~20 µs a step for problems DAQP solves unscaled; it is kept for the ones it does not.
- ``piqp``: proximal interior point, no warm start; the user's choice, kept supported and tested.
"""

from __future__ import annotations

from typing import Protocol

from seiko.qp_problem import QPProblem, QPSolution, diagonally_scaled, unscaled


class QPSolver(Protocol):
    name: str

    def solve(self, problem: QPProblem) -> QPSolution:
        """Solve ``problem``; never raises for an infeasible or ill-posed problem."""
        ...

    def reset(self) -> None:
        """Forget any warm-start information."""
        ...


SOLVERS = ("daqp", "piqp")
DEFAULT_SOLVER = "daqp"


class FallbackSolver:
    """``primary``, and ``secondary`` for the problems the primary fails on."""

    def __init__(self, primary: QPSolver, secondary: QPSolver) -> None:
        self.primary, self.secondary = primary, secondary
        self.name = primary.name
        self.fallbacks = 0

    def solve(self, problem: QPProblem) -> QPSolution:
        solution = self.primary.solve(problem)
        if solution.ok:
            return solution
        self.fallbacks += 1
        backup = self.secondary.solve(problem)
        backup.message = f"{self.primary.name} failed ({solution.message}); {self.secondary.name}: {backup.message}"
        return backup

    def reset(self) -> None:
        self.primary.reset()
        self.secondary.reset()


class ScaledSolver:
    """``inner`` on the diagonally scaled problem; the solution mapped back to the original."""

    def __init__(self, inner: QPSolver) -> None:
        self.inner = inner
        self.name = f"scaled {inner.name}"

    def solve(self, problem: QPProblem) -> QPSolution:
        scaled, d = diagonally_scaled(problem)
        return unscaled(self.inner.solve(scaled), d)

    def reset(self) -> None:
        self.inner.reset()


def make_solver(name: str = DEFAULT_SOLVER) -> QPSolver:
    if name == "daqp":
        from seiko.solvers.daqp_solver import DaqpSolver
        from seiko.solvers.piqp_solver import PiqpSolver

        return FallbackSolver(DaqpSolver(), FallbackSolver(ScaledSolver(DaqpSolver()), PiqpSolver()))
    if name == "piqp":
        from seiko.solvers.piqp_solver import PiqpSolver

        return PiqpSolver()
    raise ValueError(f"unknown QP solver {name!r}; choose from {SOLVERS}")
