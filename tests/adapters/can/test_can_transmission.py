"""Joint <-> motor conversion through gear ratio, direction and offset."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.adapters.can.transmission import Transmission


def test_hand_computed_knee():
    tr = Transmission(gear_ratio=1.5, direction=-1, offset=-2.7)
    # theta = g d (q - q0) = 1.5 * -1 * (-1.0 + 2.7) = -2.55
    assert tr.position_to_motor(-1.0) == pytest.approx(-2.55)
    assert tr.position_to_joint(-2.55) == pytest.approx(-1.0)
    assert tr.velocity_to_motor(2.0) == pytest.approx(-3.0)
    assert tr.torque_to_motor(30.0) == pytest.approx(-20.0)  # a reduction multiplies torque
    assert tr.torque_to_joint(-20.0) == pytest.approx(30.0)
    cmd = tr.command_to_motor(-1.0, 2.0, 45.0, 0.9, 30.0)
    assert (cmd.kp, cmd.kd) == (pytest.approx(20.0), pytest.approx(0.4))


@settings(max_examples=200, deadline=None)
@given(
    g=st.floats(0.1, 100),
    d=st.sampled_from([1, -1]),
    q0=st.floats(-3, 3),
    q=st.floats(-10, 10),
    qd=st.floats(-50, 50),
    tau=st.floats(-200, 200),
)
def test_round_trips_and_power_conservation(g, d, q0, q, qd, tau):
    tr = Transmission(g, d, q0)
    assert tr.position_to_joint(tr.position_to_motor(q)) == pytest.approx(q, abs=1e-9)
    assert tr.velocity_to_joint(tr.velocity_to_motor(qd)) == pytest.approx(qd, abs=1e-9)
    assert tr.torque_to_joint(tr.torque_to_motor(tau)) == pytest.approx(tau, abs=1e-9)
    # tau_j * qd_j == tau_m * omega_m (ideal transmission)
    assert tr.torque_to_motor(tau) * tr.velocity_to_motor(qd) == pytest.approx(tau * qd, rel=1e-9, abs=1e-9)
    # the impedance law maps consistently: kp_m * dtheta == tau_m  <=>  kp_j * dq == tau_j
    dq = 0.1
    kp = 30.0
    tau_m = tr.gain_to_motor(kp) * (tr.position_to_motor(q + dq) - tr.position_to_motor(q))
    assert tr.torque_to_joint(tau_m) == pytest.approx(kp * dq, rel=1e-6)
