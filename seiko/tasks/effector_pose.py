"""The 6D pose of a free effector toward its target (§3.2 term 4)::

    J^W v = [ clampNorm(p_t − p, c_p) ; clampNorm(log3(R_t Rᵀ), c_R) ] / dt

LOCAL_WORLD_ALIGNED Jacobian rows [linear; angular]; the rotation error is a world-frame
rotation vector. The norm clamps (the preset's ``clamp_position`` / ``clamp_orientation``) bound
the Cartesian velocity asked per step, so distant targets are approached smoothly. Weights: the
effector's ``weight_position`` (×3) and ``weight_orientation`` (×3).
"""

from __future__ import annotations

import numpy as np

from seiko.contact import EffectorState
from seiko.linearization import Linearization, Variables
from seiko.pose_error import position_error_into, rotation_error_into
from seiko.tasks.task import Task


class EffectorPoseTask(Task):
    def __init__(self, effector: EffectorState) -> None:
        """Tracks ``effector.target_position`` / ``target_rotation`` (read at every step)."""
        self.effector = effector
        self.name = f"pose/{effector.name}"
        spec = effector.spec
        self._weights = np.array([spec.weight_position] * 3 + [spec.weight_orientation] * 3)

    def rows(self, variables: Variables) -> int:
        return 6

    def weights(self) -> np.ndarray:
        return self._weights

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        out[:, : lin.variables.nv] = lin.jacobians[self.effector.name]

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        effector = self.effector
        position, rotation = lin.pose(effector)
        spec, inv_dt = effector.spec, 1.0 / lin.dt
        position_error_into(effector.target_position, position, spec.clamp_position, inv_dt, out[:3])
        rotation_error_into(effector.target_rotation, rotation, spec.clamp_orientation, inv_dt, out[3:])
