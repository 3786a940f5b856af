"""A task of one's own, added without touching the QP assembly: the CoM height."""

import numpy as np
import pytest

from seiko.linearization import Linearization, Variables
from seiko.tasks import Task

DT = 0.002


class CentreOfMassHeightTask(Task):
    """``J_c,z v = clamp(z* − c_z, ±4 cm) / dt``: crouch or rise to a CoM height (the pose
    tasks' convention: an error per step, not a speed, weighed against the posture's)."""

    name = "com_height"

    def __init__(self, height: float, weight: float = 1e5) -> None:
        self.height, self._weights = height, np.array([weight])

    def rows(self, variables: Variables) -> int:
        return 1

    def weights(self) -> np.ndarray:
        return self._weights

    def matrix(self, lin: Linearization, out: np.ndarray) -> None:
        out[0, : lin.variables.nv] = lin.com_jacobian[2]

    def target(self, lin: Linearization, out: np.ndarray) -> None:
        out[0] = np.clip(self.height - lin.com[2], -0.04, 0.04) / lin.dt


def test_a_user_task_lowers_talos_by_five_centimetres(talos, step_checked):
    talos.update(DT)
    start = talos.seiko.com.copy()
    talos.seiko.add_task(CentreOfMassHeightTask(start[2] - 0.05))
    step_checked(talos, 6.0)  # every state still feasible
    assert talos.seiko.com[2] == pytest.approx(start[2] - 0.05, abs=5e-3)
    assert "com_height" in [entry.block.name for entry in talos.seiko.layout.tasks]
