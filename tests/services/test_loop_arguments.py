"""``--priority`` and ``--spin-us``: the product's real-time defaults, and ``SEIKO_REALTIME=0``."""

from __future__ import annotations

import argparse

import pytest

from seiko.rate_loop import SPIN
from seiko.services.loop_arguments import add_loop_arguments


def parse(*argv: str) -> argparse.Namespace:
    parser = argparse.ArgumentParser()
    add_loop_arguments(parser, 50)
    return parser.parse_args(argv)


def test_by_default_the_loop_is_real_time_and_sleeps_to_its_deadlines(monkeypatch):
    monkeypatch.delenv("SEIKO_REALTIME", raising=False)
    args = parse()
    assert (args.priority, args.spin) == (50, SPIN) and SPIN == 0.0
    assert parse("--spin-us", "300").spin == pytest.approx(300e-6)  # on a core of its own


@pytest.mark.parametrize("value", ["0", "off", "No", "false"])
def test_seiko_realtime_0_turns_both_defaults_off(monkeypatch, value):
    monkeypatch.setenv("SEIKO_REALTIME", value)
    args = parse()
    assert (args.priority, args.spin) == (0, 0.0)


def test_explicit_options_win_over_the_environment(monkeypatch):
    monkeypatch.setenv("SEIKO_REALTIME", "0")
    args = parse("--priority", "40", "--spin-us", "100")
    assert args.priority == 40
    assert args.spin == pytest.approx(100e-6)
    monkeypatch.setenv("SEIKO_REALTIME", "1")
    assert parse("--priority", "0").priority == 0
