"""ZenohCanBus: wire format, python-can semantics, loopback sessions (real Zenoh, in process)."""

from __future__ import annotations

import importlib.metadata
import json
import threading
import time
import uuid

import can
import pytest
import zenoh
from harness import free_port, wait_until
from hypothesis import given, settings
from hypothesis import strategies as st

from seiko.adapters.can.zenoh_bus import ZenohCanBus, decode_frame, encode_frame, session_config


def test_frame_encoding_exact_bytes():
    msg = can.Message(arbitration_id=0x123, data=b"\x01\x02", is_extended_id=False)
    payload = encode_frame(msg, sender=0x1122334455667788, timestamp=1.5)
    assert payload.hex(" ") == (
        "01 00 02 00 23 01 00 00 88 77 66 55 44 33 22 11 00 00 00 00 00 00 f8 3f 01 02"
    )
    sender, back = decode_frame(payload, "can9")
    assert sender == 0x1122334455667788
    assert (back.arbitration_id, bytes(back.data), back.timestamp, back.channel) == (0x123, b"\x01\x02", 1.5, "can9")


def test_flags_layout():
    fd = can.Message(arbitration_id=0x1ABCDE, is_extended_id=True, is_fd=True, bitrate_switch=True, data=bytes(12))
    assert encode_frame(fd, 0, 0.0)[1] == 0x01 | 0x08 | 0x10
    rtr = can.Message(arbitration_id=0x09, is_extended_id=False, is_remote_frame=True, dlc=8)
    payload = encode_frame(rtr, 0, 0.0)
    assert (payload[1], payload[2], len(payload)) == (0x02, 8, 24)
    err = can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8))
    assert encode_frame(err, 0, 0.0)[1] == 0x05  # python-can's Message defaults to is_extended_id=True
    _, back = decode_frame(encode_frame(err, 0, 0.0))
    assert back.is_error_frame and back.arbitration_id == 0x40


frames = st.one_of(
    st.builds(
        lambda i, d, ext: can.Message(arbitration_id=i, data=d, is_extended_id=ext),
        st.integers(0, 0x7FF),
        st.binary(max_size=8),
        st.just(False),
    ),
    st.builds(
        lambda i, d: can.Message(arbitration_id=i, data=d, is_extended_id=True),
        st.integers(0, 0x1FFFFFFF),
        st.binary(max_size=8),
    ),
    st.builds(
        lambda i, n, brs: can.Message(
            arbitration_id=i, data=bytes(n), is_extended_id=False, is_fd=True, bitrate_switch=brs
        ),
        st.integers(0, 0x7FF),
        st.sampled_from([0, 1, 8, 12, 16, 20, 24, 32, 48, 64]),
        st.booleans(),
    ),
)


@settings(max_examples=200, deadline=None)
@given(msg=frames, sender=st.integers(0, 2**64 - 1), ts=st.floats(0, 2e9))
def test_round_trip(msg, sender, ts):
    got_sender, back = decode_frame(encode_frame(msg, sender, ts))
    assert got_sender == sender and back.timestamp == ts
    assert back.equals(msg, timestamp_delta=None, check_channel=False, check_direction=False)


@pytest.mark.parametrize(
    ("payload", "reason"),
    [
        (b"\x01\x00", "shorter than the 24-byte header"),
        (bytes([2]) + bytes(23), "unknown frame encoding version 2"),
        (bytes([1, 0x40]) + bytes(22), "unknown flag bits"),
        (bytes([1, 0, 3]) + bytes(21) + b"\x01", "DLC and the length of the data must match"),
        (bytes([1, 0, 9]) + bytes(21) + bytes(9), "DLC was 9"),
    ],
)
def test_malformed_payloads_are_rejected(payload, reason):
    with pytest.raises(ValueError, match=reason):
        decode_frame(payload)


def test_default_session_config_is_loopback_only():
    cfg = session_config()
    assert json.loads(cfg.get_json("listen/endpoints")) == ["tcp/127.0.0.1:0"]
    assert json.loads(cfg.get_json("connect/endpoints")) == []
    assert json.loads(cfg.get_json("scouting/multicast/enabled")) is False
    assert json.loads(cfg.get_json("scouting/gossip/enabled")) is True
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 1000
    cfg = session_config(connect="tcp/127.0.0.1:1, tcp/127.0.0.1:2")
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:1", "tcp/127.0.0.1:2"]


def test_zenoh_config_file_is_used(tmp_path):
    path = tmp_path / "z.json5"
    path.write_text(
        '{ mode: "peer", scouting: { multicast: { enabled: false } }, listen: { endpoints: ["tcp/127.0.0.1:0"] } }'
    )
    cfg = session_config(zenoh_config=str(path), connect=["tcp/127.0.0.1:9"])
    assert json.loads(cfg.get_json("connect/endpoints")) == ["tcp/127.0.0.1:9"]
    assert json.loads(cfg.get_json("transport/link/tx/lease")) == 10000  # the file's (zenoh default), not ours


def test_entry_point_is_declared():
    try:
        eps = importlib.metadata.entry_points(group="can.interface")
    except importlib.metadata.PackageNotFoundError:  # pragma: no cover
        pytest.skip("package not installed")
    ours = [e for e in eps if e.name == "zenoh"]
    if not ours:
        pytest.skip("seiko-teleop is not pip-installed (pip install -e .)")
    assert ours[0].value == "seiko.adapters.can.zenoh_bus:ZenohCanBus" and ours[0].load() is ZenohCanBus


@pytest.fixture
def channel() -> str:
    return f"z{uuid.uuid4().hex[:8]}"


def open_bus(channel: str, **kw) -> can.BusABC:
    """Through python-can's factory when the entry point is installed, else directly."""
    if "zenoh" in can.interfaces.VALID_INTERFACES:
        return can.Bus(interface="zenoh", channel=channel, **kw)
    return ZenohCanBus(channel=channel, **kw)


def test_two_buses_in_one_process_and_own_messages(channel):
    a = open_bus(channel)
    b = open_bus(channel)
    echo = open_bus(channel, receive_own_messages=True)
    try:
        a.send(can.Message(arbitration_id=0x10, data=b"\xaa", is_extended_id=False))
        got = b.recv(timeout=2.0)
        assert got is not None and got.arbitration_id == 0x10 and bytes(got.data) == b"\xaa" and got.is_rx
        assert a.recv(timeout=0.1) is None  # not its own frame
        echo.send(can.Message(arbitration_id=0x11, data=b"", is_extended_id=False))
        own = [m for m in iter(lambda: echo.recv(timeout=0.5), None) if m.arbitration_id == 0x11]
        assert len(own) == 1 and own[0].is_rx is False
        other = open_bus(channel + "x")  # another channel hears nothing
        try:
            a.send(can.Message(arbitration_id=0x12, is_extended_id=False))
            assert other.recv(timeout=0.2) is None
        finally:
            other.shutdown()
    finally:
        for bus in (a, b, echo):
            bus.shutdown()


def test_recv_honours_timeout_and_filters(channel):
    a, b = open_bus(channel), open_bus(channel)
    try:
        t0 = time.monotonic()
        assert b.recv(timeout=0.2) is None
        assert 0.2 <= time.monotonic() - t0 < 5.0  # waited, did not return early, did not hang
        assert b.recv(timeout=0) is None
        b.set_filters([{"can_id": 0x100, "can_mask": 0x700, "extended": False}])
        a.send(can.Message(arbitration_id=0x001, is_extended_id=False))
        a.send(can.Message(arbitration_id=0x123, is_extended_id=False))
        got = b.recv(timeout=2.0)
        assert got is not None and got.arbitration_id == 0x123
    finally:
        a.shutdown()
        b.shutdown()


def test_peers_mesh_through_a_common_listener(channel):
    """B and C both connect to A; with gossip they also reach each other (peers don't forward)."""
    port = free_port()
    a = open_bus(channel, listen=[f"tcp/127.0.0.1:{port}"])
    b = open_bus(channel, connect=[f"tcp/127.0.0.1:{port}"])
    c = open_bus(channel, connect=[f"tcp/127.0.0.1:{port}"], lease_ms=999)  # a separate session
    try:
        got = {"a": 0, "c": 0}

        def drain() -> bool:
            for name, bus in (("a", a), ("c", c)):
                while (m := bus.recv(timeout=0)) is not None:
                    got[name] += m.arbitration_id == 0x42
            return got["a"] > 0 and got["c"] > 0

        # declarations take a moment to propagate; keep sending until both heard one
        def send_and_check() -> bool:
            b.send(can.Message(arbitration_id=0x42, is_extended_id=False))
            return drain()

        assert wait_until(send_and_check, 10.0, period=0.05)
    finally:
        for bus in (a, b, c):
            bus.shutdown()


def test_malformed_sample_is_dropped_and_counted(channel):
    port = free_port()
    bus = open_bus(channel, listen=[f"tcp/127.0.0.1:{port}"])
    raw = zenoh.open(session_config(connect=[f"tcp/127.0.0.1:{port}"]))  # a foreign writer on the key
    try:
        pub = raw.declare_publisher(f"seiko/can/{channel}/frames")

        def poke() -> bool:
            pub.put(b"garbage")
            return bus.malformed > 0

        assert wait_until(poke, 10.0, period=0.05)  # until the declarations have propagated
        pub.put(encode_frame(can.Message(arbitration_id=0x7, is_extended_id=False), 1, time.time()))
        got = bus.recv(timeout=2.0)
        assert got is not None and got.arbitration_id == 0x7  # still working
    finally:
        raw.close()
        bus.shutdown()


def test_shutdown_wakes_a_blocked_reader_and_closes(channel):
    bus = open_bus(channel)
    errors = []

    def reader() -> None:
        try:
            bus.recv(timeout=None)
        except can.CanOperationError as exc:
            errors.append(exc)

    t = threading.Thread(target=reader)
    t.start()
    time.sleep(0.1)
    bus.shutdown()
    t.join(timeout=2.0)
    assert not t.is_alive() and len(errors) == 1
    with pytest.raises(can.CanOperationError):
        bus.send(can.Message(arbitration_id=1, is_extended_id=False))
    bus.shutdown()  # idempotent


def test_notifier_works_on_the_bus(channel):
    a, b = open_bus(channel), open_bus(channel)
    reader = can.BufferedReader()
    notifier = can.Notifier(b, [reader], timeout=0.05)
    try:
        for i in range(5):
            a.send(can.Message(arbitration_id=i, is_extended_id=False))
        got = []
        assert wait_until(lambda: got.extend(iter(lambda: reader.get_message(0), None)) or len(got) == 5, 2.0)
        assert [m.arbitration_id for m in got] == [0, 1, 2, 3, 4]
    finally:
        notifier.stop()
        a.shutdown()
        b.shutdown()


def test_invalid_channel_name():
    with pytest.raises(ValueError, match="key-expression chunk"):
        ZenohCanBus(channel="can/0")
