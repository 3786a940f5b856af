"""The wire protocol: round trips, byte compatibility with zenoh-ext, hostile input, the docs."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import zenoh
from hypothesis import given, settings
from hypothesis import strategies as st
from zenoh.ext import UInt8, UInt64, z_deserialize, z_serialize

from seiko import protocol
from seiko.contact import ContactAction, ContactPhase
from seiko.protocol import (
    SCHEMA_VERSION,
    ContactCommand,
    ControlAction,
    ControlReply,
    ControlRequest,
    EffectorCommand,
    EffectorCommands,
    EffectorReference,
    EffectorStatus,
    Header,
    JointState,
    Keys,
    Kind,
    PoseMode,
    ProtocolError,
    Reference,
    Schema,
    Sequencer,
    Status,
    Wrench,
    WrenchFrame,
    decode_info,
    encode_info,
    peek_header,
)


def header(kind: Kind) -> Header:
    return Header(kind, 42, 1765500000.25, "alice")


def reference() -> Reference:
    return Reference(
        header(Kind.REFERENCE), 7, 1765500000.0, np.arange(35.0), np.zeros(34), np.ones(28), np.full(28, 0.5),
        [
            EffectorReference("left_foot", ContactPhase.ENABLED, np.arange(6.0), np.zeros(3), np.array([0, 0, 0, 1.0])),
            EffectorReference("left_hand", ContactPhase.DISABLED, np.zeros(3), np.ones(3), np.array([0, 0, 0, 1.0])),
        ],
    )


MESSAGES = [
    EffectorCommands(header(Kind.EFFECTOR_COMMANDS), [
        EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, np.array([0.4, 0.3, 1.0]), np.array([0, 0, 0, 1.0])),
        EffectorCommand("right_hand", PoseMode.RELATIVE, True, np.zeros(3), np.array([0, 0, 0, 1.0]),
                        np.array([0.0, 0.1, 0.0]), np.zeros(3), 5.0),
    ]),
    ContactCommand(header(Kind.CONTACT_COMMAND), "right_foot", ContactAction.DISABLE),
    reference(),
    JointState(header(Kind.JOINT_STATE), np.arange(28.0), np.zeros(28), np.ones(28), np.arange(7.0)),
    Wrench(header(Kind.WRENCH), WrenchFrame.WORLD, np.arange(6.0)),
    ControlRequest(header(Kind.CONTROL_REQUEST), ControlAction.ACQUIRE),
    ControlRequest(header(Kind.CONTROL_REQUEST), ControlAction.ACQUIRE, ["left_hand", "left_foot"], True, "k3y"),
    ControlReply(header(Kind.CONTROL_REPLY), True, "alice", "granted"),
    ControlReply(header(Kind.CONTROL_REPLY), True, "alice, bob", "granted", 12345, ["left_hand"]),
    Status(header(Kind.STATUS), "running", "alice", 1000, 2, 120.0, 400.0, 100.0, 1e-9, 0.8,
           [EffectorStatus("left_foot", ContactPhase.ENABLED, 440.0, np.zeros(3), np.array([0, 0, 0, 1.0]), "alice")],
           [("tau_arm_left_2_joint", 1.0)], ["torque/arm_left_2_joint"], [], [("stale", 3)], ["lease granted"]),
]


def equal(a, b) -> bool:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.array_equal(np.asarray(a), np.asarray(b))
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dataclass_fields__"):
        return all(equal(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    return a == b


@pytest.mark.parametrize("message", MESSAGES, ids=lambda m: type(m).__name__)
def test_every_message_round_trips(message):
    decoded = type(message).decode(message.encode())
    assert equal(decoded, message)
    assert peek_header(message.encode()).seq == 42


def test_the_encoding_is_zenoh_ext_serialization():
    """A Rust/C++/Python zenoh-ext client reads our bytes, and we read theirs."""
    ours = ContactCommand(header(Kind.CONTACT_COMMAND), "right_foot", ContactAction.DISABLE).encode()
    theirs = z_serialize(
        (UInt8(SCHEMA_VERSION), UInt8(2), UInt64(42), 1765500000.25, UInt64(0), "alice", "right_foot", UInt8(1))
    ).to_bytes()
    assert ours == theirs
    typ = tuple[UInt8, UInt8, UInt64, float, UInt64, str, UInt64, float, list[float], list[float], list[float],
                list[float], list[float], list[tuple[str, UInt8, list[float], list[float], list[float], list[float]]]]
    fields = z_deserialize(typ, zenoh.ZBytes(reference().encode()))
    assert fields[5] == "alice" and fields[6] == 7 and fields[8] == list(np.arange(35.0))
    assert fields[12] == list(np.zeros(6))  # the base wrench
    assert fields[13][0][0] == "left_foot" and fields[13][0][2] == list(np.arange(6.0))


def test_sequencer_numbers_increase_and_stamp_the_time():
    sequencer = Sequencer("bob")
    first, second = sequencer.header(Kind.STATUS), sequencer.header(Kind.STATUS)
    assert (first.seq, second.seq) == (1, 2) and second.stamp >= first.stamp and first.sender == "bob"


def test_validation_rejects_what_must_never_be_applied():
    def command(**changes):
        base = dict(name="left_hand", mode=PoseMode.ABSOLUTE, position=np.array([0.4, 0.3, 1.0]), orientation=np.array([0, 0, 0, 1.0]))
        base.update(changes)
        return EffectorCommands(header(Kind.EFFECTOR_COMMANDS), [EffectorCommand(**base)]).encode()

    bad = {
        "not finite": command(position=np.array([np.inf, 0.0, 0.0])),
        "norm 2.0000": command(orientation=np.array([0.0, 0.0, 0.0, 2.0])),
        "absurd": command(position=np.array([0.0, 0.0, 500.0])),
        "linear velocity above": command(linear_velocity=np.array([11.0, 0.0, 0.0])),
        "must have 3 values": command(position=np.array([0.0, 1.0])),
        "appears twice": EffectorCommands(header(Kind.EFFECTOR_COMMANDS), [
            EffectorCommand("a"), EffectorCommand("a")]).encode(),
        "expected a EFFECTOR_COMMANDS": MESSAGES[1].encode(),
        "trailing bytes": command() + b"\x00",
    }
    for fragment, payload in bad.items():
        with pytest.raises(ProtocolError, match=fragment):
            EffectorCommands.decode(payload)
    # A velocity-only entry carries no pose, but garbage in it is still garbage.
    with pytest.raises(ProtocolError, match="norm 0.0000"):
        EffectorCommands.decode(command(mode=PoseMode.NONE, orientation=np.zeros(4)))
    EffectorCommands.decode(command(mode=PoseMode.NONE))  # the default unit quaternion


@pytest.mark.parametrize("stamp", [float("nan"), float("inf"), float("-inf")])
def test_a_header_whose_stamp_is_not_a_time_is_malformed(stamp):
    payload = ContactCommand(Header(Kind.CONTACT_COMMAND, 3, stamp, "eve"), "left_hand", ContactAction.ENABLE).encode()
    with pytest.raises(ProtocolError, match="not a time"):
        ContactCommand.decode(payload)
    with pytest.raises(ProtocolError, match="not a time"):
        peek_header(payload)


def test_seq_starts_at_one_and_the_lease_token_travels_in_the_header():
    with pytest.raises(ProtocolError, match="seq 0"):
        peek_header(ContactCommand(Header(Kind.CONTACT_COMMAND, 0, 1.0, "eve"), "x", ContactAction.ENABLE).encode())
    sequencer = Sequencer("alice")
    sequencer.lease = 2**63 - 1
    assert peek_header(ContactCommand(sequencer.header(Kind.CONTACT_COMMAND), "x", ContactAction.ENABLE).encode()).lease == 2**63 - 1
    reply = ControlReply.decode(ControlReply(header(Kind.CONTROL_REPLY), True, "alice", "granted", 12345).encode())
    assert reply.lease == 12345


def test_a_control_request_names_each_effector_once():
    twice = ControlRequest(header(Kind.CONTROL_REQUEST), ControlAction.ACQUIRE, ["left_hand", "left_hand"]).encode()
    with pytest.raises(ProtocolError, match="appears twice"):
        ControlRequest.decode(twice)
    request = ControlRequest.decode(ControlRequest(header(Kind.CONTROL_REQUEST), ControlAction.RELEASE).encode())
    assert request.effectors == [] and not request.supervisor and request.supervisor_key == ""


DECODERS = [EffectorCommands, ContactCommand, Reference, JointState, Wrench, ControlRequest, ControlReply, Status]


@settings(max_examples=400, deadline=None)
@given(st.binary(max_size=300), st.sampled_from(DECODERS))
def test_hostile_bytes_raise_protocol_errors_only(payload, decoder):
    try:
        decoder.decode(payload)
    except ProtocolError:
        pass


@settings(max_examples=300, deadline=None)
@given(st.sampled_from(MESSAGES), st.data())
def test_corrupted_valid_messages_raise_protocol_errors_only(message, data):
    payload = bytearray(message.encode())
    for _ in range(data.draw(st.integers(1, 4))):
        index = data.draw(st.integers(0, len(payload) - 1))
        payload[index] = data.draw(st.integers(0, 255))
    cut = data.draw(st.integers(0, len(payload)))
    try:
        type(message).decode(bytes(payload[:cut]))
    except ProtocolError:
        pass


def test_keys_and_info():
    keys = Keys("talos-1")
    assert keys.cmd_effectors == "seiko/talos-1/cmd/effectors" and keys.wrench("left_hand") == "seiko/talos-1/wrench/left_hand"
    assert keys.alive("operator", "alice") == "seiko/talos-1/alive/operator/alice"
    with pytest.raises(ValueError):
        Keys("a/b")
    assert decode_info(encode_info({"preset": "talos"}))["preset"] == "talos"
    with pytest.raises(ProtocolError):
        decode_info(b"{not json")


DOCS = Path(__file__).parents[2] / "docs" / "protocol.md"


def documented_fields(text: str) -> dict[str, list[tuple[str, str]]]:
    """Each ``| field | type | meaning |`` table of the docs, by the first word of the heading
    above it: its (field, type) rows, backticks dropped."""
    tables: dict[str, list[tuple[str, str]]] = {}
    heading, rows = "", None
    for line in text.splitlines():
        if line.startswith("#"):
            heading = line.lstrip("#").split()[0]
        elif line.replace(" ", "") == "|field|type|meaning|":
            rows = tables.setdefault(heading, [])
        elif rows is not None and line.startswith("|"):
            cells = [cell.strip().strip("`") for cell in line.strip("|").split("|")]
            if set(cells[0]) != {"-"}:
                rows.append((cells[0], cells[1]))
        else:
            rows = None
    return tables


def test_the_docs_tables_are_the_schemas():
    """docs/protocol.md has one table per message and nested struct: the schema's fields and
    types, in wire order."""
    schemas = {name: value.SCHEMA for name, value in vars(protocol).items()
               if isinstance(value, type) and isinstance(getattr(value, "SCHEMA", None), Schema)}
    documented = documented_fields(DOCS.read_text())
    assert set(documented) == set(schemas)
    for name, schema in schemas.items():
        assert documented[name] == [(f.name, f.wire.doc) for f in schema.fields], name


def test_nested_errors_name_their_effector_and_enum_codes_stay_the_wire_codes():
    payload = bytearray(MESSAGES[0].encode())
    payload[payload.index(b"right_hand") + len("right_hand")] = 7  # its pose mode
    with pytest.raises(ProtocolError, match="right_hand: unknown pose mode 7"):
        EffectorCommands.decode(bytes(payload))
    assert [p.code for p in ContactPhase] == [0, 1, 2, 3] and ContactPhase("enabled").code == 2
    assert [a.code for a in ContactAction] == [0, 1, 2, 3] and ContactAction("push_off").value == "push_off"
    decoded = Reference.decode(reference().encode())
    assert [e.phase for e in decoded.effectors] == [ContactPhase.ENABLED, ContactPhase.DISABLED]
