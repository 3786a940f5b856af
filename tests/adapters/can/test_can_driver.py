"""CanJointDriver against emulated actuators on python-can virtual buses.

Assertions are on behaviour (tracking, modes, frames on the bus), never on timing;
achieved loop rates are printed.
"""

from __future__ import annotations

import json
import math
import time

import can
import numpy as np
import pytest
from can_testlib import SMALL_MIT_MAP, Sniffer, assert_tracks, track
from harness import wait_until

from seiko.adapters.can import mit, odrive
from seiko.adapters.can.driver import CanJointDriver, DriverMode, JointMode
from seiko.adapters.can.emulator import MotorEmulator
from seiko.adapters.can.joint_map import ChannelConfig, loads_joint_map
from seiko.adapters.can.link import LinkState


def mode_of(driver: CanJointDriver, name: str) -> JointMode:
    return next(j for j in driver.status().joints if j.name == name).mode


def joint_status(driver: CanJointDriver, name: str):
    return next(j for j in driver.status().joints if j.name == name)


def record_what_it_sends(driver: CanJointDriver, sniffer: Sniffer, ticks: int) -> None:
    """Let the driver's loop run ``ticks`` more ticks (to send anything more it would), then
    have the sniffer record every frame sent so far."""
    start = driver.status().timing.ticks
    assert wait_until(lambda: driver.status().timing.ticks >= start + ticks, 5.0)
    sniffer.flush()


def small_rig(prefix: str, **driver_settings: float):
    """Two MIT joints (Damiao with a 2:1 reversed transmission, AK) at 500 Hz, plus a bus sniffer."""
    jm = loads_joint_map(SMALL_MIT_MAP).with_buses("virtual", prefix).with_driver(**driver_settings)
    emu = MotorEmulator(jm)
    emu.start()
    sniffer = Sniffer(prefix + "can0")
    driver = CanJointDriver(jm)
    driver.start()
    yield driver, emu, sniffer, jm
    driver.stop()
    sniffer.close()
    emu.stop()


@pytest.fixture
def small(prefix):
    yield from small_rig(prefix)


@pytest.fixture
def patient(prefix):
    """The small rig with watchdogs of a second: for tests about what is sent while commanding,
    which a stall of this process (110 ms in CI run 262, the emulator's threads stalled too)
    would otherwise turn into a test of the watchdog."""
    yield from small_rig(prefix, command_timeout=1.0, reply_timeout=1.0, damping_timeout=1.0)


def test_twelve_joints_track_a_sine(quadruped):
    """At 500 Hz: the map's 1 kHz is more than this VM's Python delivers with the twelve emulated
    motors in the same process (about 550 Hz on a quiet machine), and a loop that never sleeps
    starves the emulator's threads, whose late replies then show as tracking errors."""
    quadruped = quadruped.with_driver(rate_hz=500.0)
    emu = MotorEmulator(quadruped)
    emu.start()
    try:
        with CanJointDriver(quadruped) as driver:
            assert driver.enable()
            lo = np.array([j.position_limits[0] for j in quadruped.joints])
            hi = np.array([j.position_limits[1] for j in quadruped.joints])
            center = np.clip(np.zeros(12), lo + 0.3, hi - 0.3)  # start: calves rest at their lower stop
            start = driver.state().positions
            # move to the centre (the driver slews), then track a 1 Hz, 0.2 rad sine
            t0 = time.monotonic()
            while time.monotonic() - t0 < 0.6:
                driver.command(center)
                time.sleep(0.002)
            errors = track(driver, center, amp=0.2, freq=1.0, seconds=2.0)
            status = driver.status()
            timing = status.timing
            print(
                f"\n12 joints, virtual bus: {timing.rate_hz:.0f} Hz achieved (target 500), "
                f"period median {timing.period_median * 1e3:.3f} ms, p99 {timing.period_p99 * 1e3:.3f} ms, "
                f"overruns {timing.overruns}/{timing.ticks}; tracking error median {np.median(errors):.4f}, max {errors.max():.4f} rad"
            )
            assert np.abs(start[[2, 5, 8, 11]] - (-2.7227)).max() < 1e-3  # calves start at the offset
            assert_tracks(errors, driver.joint_names)
            assert status.mode == DriverMode.ENABLED and status.faults == {}
            # Joint space vs motor space: the emulated shaft is at g * d * (q - q0). Compared at
            # rest: a moving shaft is ahead of its last reply by as long as the machine delays it.
            last = [driver.state().positions]

            def at_rest() -> bool:
                driver.command(center)
                now = driver.state().positions
                moved, last[0] = np.abs(now - last[0]).max(), now
                return moved < 1e-4 and np.abs(now - center).max() < 0.01

            assert wait_until(at_rest, timeout=10.0, period=0.05), np.abs(last[0] - center).round(4)
            state = driver.state()
            for spec, q in zip(quadruped.joints, state.positions):
                motor = emu.motors[spec.name]
                assert motor.position == pytest.approx(spec.transmission.position_to_motor(q), abs=0.02)
            assert np.isfinite(state.stamps).all() and np.isfinite(state.torques).all()
    finally:
        emu.stop()


def test_commands_are_clamped_and_slew_limited(patient):
    driver, emu, sniffer, jm = patient
    assert driver.enable()
    dm = jm.joints[0]  # limits [-1, 1] rad, 10 rad/s, 500 Hz -> 0.02 rad per tick
    since = time.time()

    def command_for(seconds: float, **kw) -> None:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            driver.command([5.0, -9.0], **kw)  # far beyond the position limits
            time.sleep(0.002)

    command_for(0.4)
    assert driver.state().positions[0] == pytest.approx(1.0, abs=0.01)
    assert driver.state().positions[1] == pytest.approx(-2.0, abs=0.01)
    command_for(0.3, torques=[100.0, -100.0])  # and beyond the torque limits
    status = driver.status()
    assert status.mode == DriverMode.ENABLED and not status.faults, (
        f"commanding was interrupted: {status.reason}, {status.faults}"
    )
    sniffer.flush()
    frames = [m for _, m in sniffer.snapshot(0x01, since) if mit.special_code(bytes(m.data)) is None]
    sent = [mit.unpack_command(bytes(m.data), dm.ranges) for m in frames]
    q = np.array([dm.transmission.position_to_joint(c.position) for c in sent])
    tau = np.array([dm.transmission.torque_to_joint(c.torque) for c in sent])
    res_q = dm.ranges.resolution().position / dm.transmission.gear_ratio
    assert q.max() == pytest.approx(1.0, abs=2 * res_q)  # clamped at the upper limit ...
    assert q.max() <= 1.0 + 2 * res_q
    assert np.abs(np.diff(q)).max() <= 0.02 + 2 * res_q  # ... and approached at <= 10 rad/s per tick
    assert tau.max() <= 15.0 + 0.02 and tau.max() > 14.9  # torque clamped to torque_limit
    assert np.abs(np.diff(tau)).max() <= dm.max_torque_rate / 500 + 0.02  # and slewed


def test_enable_zero_disable_sequences_on_the_wire(small):
    driver, emu, sniffer, _ = small
    emu.motors["dm"].position = 0.7  # shaft somewhere; zeroing must make it 0
    driver.set_zero()
    assert wait_until(lambda: emu.motors["dm"].position == 0.0 and emu.motors["ak"].position == 0.0, 1.0)
    since = time.time()
    assert driver.enable()
    sniffer.flush()
    codes = [mit.special_code(bytes(m.data)) for _, m in sniffer.snapshot(0x01, since)]
    assert codes[:2] == [mit.CLEAR_ERROR, mit.ENABLE]  # Damiao: clear error, then enable
    assert mit.special_code(bytes(sniffer.snapshot(0x02, since)[0][1].data)) == mit.ENABLE  # AK: no clear frame
    assert emu.motors["dm"].enabled and emu.motors["ak"].enabled
    assert [j.mode for j in driver.status().joints] == [JointMode.ACTIVE, JointMode.ACTIVE]
    with pytest.raises(RuntimeError, match="DISABLED"):
        driver.set_zero()
    # zero position (joint) of "dm" is its offset, 0.3 rad
    assert driver.state().positions[0] == pytest.approx(0.3, abs=1e-3)
    since = time.time()
    driver.disable()
    assert wait_until(lambda: not emu.motors["dm"].enabled and not emu.motors["ak"].enabled, 1.0)
    record_what_it_sends(driver, sniffer, ticks=25)
    after = [mit.special_code(bytes(m.data)) for _, m in sniffer.snapshot(0x01, since)]
    assert after[after.index(mit.DISABLE) :] == [mit.DISABLE] * 3  # repeated, then silence
    assert driver.status().mode == DriverMode.DISABLED


def test_reply_timeout_faults_one_joint_and_it_recovers(small):
    driver, emu, _, _ = small
    assert driver.enable()
    hold = driver.state().positions

    def keep_commanding(seconds: float, until=None) -> bool:
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            driver.command(hold)
            if until is not None and until():
                return True
            time.sleep(0.002)
        return until is None

    emu.mute("ak")
    assert keep_commanding(1.0, until=lambda: mode_of(driver, "ak") == JointMode.FAULT)
    st = joint_status(driver, "ak")
    assert "no feedback" in st.fault and not st.latched
    assert mode_of(driver, "dm") == JointMode.ACTIVE  # only that joint
    ticks = driver.status().timing.ticks
    keep_commanding(0.1)
    assert driver.status().timing.ticks > ticks  # the loop keeps running
    emu.mute("ak", muted=False)
    assert keep_commanding(1.0, until=lambda: mode_of(driver, "ak") == JointMode.ACTIVE)
    assert joint_status(driver, "ak").recoveries >= 1


def test_watchdog_damping_then_disable(small):
    driver, emu, sniffer, jm = small
    assert driver.enable()
    hold = driver.state().positions
    t0 = time.monotonic()
    while time.monotonic() - t0 < 0.2:
        driver.command(hold)
        time.sleep(0.002)
    last_command = time.time()
    assert wait_until(lambda: driver.status().mode == DriverMode.DAMPING, 1.0)
    damping_seen = time.time()
    assert "watchdog" in driver.status().reason
    assert wait_until(lambda: driver.status().mode == DriverMode.DISABLED, 2.0)
    assert "watchdog" in driver.status().reason
    assert wait_until(lambda: not emu.motors["dm"].enabled and not emu.motors["ak"].enabled, 0.5)
    record_what_it_sends(driver, sniffer, ticks=25)

    dm = jm.joints[0]
    frames = [(t, m) for t, m in sniffer.snapshot(0x01, last_command)]
    commands = [
        (t, mit.unpack_command(bytes(m.data), dm.ranges)) for t, m in frames if mit.special_code(bytes(m.data)) is None
    ]
    damping = [c for t, c in commands if t > damping_seen]
    assert len(damping) > 20
    for c in damping:  # kp field 0, kd = damping_kd / g^2 = 0.15, zero torque and velocity
        assert c.kp == 0.0
        assert c.kd == pytest.approx(0.6 / 4, abs=dm.ranges.resolution().kd)
        assert abs(c.torque) <= dm.ranges.resolution().torque
        assert abs(c.velocity) <= dm.ranges.resolution().velocity
    stiff = [c for t, c in commands if t < last_command + 0.05]
    assert stiff and all(c.kp > 0 for c in stiff)
    specials = [mit.special_code(bytes(m.data)) for _, m in frames]
    assert specials[-3:] == [mit.DISABLE] * 3 and specials.count(mit.DISABLE) == 3


def test_fresh_command_during_damping_resumes(small):
    driver, _, _, _ = small
    assert driver.enable()
    hold = driver.state().positions
    assert wait_until(lambda: driver.status().mode == DriverMode.DAMPING, 1.0)
    driver.command(hold)
    assert wait_until(lambda: driver.status().mode == DriverMode.ENABLED, 0.5)
    assert driver.status().reason == "commands resumed"


def test_actuator_error_latches_until_clear_faults(small):
    driver, emu, _, _ = small
    assert driver.enable()
    hold = driver.state().positions

    def command_until(pred, seconds=1.0):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            driver.command(hold)
            if pred():
                return True
            time.sleep(0.002)
        return False

    emu.inject_error("dm", 0xA)  # Damiao over-current: reported in the status nibble
    assert command_until(lambda: mode_of(driver, "dm") == JointMode.FAULT)
    st = joint_status(driver, "dm")
    assert st.latched and st.error_code == 0xA and "0xa" in st.fault
    assert not command_until(lambda: mode_of(driver, "dm") != JointMode.FAULT, 0.3)  # stays latched
    driver.clear_faults()
    assert command_until(lambda: mode_of(driver, "dm") == JointMode.ACTIVE)
    assert emu.motors["dm"].enabled and emu.motors["dm"].error == 0


def test_enable_with_a_persisting_actuator_error_fails_and_latches(small):
    driver, emu, _, _ = small
    emu.inject_error("dm", 0x9, sticky=True)  # under-voltage that clear-error cannot fix
    assert not driver.enable()
    st = joint_status(driver, "dm")
    assert st.mode == JointMode.FAULT and st.latched and st.error_code == 0x9
    assert mode_of(driver, "ak") == JointMode.ACTIVE
    emu.inject_error("dm", 0)  # the supply is back
    driver.clear_faults()
    hold = driver.state().positions
    t0 = time.monotonic()
    while mode_of(driver, "dm") != JointMode.ACTIVE and time.monotonic() - t0 < 1.0:
        driver.command(hold)
        time.sleep(0.002)
    assert mode_of(driver, "dm") == JointMode.ACTIVE


def test_bus_off_restart_recovers_and_re_enables(quadruped):
    emu = MotorEmulator(quadruped)
    emu.start()
    try:
        with CanJointDriver(quadruped) as driver:
            assert driver.enable()
            hold = driver.state().positions

            def command_until(pred, seconds):
                t0 = time.monotonic()
                while time.monotonic() - t0 < seconds:
                    driver.command(hold)
                    if pred():
                        return True
                    time.sleep(0.002)
                return False

            emu.bus_off("can1", duration=0.3)  # FR leg
            assert command_until(lambda: driver.status().buses[1].state == LinkState.BUS_OFF, 1.0)
            assert command_until(lambda: mode_of(driver, "FR_thigh_joint") == JointMode.FAULT, 1.0)
            assert not emu.motors["FR_thigh_joint"].enabled  # the motors lost power
            assert mode_of(driver, "FL_thigh_joint") == JointMode.ACTIVE  # other buses unaffected
            ok = lambda: driver.status().buses[1].state == LinkState.OK and all(  # noqa: E731
                j.mode == JointMode.ACTIVE for j in driver.status().joints
            )
            assert command_until(ok, 2.0)
            bus = driver.status().buses[1]
            assert bus.bus_offs == 1 and bus.reopens == 0  # the restart frame was enough
            assert all(emu.motors[n].enabled for n in ("FR_hip_joint", "FR_thigh_joint", "FR_calf_joint"))
            assert joint_status(driver, "FR_calf_joint").recoveries >= 1
            lo = np.array([j.position_limits[0] for j in quadruped.joints])
            center = np.maximum(hold, lo + 0.15)  # calves rest on their lower limit
            assert_tracks(track(driver, center, amp=0.1, freq=1.0, seconds=1.0, settle=0.3), driver.joint_names)
    finally:
        emu.stop()


def test_bus_off_without_restart_reopens_the_bus(small):
    driver, emu, _, _ = small
    assert driver.enable()
    hold = driver.state().positions
    emu.bus_off("can0", duration=0.2, restarted=False)
    t0 = time.monotonic()
    while time.monotonic() - t0 < 3.0:
        driver.command(hold)
        st = driver.status()
        if st.buses[0].reopens and all(j.mode == JointMode.ACTIVE for j in st.joints):
            break
        time.sleep(0.002)
    st = driver.status()
    assert st.buses[0].bus_offs == 1 and st.buses[0].reopens == 1
    assert [j.mode for j in st.joints] == [JointMode.ACTIVE] * 2
    assert emu.motors["dm"].enabled and emu.motors["ak"].enabled


def test_failing_adapter_is_reopened_with_backoff(prefix):
    """The interface dies (sends raise CanError) and cannot be re-opened for a while."""
    jm = loads_joint_map(SMALL_MIT_MAP).with_buses("virtual", prefix)
    opened: list[can.BusABC] = []
    attempts = {"n": 0, "broken": False}

    def factory(cfg: ChannelConfig) -> can.BusABC:
        attempts["n"] += 1
        if attempts["broken"]:
            raise can.CanInitializationError("adapter unplugged")
        opened.append(cfg.open())
        return opened[-1]

    with MotorEmulator(jm) as emu, CanJointDriver(jm, bus_factory=factory) as driver:
        assert driver.enable()
        hold = driver.state().positions
        attempts["broken"] = True
        opened[-1].shutdown()  # from now on send/recv raise CanOperationError
        t0 = time.monotonic()
        while time.monotonic() - t0 < 0.6:
            driver.command(hold)
            time.sleep(0.002)
        st = driver.status()
        assert st.buses[0].state == LinkState.REOPENING
        assert "adapter unplugged" in st.buses[0].last_error and st.buses[0].io_errors >= 3
        assert all(j.mode == JointMode.FAULT for j in st.joints)
        tries = attempts["n"]
        assert 3 <= tries <= 8  # backoff 50, 100, 200, 400 ms ... not a retry every tick
        attempts["broken"] = False
        ok = False
        t0 = time.monotonic()
        while not ok and time.monotonic() - t0 < 3.0:
            driver.command(hold)
            st = driver.status()
            ok = st.buses[0].state == LinkState.OK and all(j.mode == JointMode.ACTIVE for j in st.joints)
            time.sleep(0.002)
        assert ok and st.buses[0].reopens == 1
        assert emu.motors["dm"].enabled


def test_odrive_leg_tracks_then_damps_then_idles(odrive_leg):
    jm = odrive_leg.with_driver(command_timeout=0.1, damping_timeout=0.3)
    with MotorEmulator(jm) as emu, CanJointDriver(jm) as driver:
        assert driver.enable()
        hip, knee = emu.motors["hip_pitch_joint"], emu.motors["knee_joint"]
        assert hip.axis_state == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL
        errors = track(driver, np.array([0.0, 1.2]), amp=0.4, freq=0.5, seconds=2.0)
        timing = driver.status().timing
        print(f"\n2 ODrive joints, virtual bus: {timing.rate_hz:.0f} Hz (target 500), max error {errors.max():.4f} rad")
        assert_tracks(errors, driver.joint_names)
        # cascade gains on the axis: pos_gain = kp/kd, vel_gain = 2 pi kd / g^2 (kp 40, kd 1.5, g 9)
        assert hip.pos_gain == pytest.approx(40 / 1.5, rel=1e-6)
        assert hip.vel_gain == pytest.approx(2 * math.pi * 1.5 / 81, rel=1e-6)
        assert wait_until(lambda: driver.status().mode == DriverMode.DAMPING, 1.0)
        assert wait_until(lambda: hip.pos_gain == 0.0, 0.5)  # damping: no stiffness, kd = damping_kd
        assert knee.vel_gain == pytest.approx(2 * math.pi * 1.5 / 81, rel=1e-6)
        assert wait_until(lambda: driver.status().mode == DriverMode.DISABLED, 1.0)
        assert wait_until(lambda: hip.axis_state == knee.axis_state == odrive.AXIS_STATE_IDLE, 0.5)


def test_odrive_heartbeat_error_latches_and_estop(odrive_leg):
    with MotorEmulator(odrive_leg) as emu, CanJointDriver(odrive_leg) as driver:
        assert driver.enable()
        hold = driver.state().positions
        emu.inject_error("knee_joint", 0x1000)  # CURRENT_LIMIT_VIOLATION

        def command_until(pred, seconds=1.0):
            t0 = time.monotonic()
            while time.monotonic() - t0 < seconds:
                driver.command(hold)
                if pred():
                    return True
                time.sleep(0.002)
            return False

        assert command_until(lambda: joint_status(driver, "knee_joint").latched)
        assert joint_status(driver, "knee_joint").error_code == 0x1000
        assert mode_of(driver, "hip_pitch_joint") == JointMode.ACTIVE
        driver.clear_faults()
        assert command_until(lambda: mode_of(driver, "knee_joint") == JointMode.ACTIVE)
        driver.estop()
        assert wait_until(lambda: emu.motors["hip_pitch_joint"].error & odrive.ERROR_ESTOP_REQUESTED, 1.0)
        assert driver.status().mode == DriverMode.DISABLED and driver.status().reason == "emergency stop"


def test_command_validation(small):
    driver, _, _, _ = small
    with pytest.raises(ValueError, match="expected 2 values"):
        driver.command([0.0])
    with pytest.raises(ValueError, match="non-finite"):
        driver.command([0.0, math.nan])
    with pytest.raises(ValueError, match="gains must be >= 0"):
        driver.command([0.0, 0.0], kp=[-1.0, 0.0])
    with pytest.raises(ValueError, match="unknown joints"):
        driver.set_zero(["nope"])


def test_odrive_rejects_stiffness_without_damping(odrive_leg):
    driver = CanJointDriver(odrive_leg)
    with pytest.raises(ValueError, match="ODrive joints need kd > 0"):
        driver.command([0.0, 0.0], kp=[10.0, 10.0], kd=[0.0, 1.0])


def test_status_as_dict_is_json(small):
    driver, _, _, _ = small
    assert driver.enable()
    d = driver.status().as_dict()
    text = json.dumps(d)
    assert '"mode": "enabled"' in text and d["joints"][0]["mode"] == "active"
    assert d["buses"][0]["state"] == "ok"
