"""The launcher's console: log lines behind their process's name, the status line in a file."""

from __future__ import annotations

import io

from seiko.services.launch.console import Console, LogFollower


def test_a_follower_returns_complete_lines_only_until_the_end(tmp_path):
    path = tmp_path / "robot.log"
    follower = LogFollower(path)
    assert follower.read() == []  # not written yet
    path.write_text("one\ntw")
    assert follower.read() == ["one"]
    with open(path, "a") as log:
        log.write("o\nthree")
    assert follower.read() == ["two"]
    assert follower.read(final=True) == ["three"]


def test_logs_are_prefixed_and_a_file_gets_the_status_line_now_and_then(tmp_path):
    out = io.StringIO()  # not a terminal: no colour, no carriage returns
    console = Console(out, status_period=3600.0)
    (tmp_path / "robot.log").write_text("running talos\n")
    (tmp_path / "operator.log").write_text("holds the lease\n")
    console.follow("robot", tmp_path / "robot.log")
    console.follow("operator", tmp_path / "operator.log")
    console.set_status("robot running  500 Hz")
    console.pump()
    console.set_status("robot running  499 Hz")  # within the period: not printed again
    console.finish()
    assert out.getvalue() == (
        "robot running  500 Hz\n"
        "robot    | running talos\n"
        "operator | holds the lease\n"
    )
