"""MIT-mode codec: exact bytes, quantisation, clamping, replies of each firmware."""

from __future__ import annotations

import math

import can
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.adapters.can import mit
from seiko.adapters.can.codec import MotorCommand

MINI = mit.ACTUATORS["mini_cheetah"].ranges  # P ±12.5, V ±65, T ±18, Kp 0..500, Kd 0..5
DM4310 = mit.ACTUATORS["dm4310"].ranges  # P ±12.5, V ±30, T ±10
AK80_9 = mit.ACTUATORS["ak80_9"].ranges  # P ±12.5, V ±50, T ±18


def frame(arb_id: int, hexdata: str) -> can.Message:
    return can.Message(arbitration_id=arb_id, data=bytes.fromhex(hexdata), is_extended_id=False, check=True)


def test_zero_command_bytes():
    assert mit.pack_command(MotorCommand(0, 0, 0, 0, 0), MINI).hex(" ") == "7f ff 7f f0 00 00 07 ff"


def test_command_bytes_hand_computed():
    # p: 13.5*65535/25 = 35388.9 -> 0x8A3C   v: 63*4095/130 = 1984.5 -> 0x7C0
    # kp: 50*4095/500 = 409.5 -> 0x199       kd: 1.2*4095/5 = 982.8 -> 0x3D6
    # t: 21*4095/36 = 2388.75 -> 0x954
    data = mit.pack_command(MotorCommand(1.0, -2.0, 50.0, 1.2, 3.0), MINI)
    assert data.hex(" ") == "8a 3c 7c 01 99 3d 69 54"
    back = mit.unpack_command(data, MINI)
    assert back.position == pytest.approx(0x8A3C * 25 / 65535 - 12.5)
    assert back.kd == pytest.approx(0x3D6 * 5 / 4095)


def test_codec_frames_use_motor_id_and_special_codes():
    codec = mit.MitCodec(can_id=0x05, ranges=DM4310, firmware="damiao", master_id=0x15)
    (cmd,) = codec.command(MotorCommand(0, 0, 0, 0, 0))
    assert cmd.arbitration_id == 0x05 and not cmd.is_extended_id and cmd.dlc == 8
    assert [m.data.hex() for m in codec.enable()] == ["fffffffffffffffc"]
    assert [m.data.hex() for m in codec.disable()] == ["fffffffffffffffd"]
    assert [m.data.hex() for m in codec.estop()] == ["fffffffffffffffd"]
    assert [m.data.hex() for m in codec.set_zero()] == ["fffffffffffffffe"]
    assert [m.data.hex() for m in codec.clear_errors()] == ["fffffffffffffffb"]
    ak = mit.MitCodec(can_id=0x01, ranges=AK80_9, firmware="cubemars")
    assert ak.clear_errors() == []  # AK's MIT mode has no clear-error frame


def test_truncation_makes_zero_decode_slightly_negative():
    back = mit.unpack_command(mit.pack_command(MotorCommand(0, 0, 0, 0, 0), MINI), MINI)
    assert back.position == pytest.approx(-12.5 / 65535) and back.position < 0
    assert back.velocity == pytest.approx(-65 / 4095) and back.velocity < 0
    assert back.kp == 0.0 and back.kd == 0.0


def test_out_of_range_values_clamp_to_the_ends():
    hi = mit.pack_command(MotorCommand(100.0, 1e3, 1e4, 99.0, 1e3), MINI)
    lo = mit.pack_command(MotorCommand(-100.0, -1e3, -5.0, -1.0, -1e3), MINI)
    top = mit.unpack_command(hi, MINI)
    bottom = mit.unpack_command(lo, MINI)
    assert top.position == pytest.approx(12.5) and bottom.position == pytest.approx(-12.5)
    assert top.velocity == pytest.approx(65) and bottom.velocity == pytest.approx(-65)
    assert top.kp == pytest.approx(500) and bottom.kp == 0.0
    assert bottom.kd == 0.0
    assert top.torque == pytest.approx(18) and bottom.torque == pytest.approx(-18)


def test_all_max_command_is_not_mistaken_for_a_special_frame():
    data = mit.pack_command(MotorCommand(12.5, 65.0, 500.0, 5.0, 18.0), MINI)
    assert mit.special_code(data) is None
    assert data.hex(" ") == "ff ff ff ff ff ff ef ff"  # kd lowered one step: 0xFFE
    assert mit.unpack_command(data, MINI).kd == pytest.approx(5.0 * 0xFFE / 0xFFF)


def test_damiao_reply_decode():
    # id 1, status 1 (enabled): d0 = 0x11; p = v = t = mid-scale + 1 step; T_MOS 40, T_rotor 45
    codec = mit.MitCodec(can_id=0x01, ranges=DM4310, firmware="damiao", master_id=0x11)
    fb = codec.decode(frame(0x11, "11 80 00 80 08 00 28 2d"))
    assert fb is not None
    assert fb.position == pytest.approx(32768 * 25 / 65535 - 12.5)  # +1.907e-4 rad
    assert fb.velocity == pytest.approx(2048 * 60 / 4095 - 30)
    assert fb.torque == pytest.approx(2048 * 20 / 4095 - 10)
    assert (fb.temperature, fb.motor_temperature) == (40.0, 45.0)
    assert fb.enabled is True and fb.error_code == 0


def test_damiao_reply_error_nibble():
    codec = mit.MitCodec(can_id=0x01, ranges=DM4310, firmware="damiao", master_id=0x11)
    fb = codec.decode(frame(0x11, "a1 80 00 80 08 00 28 2d"))  # status 0xA = over-current
    assert fb is not None and fb.error_code == 0xA and fb.enabled is False
    fb = codec.decode(frame(0x11, "01 80 00 80 08 00 28 2d"))  # status 0 = disabled, no error
    assert fb is not None and fb.error_code == 0 and fb.enabled is False


def test_cubemars_reply_dlc6_and_dlc8():
    codec = mit.MitCodec(can_id=0x01, ranges=AK80_9, firmware="cubemars", master_id=0x00)
    short = codec.decode(frame(0x00, "01 7f ff 7f f7 ff"))
    assert short is not None
    assert short.position == pytest.approx(-12.5 / 65535)
    assert short.velocity == pytest.approx(2047 * 100 / 4095 - 50)
    assert short.torque == pytest.approx(2047 * 36 / 4095 - 18)
    assert short.temperature is None and short.error_code is None and short.enabled is None
    full = codec.decode(frame(0x00, "01 7f ff 7f f7 ff 1e 03"))
    assert full is not None and full.temperature == 30.0 and full.error_code == 3


def test_decode_ignores_other_motors_and_bad_frames():
    codec = mit.MitCodec(can_id=0x02, ranges=AK80_9, firmware="cubemars", master_id=0x00)
    assert codec.decode(frame(0x00, "01 7f ff 7f f7 ff")) is None  # motor 1's reply
    assert codec.decode(frame(0x01, "02 7f ff 7f f7 ff")) is None  # not the master id
    assert codec.decode(frame(0x00, "02 7f ff 7f")) is None  # too short
    ext = can.Message(arbitration_id=0x00, data=bytes.fromhex("027fff7ff7ff"), is_extended_id=True)
    assert codec.decode(ext) is None


def test_reply_pack_matches_decode_for_each_firmware():
    for firmware, dlc in (("mini_cheetah", 6), ("cubemars", 8), ("damiao", 8)):
        data = mit.pack_reply(3, 1.25, -4.0, 2.5, DM4310, firmware, temperature=33, error=1, motor_temperature=36)
        assert len(data) == dlc
        key, fb = mit.unpack_reply(data, DM4310, firmware)
        assert key == 3
        res = DM4310.resolution()
        assert 1.25 - res.position <= fb.position <= 1.25 + 1e-12
        assert -4.0 - res.velocity <= fb.velocity <= -4.0 + 1e-12
        assert 2.5 - res.torque <= fb.torque <= 2.5 + 1e-12


RES = MINI.resolution()


@settings(max_examples=300, deadline=None)
@given(
    p=st.floats(-12.5, 12.5),
    v=st.floats(-65, 65),
    kp=st.floats(0, 500),
    kd=st.floats(0, 5),
    t=st.floats(-18, 18),
)
def test_round_trip_within_one_step_below(p, v, kp, kd, t):
    """Truncation: decoded = input minus less than one quantisation step."""
    back = mit.unpack_command(mit.pack_command(MotorCommand(p, v, kp, kd, t), MINI), MINI)
    eps = 1e-9
    for x, y, step in (
        (p, back.position, RES.position),
        (v, back.velocity, RES.velocity),
        (kp, back.kp, RES.kp),
        (t, back.torque, RES.torque),
    ):
        assert x - step - eps <= y <= x + eps
    # kd may lose one extra step when the frame would look special (all fields at max)
    assert kd - 2 * RES.kd - eps <= back.kd <= kd + eps


@settings(max_examples=200, deadline=None)
@given(x=st.floats(-1e6, 1e6), bits=st.sampled_from([12, 16]))
def test_quantiser_stays_in_range_and_is_monotone_at_ends(x, bits):
    u = mit.float_to_uint(x, -3.0, 7.0, bits)
    assert 0 <= u <= (1 << bits) - 1
    if x >= 7.0:
        assert u == (1 << bits) - 1
    if x <= -3.0:
        assert u == 0


def test_resolution_matches_documented_numbers():
    assert RES.position == pytest.approx(3.8e-4, rel=0.01)
    assert RES.velocity == pytest.approx(0.032, rel=0.02)
    assert RES.kp == pytest.approx(0.122, rel=0.01)
    assert RES.kd == pytest.approx(0.0012, rel=0.03)
    assert RES.torque == pytest.approx(0.0088, rel=0.01)
    assert math.isclose(MINI.p_max, 12.5)


def test_actuator_table_has_documented_ranges():
    a = mit.ACTUATORS
    assert (a["ak80_64"].ranges.v_max, a["ak80_64"].ranges.t_max) == (8.0, 144.0)
    assert (a["dm10010"].ranges.v_max, a["dm10010"].ranges.t_max) == (20.0, 200.0)
    assert (a["dm4340"].ranges.v_max, a["dm4340"].ranges.t_max) == (10.0, 28.0)
    assert a["ak80_6_v1"].ranges.p_max == 95.5
    assert all(m.ranges.p_max == 12.5 for name, m in a.items() if name.startswith("dm"))
    assert {m.firmware for name, m in a.items() if name.startswith("dm")} == {"damiao"}
