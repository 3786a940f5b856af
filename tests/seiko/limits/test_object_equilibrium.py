"""ObjectEquilibrium: the grasp wrenches balance the carried object."""

import numpy as np
import pytest

from seiko.bimanual import BimanualQP
from seiko.preset import load_preset


@pytest.fixture(scope="module")
def arms():
    return BimanualQP(load_preset("dual_panda"))


def test_the_static_grasp_balances_the_object_and_rates_change_it_linearly(arms):
    arms.prepare(0.002)
    lin = arms.linearization
    limit = arms._equilibrium
    A, b = np.zeros((6, lin.variables.n)), np.zeros(6)
    limit.matrix(lin, A)
    limit.rhs(lin, b)
    assert limit.residual < 1e-6 and np.abs(b).max() < 1e-6
    # A force rate on the left grasp changes the balance by dt · X_L λ̇_L: the same force in
    # world axes, and its moment about the object's CoM.
    x = np.zeros(lin.variables.n)
    x[lin.variables.of_contact(arms.hands[0].name)] = [0.0, 10.0, 0.0, 0.0, 0.0, 0.0]
    change = A @ x
    assert np.linalg.norm(change[:3]) == pytest.approx(0.002 * 10.0)
    lever = lin.data.oMf[arms.hands[0].frame_id].translation - arms.object_position
    assert change[3:] == pytest.approx(np.cross(lever, change[:3]))
