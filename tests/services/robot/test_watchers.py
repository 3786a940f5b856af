"""The robot service's change-only log lines: the watchers alone (times passed in), then the
service logging them (in-process, on a real Zenoh session on loopback)."""

from __future__ import annotations

import logging
import time

import numpy as np
import pytest
from harness import wait_until

from seiko.contact import ContactPhase
from seiko.protocol import JointState, Keys, Kind, Sequencer
from seiko.services.robot.service import RobotService
from seiko.services.robot.watchers import ContactPhases, JointStateWatch, OverrunBursts

DT = 0.002
D, EG, E, DG = ContactPhase.DISABLED, ContactPhase.ENABLING, ContactPhase.ENABLED, ContactPhase.DISABLING


# --- the watchers ---------------------------------------------------------------------------------


def test_contact_phases_say_each_change_once_and_not_where_they_start():
    phases = ContactPhases()
    assert phases.update({"left_hand": D, "left_foot": E}) == []
    assert phases.update({"left_hand": EG, "left_foot": E}) == ["left_hand: contact enabling"]
    assert phases.update({"left_hand": EG, "left_foot": E}) == []
    assert phases.update({"left_hand": E, "left_foot": DG}) == ["left_hand: contact enabled", "left_foot: contact releasing"]
    assert phases.update({"left_hand": E, "left_foot": EG}) == ["left_foot: release timed out: contact kept"]
    assert phases.update({"left_hand": DG, "left_foot": EG}) == ["left_hand: contact releasing"]
    assert phases.update({"left_hand": D, "left_foot": EG}) == ["left_hand: contact released"]
    # A jump the state machine does not make is still told, plainly.
    assert phases.update({"left_hand": E, "left_foot": EG}) == ["left_hand: contact disabled -> enabled"]


def test_joint_states_lost_once_and_back_once():
    watch = JointStateWatch(timeout=0.5)
    assert watch.check(100.0) is None  # none yet: nothing to lose
    assert watch.arrived(0.0, "adapter/sim") == "joint states from adapter/sim arriving"
    assert watch.arrived(0.002, "adapter/sim") is None
    assert watch.check(0.4) is None
    lost = watch.check(0.6)
    assert lost is not None and lost.startswith("no joint state from adapter/sim for 500 ms")
    assert watch.check(0.7) is None and watch.check(5.0) is None  # said once
    assert watch.arrived(2.002, "adapter/sim") == "joint states from adapter/sim back after 2.0 s"
    assert watch.arrived(2.004, "adapter/sim") is None and watch.check(2.1) is None


def test_an_overrun_burst_is_one_line_once_the_loop_keeps_time_again():
    bursts = OverrunBursts(period=0.002, quiet=1.0, interval=5.0)
    assert bursts.update(10.0, 0, 0.002) is None
    lines = [bursts.update(10.0 + 0.002 * i, i, 0.004 + 0.001 * (i == 7)) for i in range(1, 11)]  # ten late ticks
    assert lines == [None] * 10
    assert bursts.update(10.5, 10, 0.002) is None  # not quiet for long enough yet
    assert bursts.update(11.1, 10, 0.002) == "overruns: 10 late ticks in 0.0 s, worst period 5.0 ms (nominal 2.0 ms)"
    assert bursts.update(30.0, 10, 0.002) is None  # nothing new: nothing to say


def test_overrun_lines_are_at_least_an_interval_apart():
    bursts = OverrunBursts(period=0.002, quiet=1.0, interval=5.0)
    assert bursts.update(0.0, 1, 0.003) is None
    assert bursts.update(1.0, 1, 0.002) == "overrun: 1 late tick, period 3.0 ms (nominal 2.0 ms)"
    # Two more bursts within the interval: counted into one line, once the interval is over.
    assert bursts.update(2.0, 3, 0.010) is None and bursts.update(3.5, 4, 0.004) is None
    assert bursts.update(5.9, 4, 0.002) is None
    assert bursts.update(6.0, 4, 0.002) == "overruns: 3 late ticks in 1.5 s, worst period 10.0 ms (nominal 2.0 ms)"


def test_overruns_that_never_stop_make_one_line_per_interval():
    bursts = OverrunBursts(period=0.002, quiet=1.0, interval=5.0)
    lines = [line for i in range(1, 21_001) if (line := bursts.update(i * 0.001, i, 0.004))]  # 21 s, every tick late
    assert len(lines) == 4 and all(line.startswith("overruns: ") for line in lines)


# --- the service logs them ------------------------------------------------------------------------


def robot_lines(caplog: pytest.LogCaptureFixture) -> list[str]:
    return [record.getMessage() for record in caplog.records if record.name == "seiko.robot"]


def tick_until(service: RobotService, done, ticks: int = 5000) -> bool:
    for _ in range(ticks):
        service.tick(DT)
        if done():
            return True
    return False


def test_the_service_logs_a_contacts_phases(service: RobotService, caplog: pytest.LogCaptureFixture):
    caplog.set_level(logging.INFO, logger="seiko.robot")
    retargeter = service.retargeter
    assert retargeter.request_contact("left_hand", "enable") is None
    assert tick_until(service, lambda: retargeter.phase("left_hand") is E)
    assert retargeter.request_contact("left_hand", "disable") is None
    assert tick_until(service, lambda: retargeter.phase("left_hand") is D)
    lines = [line for line in robot_lines(caplog) if line.startswith("left_hand: ")]
    assert lines == ["left_hand: contact enabling", "left_hand: contact enabled",
                     "left_hand: contact releasing", "left_hand: contact released"]


def test_the_service_logs_joint_states_lost_and_back(service: RobotService, caplog: pytest.LogCaptureFixture):
    caplog.set_level(logging.INFO, logger="seiko.robot")
    robot = service.robot
    sequencer = Sequencer("adapter/test")
    publisher = service.session.declare_publisher(Keys("robot").joints_state)

    def measure() -> None:
        service.inbox.joint_state_arrived.clear()
        state = JointState(sequencer.header(Kind.JOINT_STATE), robot.q_default[robot.nq_base :], np.zeros(0), np.zeros(0))
        publisher.put(state.encode())
        assert wait_until(service.inbox.joint_state_arrived.is_set, 10.0)
        service.poll_joint_state()

    measure()
    service.log_loop_changes(time.perf_counter() + 1.0)  # a second without one
    measure()
    publisher.undeclare()
    lines = robot_lines(caplog)
    assert lines[0] == "joint states from adapter/test arriving"
    assert lines[1].startswith("no joint state from adapter/test for 500 ms")
    assert lines[2].startswith("joint states from adapter/test back after")
    assert len(lines) == 3


def test_the_service_logs_an_overrun_burst(service: RobotService, caplog: pytest.LogCaptureFixture):
    caplog.set_level(logging.INFO, logger="seiko.robot")
    now = time.perf_counter()
    service.loop.overruns += 3  # what three late ticks of the loop leave behind
    service.loop.record_period(0.0125)
    service.log_loop_changes(now)
    service.log_loop_changes(now + 1.5)
    assert robot_lines(caplog) == ["overruns: 3 late ticks in 0.0 s, worst period 12.5 ms (nominal 2.0 ms)"]
