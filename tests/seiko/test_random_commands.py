"""Property: no sequence of operator commands makes the reference infeasible or raises."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from seiko.feasibility import FeasibilityChecker
from seiko.retargeter import Retargeter

DT = 0.002
EFFECTORS = ["left_foot", "right_foot", "left_hand", "right_hand"]

offset = st.tuples(*[st.floats(-1.2, 1.2)] * 3)
pose = st.tuples(st.just("pose"), st.sampled_from(EFFECTORS), offset)
velocity = st.tuples(st.just("velocity"), st.sampled_from(EFFECTORS), st.tuples(*[st.floats(-2.0, 2.0)] * 3))
contact = st.tuples(
    st.just("contact"), st.sampled_from(EFFECTORS), st.sampled_from(["enable", "disable", "push_on", "push_off"])
)
push = st.tuples(st.just("force"), st.sampled_from(EFFECTORS), st.floats(-50.0, 50.0))
command = st.tuples(st.integers(1, 400), st.one_of(pose, velocity, contact, push))


@settings(
    max_examples=25, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(st.lists(command, min_size=1, max_size=8))
def test_random_command_sequences_stay_feasible(talos_preset, talos_robot, commands):
    talos = Retargeter(talos_preset, robot=talos_robot, fade_in=0.2)
    assert talos.reset()
    checker = FeasibilityChecker(talos_robot, com_margin=talos_preset.support.com_margin)
    for steps, (kind, name, value) in commands:
        if kind == "pose":
            position, _ = talos.effector_pose(name)
            talos.set_pose_target(name, position + np.array(value))
        elif kind == "contact":
            talos.request_contact(name, value)  # refusals are fine; exceptions are not
        for _ in range(steps):
            if kind == "velocity":
                talos.set_velocity_command(name, np.array(value))
            elif kind == "force":
                talos.set_normal_force_velocity(name, value)
            result = talos.update(DT)
            assert result.ok, result.fault
            report = checker.check(talos.seiko.q, talos.seiko.tau, talos.contact_samples())
            assert report.feasible, f"after {commands}: {report.summary()}"
