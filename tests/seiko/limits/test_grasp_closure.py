"""GraspClosure: the relative Jacobian keeps the right hand fixed in the left hand's frame."""

import numpy as np
import pinocchio as pin

from seiko.bimanual import BimanualQP
from seiko.preset import load_preset


def test_the_relative_jacobian_predicts_the_relative_motion():
    arms = BimanualQP(load_preset("dual_panda"))
    arms.prepare(0.002)
    lin = arms.linearization
    closure = arms.layout.equalities[1].block
    A, b = np.zeros((6, lin.variables.n)), np.zeros(6)
    closure.matrix(lin, A)
    closure.rhs(lin, b)
    assert np.abs(b).max() < 1e-6  # at the grasp
    left, right = arms.hands

    def relative(q):
        data = arms.model.createData()
        pin.framesForwardKinematics(arms.model, data, q)
        return data.oMf[left.frame_id].actInv(data.oMf[right.frame_id])

    v = np.random.default_rng(5).normal(size=arms.nv) * 0.1
    step = 1e-6
    before, after = relative(arms.q), relative(pin.integrate(arms.model, arms.q, step * v))
    moved = pin.log6(before.actInv(after)).vector / step  # [linear; angular], local to the right hand
    predicted = A[:, : arms.nv] @ v  # in the left hand's frame
    R = before.rotation
    assert np.allclose(predicted[:3], R @ moved[:3], atol=1e-4)
    assert np.allclose(predicted[3:], R @ moved[3:], atol=1e-4)
