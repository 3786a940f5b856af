"""ODrive CANSimple codec: exact bytes and the MIT-law -> cascade mapping."""

from __future__ import annotations

import math
import struct

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.adapters.can import odrive
from seiko.adapters.can.codec import MotorCommand


def hexs(msg: can.Message) -> str:
    return msg.data.hex(" ")


def frame(arb_id: int, hexdata: str) -> can.Message:
    return can.Message(arbitration_id=arb_id, data=bytes.fromhex(hexdata), is_extended_id=False, check=True)


def test_set_input_vel_reference_vector():
    msg = odrive.set_input_vel(1, -2.5, 0.25)
    assert msg.arbitration_id == 0x02D and not msg.is_extended_id
    assert hexs(msg) == "00 00 20 c0 00 00 80 3e"


def test_set_input_pos_hand_computed():
    # node 3 -> 3<<5 | 0x0C = 0x6C; 1.5 f32 = 0x3FC00000; vel_ff 0.25/0.001 = 250 = 0x00FA;
    # torque_ff -0.5/0.001 = -500 = 0xFE0C (two's complement)
    msg = odrive.set_input_pos(3, 1.5, 0.25, -0.5)
    assert msg.arbitration_id == 0x06C
    assert hexs(msg) == "00 00 c0 3f fa 00 0c fe"


def test_set_input_pos_feed_forward_saturates_at_int16():
    msg = odrive.set_input_pos(0, 0.0, 100.0, -100.0)
    assert hexs(msg) == "00 00 00 00 ff 7f 01 80"  # +32767, -32767


def test_state_and_mode_frames():
    closed_loop = odrive.encode(0, odrive.SET_AXIS_STATE, 8)
    assert (closed_loop.arbitration_id, hexs(closed_loop)) == (0x007, "08 00 00 00")
    codec = odrive.ODriveCodec(5)
    mode, state = codec.enable()
    assert (mode.arbitration_id, hexs(mode)) == (0xAB, "03 00 00 00 01 00 00 00")  # position, passthrough
    assert (state.arbitration_id, hexs(state)) == (0xA7, "08 00 00 00")
    (idle,) = codec.disable()
    assert hexs(idle) == "01 00 00 00"
    (estop,) = codec.estop()
    assert (estop.arbitration_id, estop.dlc) == (0xA2, 0)
    (clear,) = codec.clear_errors()
    assert (clear.arbitration_id, hexs(clear)) == (0xB8, "00")
    (zero,) = codec.set_zero()
    assert (zero.arbitration_id, hexs(zero)) == (0xB9, "00 00 00 00")


def test_command_maps_mit_gains_to_the_cascade_and_sends_gains_only_on_change():
    codec = odrive.ODriveCodec(1)
    # pi rad = 0.5 turn; kp 10, kd 0.5 -> pos_gain = kp/kd = 20, vel_gain = 2 pi kd = pi
    frames = codec.command(MotorCommand(math.pi, 0.0, 10.0, 0.5, 0.0))
    assert [f.arbitration_id for f in frames] == [0x2C, 0x3A, 0x3B]  # set-point first, then gains
    assert hexs(frames[0]) == "00 00 00 3f 00 00 00 00"
    assert hexs(frames[1]) == "00 00 a0 41"  # 20.0
    assert hexs(frames[2]) == "db 0f 49 40 00 00 00 00"  # pi, integrator 0
    again = codec.command(MotorCommand(0.0, 0.0, 10.0, 0.5, 0.0))
    assert [f.arbitration_id for f in again] == [0x2C]
    codec.enable()  # a re-enabled axis may have rebooted: gains go out again
    assert len(codec.command(MotorCommand(0.0, 0.0, 10.0, 0.5, 0.0))) == 3


def test_damping_mode_is_zero_position_gain():
    codec = odrive.ODriveCodec(0)
    frames = codec.command(MotorCommand(1.0, 0.0, 0.0, 0.2, 0.0))
    assert struct.unpack("<f", frames[1].data)[0] == 0.0
    assert struct.unpack("<ff", frames[2].data)[0] == pytest.approx(2 * math.pi * 0.2)


def test_stiffness_without_damping_is_rejected():
    with pytest.raises(ValueError, match="kd > 0"):
        odrive.ODriveCodec(0).command(MotorCommand(0.0, 0.0, 5.0, 0.0, 0.0))


def test_encoder_estimates_decode_to_radians():
    codec = odrive.ODriveCodec(2)
    # id 2<<5 | 0x09 = 0x49; -0.75 turn = 0xBF400000, 2.0 turn/s = 0x40000000
    fb = codec.decode(frame(0x49, "00 00 40 bf 00 00 00 40"))
    assert fb is not None
    assert fb.position == pytest.approx(-0.75 * 2 * math.pi)
    assert fb.velocity == pytest.approx(4 * math.pi)
    assert fb.torque is None and fb.enabled is None


def test_heartbeat_decode():
    codec = odrive.ODriveCodec(2)
    ok = codec.decode(frame(0x41, "00 00 00 00 08 00 01 00"))
    assert ok is not None and ok.enabled is True and ok.error_code == 0 and ok.position is None
    bad = codec.decode(frame(0x41, "00 10 00 00 01 00 00 00"))  # error 0x1000, IDLE
    assert bad is not None and bad.enabled is False and bad.error_code == 0x1000


def test_torques_and_temperature_decode():
    codec = odrive.ODriveCodec(2)
    fb = codec.decode(odrive.encode(2, odrive.GET_TORQUES, 1.0, 0.75))
    assert fb is not None and fb.torque == 0.75  # the estimate, not the target
    fb = codec.decode(odrive.encode(2, odrive.GET_TEMPERATURE, 41.5, 55.0))
    assert fb is not None and (fb.temperature, fb.motor_temperature) == (41.5, 55.0)


def test_decode_ignores_other_nodes_short_and_rtr_frames():
    codec = odrive.ODriveCodec(2)
    assert codec.decode(frame(0x29, "00 00 40 bf 00 00 00 40")) is None  # node 1
    assert codec.decode(frame(0x49, "00 00 40 bf")) is None  # too short
    rtr = can.Message(arbitration_id=0x49, is_remote_frame=True, dlc=8, is_extended_id=False, check=True)
    assert codec.decode(rtr) is None
    assert codec.decode(frame(0x4C, "00 00 c0 3f fa 00 0c fe")) is None  # a command, not feedback
    assert codec.feedback_ids == {0x41, 0x49, 0x55, 0x5C}


@settings(max_examples=200, deadline=None)
@given(
    pos=st.floats(-1e4, 1e4, width=32),
    vel=st.floats(-32.7, 32.7),
    tau=st.floats(-32.7, 32.7),
    node=st.integers(0, 63),
)
def test_set_input_pos_round_trip(pos, vel, tau, node):
    node_id, cmd, (p, v_counts, t_counts) = odrive.decode(odrive.set_input_pos(node, pos, vel, tau))
    assert (node_id, cmd) == (node, odrive.SET_INPUT_POS)
    assert p == pos  # width=32 floats are exact in f32
    assert abs(v_counts * odrive.FF_SCALE - vel) <= 0.0005 + 1e-9  # rounded, not truncated
    assert abs(t_counts * odrive.FF_SCALE - tau) <= 0.0005 + 1e-9
