"""JointTorqueTask: the predicted torques r0_j + dt·E_j x, driven to zero."""

import numpy as np
import pinocchio as pin

from seiko.equilibrium import ExternalForces
from seiko.tasks import JointTorqueTask


def test_the_rows_predict_the_next_torques(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    task = JointTorqueTask(seiko.w_torque)
    nj = seiko.nj
    A, b = np.zeros((nj, lin.variables.n)), np.zeros(nj)
    task.matrix(lin, A)
    task.target(lin, b)
    assert np.array_equal(A, lin.E_joint)
    # b = −r0_j/dt: a solution with A x = b has next torques r0_j + dt·A x = 0.
    assert np.allclose(lin.r0_joint + lin.dt * b, 0.0)
    # r0 is the static torque of the state: G − Σ Jᵀλ.
    fext = ExternalForces(seiko.model)
    fext.set_contacts(seiko.data, seiko.contacts)
    static = pin.computeStaticTorque(seiko.model, seiko.model.createData(), seiko.q, fext.fext)
    assert np.allclose(lin.r0_joint, static[seiko.nb :], atol=1e-9)
    assert np.array_equal(task.weights(), seiko.w_torque)
