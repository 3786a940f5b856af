"""Joint position limits as a barrier (the factor of [L], §3.7): a step covers at most ``k`` of
the distance left to a limit, so joints decelerate into their limits (exponentially, time
constant dt / k) instead of stopping there in one tick::

    k (q_lo − q_j) / dt  <=  v_j  <=  k (q_hi − q_j) / dt        (k = 0.1)
"""

from __future__ import annotations

import numpy as np

from seiko.limits.limit import Bound
from seiko.linearization import Linearization, Variables


class JointPositionBarrier(Bound):
    name = "position"

    def __init__(self, lower: np.ndarray, upper: np.ndarray, nq_base: int, joint_names: list[str], gain: float = 0.1) -> None:
        self.lower, self.upper, self.nq_base, self.joint_names, self.gain = lower, upper, nq_base, joint_names, gain

    def columns(self, variables: Variables) -> slice:
        return variables.joints

    def bounds(self, lin: Linearization) -> tuple[np.ndarray, np.ndarray]:
        joints, rate = lin.q[self.nq_base :], self.gain / lin.dt
        return (self.lower - joints) * rate, (self.upper - joints) * rate

    def active_name(self, lin: Linearization, index: int, upper: bool) -> str:
        return f"position/{self.joint_names[index]}"
