"""The three shapes of a SEIKO constraint.

- an **Equality**, ``rows`` rows ``A x = b`` (``matrix`` and ``rhs``, both from the state);
- an **Inequality**, ``rows`` rows ``lower <= G x <= upper`` (``matrix`` from the state,
  ``bounds`` at every step: they may depend on the contact-switching state too);
- a **Bound** on one slice of ``x``, ``lower <= x_i <= upper`` (several on the same slice
  intersect).

Each names its rows, for the active set the solver's multipliers reveal (``names``). An
inequality whose ``matrix`` depends on dt and its contact alone says so (``constant_matrix``),
and so does a bound whose values depend on the contact set alone (``constant``): the layout
writes them once, not at every state.
"""

from __future__ import annotations

import numpy as np

from seiko.linearization import Linearization, Variables


class Equality:
    name = "equality"

    def rows(self, variables: Variables) -> int:
        raise NotImplementedError

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        raise NotImplementedError

    def rhs(self, lin: Linearization, out: np.ndarray) -> None:
        raise NotImplementedError


class Inequality:
    name = "inequality"
    constant_matrix = False

    def rows(self, variables: Variables) -> int:
        raise NotImplementedError

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        """Write ``G`` into ``out`` (rows × n, zero on entry)."""
        raise NotImplementedError

    def bounds(self, lin: Linearization, lower: np.ndarray, upper: np.ndarray) -> None:
        raise NotImplementedError

    def names(self, variables: Variables) -> list[str]:
        raise NotImplementedError


class Bound:
    name = "bound"
    constant = False

    def columns(self, variables: Variables) -> slice:
        raise NotImplementedError

    def bounds(self, lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def active_name(self, lin: Linearization, index: int, upper: bool) -> str:
        """The name of element ``index`` of the slice, active at its upper (or lower) bound."""
        return f"{self.name}/{index}"
