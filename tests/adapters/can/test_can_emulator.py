"""The motor emulator answers frames like the firmware does (no driver involved)."""

from __future__ import annotations

import math
import struct
import time

import can
import pytest
from can_testlib import SMALL_MIT_MAP, DEPLOY
from harness import wait_until

from seiko.adapters.can import mit, odrive
from seiko.adapters.can.codec import MotorCommand
from seiko.adapters.can.emulator import MotorEmulator, MotorPhysics
from seiko.adapters.can.joint_map import load_joint_map, loads_joint_map

DM = mit.ACTUATORS["dm4310"].ranges


@pytest.fixture
def mit_rig(prefix):
    jm = loads_joint_map(SMALL_MIT_MAP).with_buses("virtual", prefix)
    emu = MotorEmulator(jm, physics=MotorPhysics(inertia=0.01, damping=0.05))
    emu.start()
    host = can.Bus(interface="virtual", channel=prefix + "can0")
    yield emu, host, jm
    host.shutdown()
    emu.stop()


def exchange(host: can.BusABC, arb_id: int, data: bytes, reply_id: int) -> can.Message:
    host.send(can.Message(arbitration_id=arb_id, data=data, is_extended_id=False, check=True))
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        msg = host.recv(timeout=0.2)
        if msg is not None and msg.arbitration_id == reply_id:
            return msg
    raise AssertionError("no reply")


def test_damiao_enable_track_disable_and_error(mit_rig):
    emu, host, _ = mit_rig
    codec = mit.MitCodec(0x01, DM, "damiao", 0x11)
    # disabled: a stiff command is ignored, the reply says disabled
    target = MotorCommand(1.0, 0.0, 5.0, 0.2, 0.0)
    reply = exchange(host, 0x01, mit.pack_command(target, DM), 0x11)
    assert reply.dlc == 8 and reply.data[0] == 0x01  # id 1, status 0 (disabled)
    time.sleep(0.2)
    reply = exchange(host, 0x01, mit.pack_command(target, DM), 0x11)
    assert abs(codec.decode(reply).position) < 1e-3
    # enabled: the shaft converges to the target (PD, no load)
    assert exchange(host, 0x01, codec.enable()[0].data, 0x11).data[0] == 0x11
    for _ in range(150):
        reply = exchange(host, 0x01, mit.pack_command(target, DM), 0x11)
        time.sleep(0.002)
    fb = codec.decode(reply)
    assert fb.enabled and fb.position == pytest.approx(1.0, abs=0.01)
    assert fb.temperature == 35.0
    # an injected over-current latches: disabled, nibble 0xA, FC alone does not clear it
    emu.inject_error("dm", 0xA)
    assert codec.decode(exchange(host, 0x01, codec.enable()[0].data, 0x11)).error_code == 0xA
    assert codec.decode(exchange(host, 0x01, codec.clear_errors()[0].data, 0x11)).error_code == 0
    assert codec.decode(exchange(host, 0x01, codec.enable()[0].data, 0x11)).enabled is True
    # set zero: the current position becomes 0
    exchange(host, 0x01, codec.disable()[0].data, 0x11)
    assert abs(codec.decode(exchange(host, 0x01, codec.set_zero()[0].data, 0x11)).position) < 1e-3
    # What it was sent, for the log at shutdown: 158 frames, among them three enables and one disable.
    motor = emu.motors["dm"]
    assert (motor.frames, motor.enables, motor.disables) == (158, 3, 1)
    assert motor.describe().startswith("disabled, error 0x0, position 0.0000 rad (motor), 158 frames of which 3 enable and 1 disable")


def test_cubemars_reply_and_mute(mit_rig):
    emu, host, _ = mit_rig
    reply = exchange(host, 0x02, mit.pack_command(MotorCommand(0, 0, 0, 0, 0), DM), 0x00)
    assert reply.dlc == 8 and reply.data[0] == 0x02 and reply.data[6] == 35 and reply.data[7] == 0
    emu.mute("ak")
    host.send(can.Message(arbitration_id=0x02, data=bytes(8), is_extended_id=False))
    assert host.recv(timeout=0.2) is None


def test_torque_saturates_at_the_actuator_limit(mit_rig):
    _, host, _ = mit_rig
    ak = mit.ACTUATORS["ak80_9"].ranges
    codec = mit.MitCodec(0x02, ak, "cubemars", 0x00)
    exchange(host, 0x02, codec.enable()[0].data, 0x00)
    # a huge position error with kp 500 would ask for 5000 Nm; the actuator gives t_max (18 Nm)
    exchange(host, 0x02, mit.pack_command(MotorCommand(10.0, 0.0, 500.0, 0.0, 0.0), ak), 0x00)
    time.sleep(0.01)
    fb = codec.decode(exchange(host, 0x02, mit.pack_command(MotorCommand(10.0, 0.0, 500.0, 0.0, 0.0), ak), 0x00))
    assert fb.torque == pytest.approx(18.0, abs=0.01)


def test_odrive_cyclic_feedback_closed_loop_and_estop(prefix):
    jm = load_joint_map(DEPLOY / "odrive_leg.toml").with_buses("virtual", prefix)
    with MotorEmulator(jm, odrive_feedback_period=0.002, odrive_heartbeat_period=0.02) as emu:
        host = can.Bus(interface="virtual", channel=prefix + "can0")
        try:
            seen: dict[int, int] = {0x001: 0}
            deadline = time.monotonic() + 30.0
            while seen[0x001] < 10 and time.monotonic() < deadline:
                msg = host.recv(timeout=0.05)
                if msg is not None:
                    seen[msg.arbitration_id] = seen.get(msg.arbitration_id, 0) + 1
            # node 0: encoder 0x009 and torques 0x01C every 2 ms, heartbeat 0x001 every 20 ms:
            # ten of each per heartbeat (counted against the heartbeats, not the wall clock, which
            # a busy machine stretches; a late emulator thread skips both alike).
            assert seen[0x001] == 10
            assert 5 <= seen.get(0x009, 0) / 10 <= 15 and 5 <= seen.get(0x01C, 0) / 10 <= 15
            codec = odrive.ODriveCodec(0)
            for f in codec.enable():
                host.send(f)
            for f in codec.command(MotorCommand(position=2.0, velocity=0.0, kp=0.5, kd=0.02, torque=0.0)):
                host.send(f)
            motor = emu.motors["hip_pitch_joint"]
            assert wait_until(lambda: abs(motor.position - 2.0) < 0.02, 10.0)
            assert motor.axis_state == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL
            assert motor.pos_gain == pytest.approx(25.0) and motor.vel_gain == pytest.approx(2 * math.pi * 0.02)
            assert motor.position == pytest.approx(2.0, abs=0.02)
            host.send(codec.estop()[0])
            assert wait_until(lambda: motor.axis_state == odrive.AXIS_STATE_IDLE, 10.0)
            assert motor.error & odrive.ERROR_ESTOP_REQUESTED
            for f in codec.enable():  # refused while the error is active
                host.send(f)
            time.sleep(0.05)  # a grace for the refusal to show: nothing must happen
            assert motor.axis_state == odrive.AXIS_STATE_IDLE
            host.send(codec.clear_errors()[0])
            for f in codec.enable():
                host.send(f)
            assert wait_until(lambda: motor.axis_state == odrive.AXIS_STATE_CLOSED_LOOP_CONTROL, 10.0)
            host.send(codec.disable()[0])
            assert wait_until(lambda: motor.axis_state == odrive.AXIS_STATE_IDLE, 10.0)
            while (msg := host.recv(timeout=0.0)) is not None:
                pass
            hb = None
            while hb is None:
                msg = host.recv(timeout=0.2)
                if msg is not None and msg.arbitration_id == 0x001:
                    hb = struct.unpack_from("<IBBBx", bytes(msg.data))
            assert hb[1] == odrive.AXIS_STATE_IDLE
        finally:
            host.shutdown()
