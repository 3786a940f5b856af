"""Static equilibrium of the floating base (§3.3, 3): the base rows of the next residual vanish::

    E_b x = −r0_b / dt

so that ``r_b(q⁺, λ⁺) ≈ r0_b + dt·E_b x = 0``; ``r0_b``, the current residual, is the bias that
undoes the linearization's drift at every step.
"""

from __future__ import annotations

from seiko.limits.limit import Equality
from seiko.linearization import Linearization, Variables


class BaseEquilibrium(Equality):
    name = "base_equilibrium"

    def rows(self, variables: Variables) -> int:
        return variables.nb

    def matrix(self, lin: Linearization, out) -> None:
        out[:] = lin.E[: lin.variables.nb]

    def rhs(self, lin: Linearization, out) -> None:
        out[:] = lin.r0[: lin.variables.nb] * (-1.0 / lin.dt)
