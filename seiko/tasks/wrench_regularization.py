"""Contact wrench regularization (§3.2 terms 7–8): each enabled contact's wrench toward its
target, through its rate::

    λ̇_c → (λ_target,c − λ_c) / dt     weights ``wrench_weight`` (per component)

The weights and targets belong to the contact-switching state machine (``seiko.contact_switching``):
near zero with a normal force 100× lighter while enabled (the torque term then shares the load),
very heavy while disabling (the wrench is pulled to zero at the rate limit), the push target in
push mode. They change at every switch, hence a diagonal term read at every step.
"""

from __future__ import annotations

import numpy as np

from seiko.contact import EffectorState
from seiko.linearization import Linearization, Variables
from seiko.tasks.task import DiagonalTask


class WrenchTask(DiagonalTask):
    def __init__(self, contact: EffectorState) -> None:
        self.contact = contact
        self.name = f"wrench/{contact.name}"

    def columns(self, variables: Variables) -> slice:
        return variables.of_contact(self.contact.name)

    def weights(self, lin: Linearization) -> np.ndarray:
        return self.contact.wrench_weight

    def target(self, lin: Linearization) -> np.ndarray:
        return (self.contact.wrench_target - self.contact.wrench) / lin.dt
