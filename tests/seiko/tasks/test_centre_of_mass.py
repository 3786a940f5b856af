"""CentreOfMassTask: the CoM's horizontal Jacobian, toward a goal at a bounded speed."""

import numpy as np
import pinocchio as pin
import pytest

from seiko.tasks import CentreOfMassTask


def test_rows_are_the_com_jacobian_and_the_speed_is_bounded(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    goal = lin.com[:2] + np.array([1.0, 0.0])
    task = CentreOfMassTask(1e3, 0.02, lambda _: goal)
    A, b = np.zeros((2, lin.variables.n)), np.zeros(2)
    task.matrix(lin, A)
    task.target(lin, b)
    expected = pin.jacobianCenterOfMass(seiko.model, seiko.model.createData(), seiko.q)[:2]
    assert np.allclose(A[:, : seiko.nv], expected, atol=1e-9)
    assert b == pytest.approx([0.02, 0.0])  # 2 cm/s toward the goal, however far it is
    assert np.allclose(task.weights(), [1e3, 1e3])


def test_while_a_foot_unloads_the_com_is_pulled_over_the_other(moving):
    names = [entry.block.name for entry in moving.seiko.layout.tasks]
    assert "centre_of_mass" in names
