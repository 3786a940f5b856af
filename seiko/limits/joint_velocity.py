"""Joint velocity limits (§3.4): ``−v_max <= v_j <= v_max`` (Talos: 0.2 × the URDF velocity)."""

from __future__ import annotations

import numpy as np

from seiko.limits.limit import Bound
from seiko.linearization import Linearization, Variables


class JointVelocityLimit(Bound):
    constant = True  # the limits of the preset
    name = "velocity"

    def __init__(self, v_max: np.ndarray, joint_names: list[str]) -> None:
        self.v_max, self.joint_names = v_max, joint_names
        self._lower = -v_max

    def columns(self, variables: Variables) -> slice:
        return variables.joints

    def bounds(self, lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
        return self._lower, self.v_max

    def active_name(self, lin: Linearization, index: int, upper: bool) -> str:
        return f"velocity/{self.joint_names[index]}"
