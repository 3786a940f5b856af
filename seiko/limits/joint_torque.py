"""Joint torque limits of the next state (§3.4)::

    −τ_max <= r0_j + dt·E_j x <= τ_max

(the margin-reduced limits of the preset: Talos takes 0.65 × the URDF effort).
"""

from __future__ import annotations

import numpy as np

from seiko.limits.limit import Inequality
from seiko.linearization import Linearization, Variables


class JointTorqueLimit(Inequality):
    name = "torque"

    def __init__(self, tau_max: np.ndarray, joint_names: list[str]) -> None:
        self.tau_max, self.joint_names = tau_max, joint_names

    def rows(self, variables: Variables) -> int:
        return variables.nv - variables.nb

    def matrix(self, lin: Linearization, out) -> None:
        np.multiply(lin.E_joint, lin.dt, out=out)

    def bounds(self, lin: Linearization, lower, upper) -> None:
        np.subtract(-self.tau_max, lin.r0_joint, out=lower)
        np.subtract(self.tau_max, lin.r0_joint, out=upper)

    def names(self, variables: Variables) -> list[str]:
        return [f"torque/{joint}" for joint in self.joint_names]
