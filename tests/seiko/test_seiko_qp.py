"""The retargeting QP on Talos: tracking, saturation at the feasibility boundary, failures."""

from __future__ import annotations

import numpy as np
import pytest

from seiko.feasibility import FeasibilityChecker
from seiko.qp_problem import QPSolution, QPStatus
from seiko.retargeter import Retargeter
from seiko.solvers import make_solver


def foot_drift(retargeter: Retargeter) -> float:
    return max(
        np.linalg.norm(retargeter.effector_pose(n)[0] - retargeter.seiko.effectors[n].target_position)
        for n in ("left_foot", "right_foot")
    )


def test_reachable_hand_target_is_reached_with_the_feet_held(talos, step_checked):
    start, _ = talos.effector_pose("left_hand")
    target = start + np.array([0.15, 0.0, 0.10])
    talos.set_pose_target("left_hand", target)
    drifts = []
    step_checked(talos, 6.0, on_step=lambda r: drifts.append(foot_drift(r)))
    assert np.linalg.norm(talos.effector_pose("left_hand")[0] - target) < 5e-3
    assert max(drifts) < 1e-4


@pytest.mark.parametrize("solver", ["daqp", "piqp"])
def test_a_target_far_beyond_reach_saturates_at_the_boundary(talos_preset, talos_robot, step_checked, solver):
    talos = Retargeter(talos_preset, robot=talos_robot, solver=solver)
    assert talos.reset()
    start, _ = talos.effector_pose("left_hand")
    target = start + np.array([1.0, 0.3, 0.3])
    talos.set_pose_target("left_hand", target)
    reports = step_checked(talos, 11.0)
    reached = talos.effector_pose("left_hand")[0]
    # It went as far as it could toward the target...
    assert np.linalg.norm(reached - target) < np.linalg.norm(start - target) - 0.3
    # ...and stopped at the boundary, with limits active rather than violated.
    assert np.linalg.norm(talos.seiko.v) < 1e-2
    active = talos.active_constraints()
    assert any(name.startswith(("torque/", "left_foot/", "right_foot/", "position/")) for name in active), active
    assert max(r.max_torque_ratio for r in reports) <= 1.0 + 1e-6


def test_daqp_and_piqp_agree(talos_preset, talos_robot):
    runs = []
    for solver in ("daqp", "piqp"):
        retargeter = Retargeter(talos_preset, robot=talos_robot, solver=solver)
        retargeter.reset()
        start, _ = retargeter.effector_pose("right_hand")
        retargeter.set_pose_target("right_hand", start + np.array([0.1, -0.1, 0.2]))
        for _ in range(500):
            assert retargeter.update(0.002).ok
        runs.append(retargeter.seiko.q.copy())
    assert np.max(np.abs(runs[0] - runs[1])) < 1e-4


class FailingSolver:
    """A real DAQP backend that reports failure on chosen calls (fault injection)."""

    name = "failing"

    def __init__(self, fail_on: set[int]) -> None:
        self.inner = make_solver("daqp")
        self.fail_on = fail_on
        self.calls = 0

    def reset(self) -> None:
        self.inner.reset()

    def solve(self, problem) -> QPSolution:
        self.calls += 1
        if self.calls in self.fail_on:
            return QPSolution(QPStatus.INFEASIBLE, np.full(problem.n, np.nan), message="injected")
        return self.inner.solve(problem)


def test_an_injected_qp_failure_holds_the_last_feasible_state(talos_preset, talos_robot):
    solver = FailingSolver(fail_on={201, 202, 203})
    talos = Retargeter(talos_preset, robot=talos_robot, solver=solver)
    assert talos.reset()
    solver.calls = 0  # the static ID at reset used the solver too
    start, _ = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + np.array([0.2, 0.0, 0.1]))
    checker = FeasibilityChecker(talos_robot)
    for _ in range(200):
        assert talos.update(0.002).ok
    held = talos.reference()
    assert np.linalg.norm(held.v) > 1e-3  # it was moving
    for _ in range(3):
        result = talos.update(0.002)
        assert not result.ok and "infeasible" in result.fault and "holding" in result.fault
        reference = talos.reference()
        assert np.array_equal(reference.q, held.q) and np.array_equal(reference.tau, held.tau)
        assert np.all(reference.v == 0.0)
        assert checker.check(reference.q, reference.tau, talos.contact_samples()).feasible
    assert talos.consecutive_failures == 3
    result = talos.update(0.002)
    assert result.ok and talos.fault is None
    assert not np.array_equal(talos.reference().q, held.q)


def test_an_exception_inside_the_step_is_caught_and_held(talos):
    talos.seiko.q[7] = np.nan  # corrupt the model state: Pinocchio produces NaNs, the QP fails
    result = talos.update(0.002)
    assert not result.ok and result.fault


def test_without_the_equilibrium_constraints_the_same_command_is_infeasible(talos_preset, talos_robot):
    """Plain IK (no balance, torque, limit or contact constraints) breaks the limits."""
    talos = Retargeter(talos_preset, robot=talos_robot)
    assert talos.reset()
    talos.seiko.set_plain_ik(True)
    start, _ = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + np.array([1.0, 0.3, 0.3]))
    checker = FeasibilityChecker(talos_robot)
    violated = False
    for _ in range(3000):
        talos.update(0.002)
        violated |= not checker.check(talos.seiko.q, talos.seiko.tau, talos.contact_samples()).feasible
    assert violated


def test_joints_slow_down_into_their_limits_instead_of_stopping_dead(talos):
    """A reach straight up drives the shoulder into its limits: the approach is smooth."""
    start, rotation = talos.effector_pose("left_hand")
    talos.set_pose_target("left_hand", start + np.array([0.0, 0.0, 0.8]), rotation)
    velocities = []
    for _ in range(6000):
        assert talos.update(0.002).ok
        velocities.append(talos.seiko.v[6:].copy())
    assert any(name.startswith("position/arm_left") for name in talos.active_constraints())
    acceleration = np.abs(np.diff(np.array(velocities)[1000:], axis=0)) / 0.002
    # Without the barrier the shoulder stops from 0.14 rad/s in one 2 ms tick (~70 rad/s²).
    assert acceleration.max() < 30.0


@pytest.mark.parametrize("value", [np.nan, np.inf])
@pytest.mark.parametrize("part", ["q", "v", "tau", "base_wrench", "contact wrench"])
def test_state_is_finite_sees_a_bad_number_in_every_part(talos, part, value):
    seiko = talos.seiko
    assert seiko.state_is_finite()
    array = seiko.contacts[-1].wrench if part == "contact wrench" else getattr(seiko, part)
    kept = array[-1]
    array[-1] = value
    assert not seiko.state_is_finite()
    array[-1] = kept
    assert seiko.state_is_finite()


class OverflowingSolver:
    """A real DAQP backend whose solutions are scaled by 1e200 once armed: finite numbers whose
    state overflows (fault injection for the check after the integration)."""

    name = "overflowing"

    def __init__(self) -> None:
        self.inner = make_solver("daqp")
        self.armed = False

    def reset(self) -> None:
        self.inner.reset()

    def solve(self, problem) -> QPSolution:
        solution = self.inner.solve(problem)
        if self.armed:
            solution.x = solution.x * 1e200 + 1e200
        return solution


@pytest.mark.filterwarnings("ignore:overflow encountered")
def test_a_step_whose_state_is_not_finite_is_refused_and_the_state_restored(talos_preset, talos_robot):
    solver = OverflowingSolver()
    talos = Retargeter(talos_preset, robot=talos_robot, solver=solver)
    assert talos.reset()
    for _ in range(5):
        assert talos.update(0.002).ok
    before = talos.reference()
    solver.armed = True
    result = talos.update(0.002)
    assert not result.ok and "non-finite state" in result.fault
    after = talos.reference()
    assert np.array_equal(after.q, before.q) and np.array_equal(after.tau, before.tau)
    assert talos.seiko.state_is_finite()
    solver.armed = False
    assert talos.update(0.002).ok
