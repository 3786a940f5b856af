"""The independent feasibility check flags each kind of violation."""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from seiko.feasibility import FeasibilityChecker


def samples(talos):
    return talos.contact_samples()


def test_the_reset_state_is_feasible(talos):
    report = FeasibilityChecker(talos.robot).check(talos.seiko.q, talos.seiko.tau, samples(talos))
    assert report.feasible and not report.violations
    assert [c.name for c in report.contacts] == ["left_foot", "right_foot"]


def test_each_violation_is_reported(talos):
    checker = FeasibilityChecker(talos.robot)
    q, tau = talos.seiko.q.copy(), talos.seiko.tau.copy()
    base = samples(talos)

    def check(q=q, tau=tau, contacts=base):
        return checker.check(q, tau, contacts)

    # A wrench that no longer balances gravity.
    lighter = [dataclasses.replace(base[0], wrench=base[0].wrench * 0.9), base[1]]
    assert any("base equilibrium" in v for v in check(contacts=lighter).violations)
    # Torque above the enforced limit.
    over = tau.copy()
    over[3] = talos.robot.limits.torque[3] * 1.01
    assert any("torque" in v for v in check(tau=over).violations)
    # A joint outside its limits.
    out = q.copy()
    out[7 + 3] = talos.robot.limits.position_upper[3] + 0.01
    assert any("outside its limits" in v for v in check(q=out).violations)
    # Slipping, tilting and pulling.
    for change, what in (
        ([300.0, 0, 0, 0, 0, 0], "Coulomb's cone"),
        ([0, 0, 0, 0, -30.0, 0], "wrench cone"),
        ([0, 0, -1000.0, 0, 0, 0], "pulling"),
    ):
        bad = [dataclasses.replace(base[0], wrench=base[0].wrench + np.array(change)), base[1]]
        assert any(what in v for v in check(contacts=bad).violations), change
    # A contact that moved from where it was made.
    moved = [dataclasses.replace(base[0], target_position=base[0].target_position + [0.0, 0.0, 0.01]), base[1]]
    assert any("contact moved" in v for v in check(contacts=moved).violations)
    turned = [dataclasses.replace(base[0], target_rotation=pin.rpy.rpyToMatrix(0.0, 0.0, 0.1)), base[1]]
    assert any("contact rotated" in v for v in check(contacts=turned).violations)
    # Malformed input.
    nan = q.copy()
    nan[0] = np.nan
    assert check(q=nan).violations == ["malformed q or tau"]
    assert not check(tau=tau[:-1]).feasible
    # Infinities of both signs, whose sum is NaN, and one alone: malformed as well.
    both = tau.copy()
    both[0], both[1] = np.inf, -np.inf
    assert check(tau=both).violations == ["malformed q or tau"]
    infinite = q.copy()
    infinite[8] = -np.inf
    assert check(q=infinite).violations == ["malformed q or tau"]


def test_friction_is_checked_on_coulombs_cone_with_the_safety_factor(talos):
    """A force in a corner of the circumscribed pyramid (|f_x| = |f_y| = μ f_n) is √2 μ f_n: a
    slip that a per-axis check cannot see. The check bounds ‖f_t‖ by safety · μ · f_n."""
    checker = FeasibilityChecker(talos.robot)
    base = samples(talos)
    spec, fn = base[0].spec, base[0].wrench[2]
    mu_c = spec.coulomb_friction
    assert mu_c == spec.friction_safety * spec.friction < spec.friction

    def with_tangential(fx, fy):
        wrench = base[0].wrench.copy()
        wrench[:2] = fx, fy
        return checker.check(talos.seiko.q, talos.seiko.tau, [dataclasses.replace(base[0], wrench=wrench), base[1]])

    corner = spec.friction * fn * 0.99
    assert any("Coulomb's cone" in v for v in with_tangential(corner, corner).violations)
    # Inside μ but outside the safety factor's share of it.
    along = 0.5 * (mu_c + spec.friction) * fn
    assert any("Coulomb's cone" in v for v in with_tangential(along, 0.0).violations)
    inside = with_tangential(0.7 * mu_c * fn, 0.7 * mu_c * fn)  # ‖f_t‖ = 0.99 μ_c f_n
    assert not any("Coulomb" in v for v in inside.violations)
    assert inside.contacts[0].friction_ratio == pytest.approx(np.hypot(0.7, 0.7))


def test_the_centre_of_mass_is_checked_over_the_support_as_made(talos):
    """The polygon follows the contacts: feet said to be made 30 cm ahead leave the CoM behind
    their support (and moved); said where they are again, the check passes again."""
    checker = FeasibilityChecker(talos.robot, com_margin=talos.preset.support.com_margin)
    q, tau, base = talos.seiko.q, talos.seiko.tau, samples(talos)
    assert checker.check(q, tau, base).com_margin > talos.preset.support.com_margin
    ahead = [dataclasses.replace(s, target_position=s.target_position + [0.3, 0.0, 0.0]) for s in base]
    report = checker.check(q, tau, ahead)
    assert report.com_margin < 0.0
    assert any("centre of mass" in v for v in report.violations)
    assert checker.check(q, tau, base).feasible


def test_a_malformed_contact_sample_is_infeasible_not_an_exception(talos):
    """A wrench of the wrong size for its contact, or with a NaN, or a non-finite target: the
    check says so in its verdict (the robot service then holds), it does not raise."""
    checker = FeasibilityChecker(talos.robot)
    q, tau = talos.seiko.q, talos.seiko.tau
    base = samples(talos)
    bad_wrench = base[0].wrench.copy()
    bad_wrench[2] = np.nan
    for sample in (
        dataclasses.replace(base[0], wrench=base[0].wrench[:3]),
        dataclasses.replace(base[0], wrench=bad_wrench),
        dataclasses.replace(base[0], target_position=np.array([0.0, np.inf, 0.0])),
    ):
        report = checker.check(q, tau, [sample, base[1]])
        assert not report.feasible
        assert report.violations[0].startswith("malformed contact left_foot:"), report.violations
    # and the next, well-formed check is not affected by the refused one
    assert checker.check(q, tau, base).feasible
