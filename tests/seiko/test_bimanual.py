"""Bimanual fixed-base SEIKO: two Pandas carrying a 3 kg box."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.bimanual import BimanualQP
from seiko.feasibility import ContactSample, FeasibilityChecker
from seiko.preset import load_preset
from seiko.urdf_composition import UrdfPart, compose_urdf
from seiko.robot import Robot, resolve_uri

DT = 0.002
GRAVITY = 9.81


@pytest.fixture(scope="module")
def preset():
    return load_preset("dual_panda")


@pytest.fixture
def arms(preset) -> BimanualQP:
    qp = BimanualQP(preset)
    assert qp.fault is None
    return qp


def run(qp: BimanualQP, seconds: float) -> list:
    checker = FeasibilityChecker(qp.robot)
    reports = []
    for _ in range(int(round(seconds / DT))):
        result = qp.update(DT)
        assert result.ok, result.message
        samples = [ContactSample(h.spec, h.wrench.copy(), None, None) for h in qp.hands]
        report = checker.check(qp.q, qp.tau, samples)
        assert report.feasible, report.summary()
        assert qp.object_equilibrium_error() < 0.1
        reports.append(report)
    return reports


def test_two_composed_pandas_are_one_fixed_base_model():
    panda = resolve_uri("package://example-robot-data/robots/panda_description/urdf/panda.urdf")
    single = Robot(str(panda), floating_base=False)
    xml = compose_urdf([UrdfPart(panda, "a_", (0.0, 0.5, 0.0)), UrdfPart(panda, "b_", (0.0, -0.5, 0.0))])
    both = Robot(None, urdf_xml=xml, floating_base=False)
    assert both.nj == 2 * single.nj and both.mass == pytest.approx(2 * single.mass)
    assert both.joint_names[0] == "a_panda_joint1" and "b_panda_joint7" in both.joint_names
    with pytest.raises(ValueError, match="own prefix"):
        compose_urdf([UrdfPart(panda, "a_"), UrdfPart(panda, "a_")])


def test_the_static_grasp_squeezes_just_enough_to_hold_the_box(arms):
    weight = arms.object_mass * GRAVITY
    left, right = arms.hand_wrenches
    # Each pad carries half the weight by friction, |f_t| = m g / 2, inside the pyramid inscribed
    # in Coulomb's cone: the squeeze is f_n = |f_t| / μ_p with μ_p = safety · μ / √2, no less.
    spec = arms.hands[0].spec
    mu_pyramid = spec.friction_safety * spec.friction / np.sqrt(2.0)
    for wrench in (left, right):
        tangential = np.linalg.norm(wrench[:2])
        assert tangential == pytest.approx(weight / 2, rel=1e-3)
        assert wrench[2] == pytest.approx(tangential / mu_pyramid, rel=1e-3)
        assert tangential < spec.coulomb_friction * wrench[2]  # strictly inside the cone
    assert arms.object_equilibrium_error() < 1e-9


def test_the_box_is_carried_along_a_commanded_path(arms):
    start = arms.object_position.copy()
    for offset in ([0.10, 0.0, 0.10], [0.10, 0.12, 0.05], [0.0, -0.05, -0.05]):
        target = start + np.array(offset)
        arms.set_object_target(target)
        run(arms, 4.0)
        assert np.linalg.norm(arms.object_position - target) < 0.01
    # The grasp stayed rigid: the hands kept their relative pose.
    assert arms.object_equilibrium_error() < 1e-3


def test_a_command_beyond_the_torque_limits_is_adapted_without_violation(arms):
    start = arms.object_position.copy()
    target = start + np.array([0.5, 0.0, 0.3])
    arms.set_object_target(target)
    reports = run(arms, 8.0)
    # It went to the feasibility boundary — the wrist torques, and the grasps' centres of
    # pressure as the wrists tilt the box — and stopped there.
    assert max(r.max_torque_ratio for r in reports) > 0.95
    assert max(c.cop_ratio for r in reports for c in r.contacts) == pytest.approx(1.0, abs=1e-6)
    assert np.linalg.norm(arms.object_position - target) > 0.1
    assert _active(arms), "no constraint holds the arms at the boundary"


def _active(arms: BimanualQP) -> list[str]:
    solution = arms.last_solution
    if solution is None:
        return []
    return [f"inequality {i}" for i in np.nonzero(np.abs(solution.duals_ineq) > 1e-9)[0]]


def test_heavier_payloads_need_a_harder_squeeze_until_the_wrists_give_out(preset):
    light = BimanualQP(preset)
    heavy = BimanualQP(preset)
    heavy.object_mass = 3.5
    assert heavy.reset()
    assert heavy.hand_wrenches[0][2] == pytest.approx(3.5 / 3.0 * light.hand_wrenches[0][2], rel=1e-3)
    # 4 kg needs a squeeze the 7.8 Nm wrists (0.65 x 12 Nm) cannot produce: no static grasp.
    heavy.object_mass = 4.0
    assert not heavy.reset() and "no static grasp" in heavy.fault
