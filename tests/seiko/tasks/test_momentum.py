"""MomentumTask: its rows are the centroidal momentum of a velocity."""

import numpy as np
import pinocchio as pin

from seiko.tasks import MomentumTask


def test_the_rows_map_a_velocity_to_the_centroidal_momentum(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    task = MomentumTask(1e-6, 2e-6)
    A = np.zeros((6, lin.variables.n))
    task.matrix(lin, A)
    v = np.random.default_rng(1).normal(size=seiko.nv)
    expected = pin.computeCentroidalMomentum(seiko.model, seiko.model.createData(), seiko.q, v).vector
    assert np.allclose(A[:, : seiko.nv] @ v, expected, atol=1e-9)
    assert not A[:, seiko.nv :].any()  # no wrench rates in it
    assert np.allclose(task.weights(), [1e-6] * 3 + [2e-6] * 3)
    b = np.ones(6)
    task.target(lin, b)
    assert not b.any()
