"""Command-line options of the processes that run a fixed-rate loop (``seiko robot``, ``seiko adapter``):
its real-time priority and how long it busy-waits before each tick (``seiko.rate_loop``)."""

from __future__ import annotations

import argparse

from seiko.rate_loop import SPIN


def add_loop_arguments(parser: argparse.ArgumentParser, priority: int, below: str = "") -> None:
    """``--priority`` (default ``priority``; ``below``: what it stays under, for the help) and
    ``--spin-us`` (as ``args.spin``, in seconds: what ``RateLoop`` takes)."""
    parser.add_argument("--priority", type=int, default=priority, metavar="P",
                        help="SCHED_FIFO priority of the loop, 1..99, where permitted (0: normal scheduling; "
                             f"default: {priority}{', below ' + below if below else ''})")
    parser.add_argument("--spin-us", dest="spin", type=lambda us: float(us) * 1e-6, default=SPIN, metavar="US",
                        help="busy-wait this long before each tick instead of sleeping: lower jitter for CPU "
                             f"(default: {SPIN * 1e6:.0f}; 0 on a machine shared with other work)")
