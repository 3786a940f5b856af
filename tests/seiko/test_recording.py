"""The session format: every message kind written and read back exactly, and errors that name
the line and the field."""

from __future__ import annotations

import json

import numpy as np
import pytest

from seiko.contact import ContactAction
from seiko.protocol import EffectorCommand, PoseMode, WrenchFrame
from seiko.recording import (
    BaseWrenchMessage,
    ContactMessage,
    EffectorsMessage,
    PushMessage,
    RecordingError,
    SessionHeader,
    applied_line,
    header_line,
    message_line,
    parse_recording,
)

HEADER = SessionHeader("robot", "talos", 500.0, "alice", "keyboard", "wall", 1767000000.25, 5120)


def text(*messages) -> str:
    return "\n".join([header_line(HEADER), *(message_line(m) for m in messages)]) + "\n"


def test_every_message_kind_reads_back_as_it_was_written_to_the_last_bit():
    awkward = 0.1 + 0.2  # 0.30000000000000004: a float that a rounding writer would change
    commands = (
        EffectorCommand("left_hand", PoseMode.ABSOLUTE, False, np.array([awkward, -1e-17, 1.0]),
                        np.array([0.0, 0.0, np.sin(0.3), np.cos(0.3)])),
        EffectorCommand("right_hand", PoseMode.RELATIVE, True, np.array([0.1, 0.2, 0.3]), np.array([0.0, 0.0, 0.0, 1.0])),
        EffectorCommand("left_foot", PoseMode.NONE, linear_velocity=np.array([0.05, 0.0, 0.0]),
                        angular_velocity=np.array([0.0, 0.0, 0.2]), normal_force_rate=-10.0),
    )
    messages = (
        EffectorsMessage(0.0, commands),
        EffectorsMessage(0.01, ()),
        ContactMessage(1.5, "left_hand", ContactAction.ENABLE),
        BaseWrenchMessage(2.0, (0.0, 0.0, -50.0, 0.0, 0.0, awkward), WrenchFrame.LOCAL),
        PushMessage(3.0, "right_hand", (20.0, 0.0, 0.0, 0.0, 0.0, 0.0)),
    )
    recording = parse_recording(text(*messages))
    assert recording.header == HEADER
    assert recording.duration == 3.0
    read = recording.messages
    assert [type(m) for m in read] == [type(m) for m in messages]
    for got, sent in zip(read[0].commands, commands):
        assert (got.name, got.mode, got.clutch, got.normal_force_rate) == (sent.name, sent.mode, sent.clutch, sent.normal_force_rate)
        for field in ("position", "orientation", "linear_velocity", "angular_velocity"):
            assert np.array_equal(getattr(got, field), getattr(sent, field)), field
    assert read[1].commands == ()
    assert read[2:] == messages[2:]


def test_a_line_leaves_out_the_rates_and_clutch_it_does_not_use():
    line = json.loads(message_line(EffectorsMessage(0.5, (EffectorCommand("left_hand", PoseMode.ABSOLUTE),))))
    assert line == {"t": 0.5, "effectors": [{"name": "left_hand", "mode": "absolute", "position": [0.0, 0.0, 0.0],
                                             "orientation": [0.0, 0.0, 0.0, 1.0]}]}


def test_applied_lines_give_each_message_the_robot_tick_that_applied_it():
    lines = [
        header_line(HEADER),
        message_line(EffectorsMessage(0.0, (), seq=7)),
        message_line(EffectorsMessage(0.01, (), seq=8)),  # overtaken within a tick: no tick of its own
        message_line(ContactMessage(0.015, "left_hand", ContactAction.ENABLE, seq=9)),
        message_line(EffectorsMessage(0.02, (), seq=10)),
        applied_line(0.05, [(7, 5126), (9, 5131), (10, 5131)]),
        message_line(PushMessage(0.06, "right_hand", (1.0, 0.0, 0.0, 0.0, 0.0, 0.0))),
    ]
    read = parse_recording("\n".join(lines)).messages
    assert [(getattr(m, "seq", None), getattr(m, "tick", None)) for m in read] == [
        (7, 5126), (8, None), (9, 5131), (10, 5131), (None, None)]
    assert json.loads(lines[5]) == {"t": 0.05, "applied": [[7, 5126], [9, 5131], [10, 5131]]}


def test_a_version_1_file_without_seq_or_applied_lines_still_reads():
    header = json.dumps({**json.loads(header_line(HEADER)), "version": 1})
    read = parse_recording(header + '\n{"t": 1.5, "contact": "left_hand", "action": "enable"}\n').messages
    assert read == (ContactMessage(1.5, "left_hand", ContactAction.ENABLE),)


@pytest.mark.parametrize("line, says", [
    ('{"t": 1.0, "applied": [[1, 2, 3]]}', "3: field 'applied' must be a list of [seq, tick] pairs"),
    ('{"t": 1.0, "applied": [[1, -2]]}', "3: field 'applied' must be a list of [seq, tick] pairs"),
    ('{"t": 1.0, "seq": 1.5, "contact": "left_hand", "action": "enable"}', "3: field 'seq' must be a sequence number"),
    ('{"t": 1.0, "contact": "left_hand", "action": "grab"}', "3: field 'action' must be one of enable"),
    ('{"t": -1.0, "contact": "left_hand", "action": "enable"}', "3: field 't'"),
    ('{"t": 0.5, "contact": "left_hand", "action": "enable"}', "3: t = 0.5 goes back in time"),
    ('{"t": 1.0, "push": "left_hand", "wrench": [1, 2]}', "3: field 'wrench' must be 6 finite numbers"),
    ('{"t": 1.0, "effectors": [{"name": "left_hand", "mode": "sideways"}]}', "3: effectors[0]: field 'mode'"),
    ('{"t": 1.0, "effectors": [{"name": "left_hand", "mode": "absolute", "position": [0, 0, NaN], '
     '"orientation": [0, 0, 0, 1]}]}', "3: effectors[0]: field 'position' must be 3 finite numbers"),
    ('{"t": 1.0, "wave": "hello"}', "3: a message needs"),
    ('[1, 2]', "3: a line is a JSON object"),
    ('{"t": 1.0,', "3: not JSON"),
])
def test_a_malformed_line_is_named_by_its_number_and_field(line, says):
    good = message_line(ContactMessage(0.8, "left_hand", ContactAction.DISABLE))
    with pytest.raises(RecordingError) as error:
        parse_recording("\n".join([header_line(HEADER), good, line]), source=None)
    assert f"<recording>:{says}" in str(error.value)


@pytest.mark.parametrize("change, says", [
    ({"format": "something"}, "not a seiko session"),
    ({"version": 3}, "session format version 3, this build reads 1 and 2"),
    ({"clock": "sundial"}, "field 'clock'"),
    ({"rate_hz": 0}, "field 'rate_hz'"),
    ({"robot_ticks": -3}, "field 'robot_ticks'"),
])
def test_a_bad_header_is_said_in_one_line(change, says):
    header = {**json.loads(header_line(HEADER)), **change}
    with pytest.raises(RecordingError, match=says):
        parse_recording(json.dumps(header) + "\n")
    with pytest.raises(RecordingError, match="empty"):
        parse_recording("\n\n")
