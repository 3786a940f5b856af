"""Command-line options of the processes that run a fixed-rate loop (``seiko robot``, ``seiko adapter``):
its real-time priority and how long it busy-waits before each tick (``seiko.rate_loop``).

On a robot computer the default is what the loop wants: SCHED_FIFO, sleeping to each deadline;
on a core of its own (``isolcpus``), ``--spin-us 300`` also trims the timer's oversleep (a spin
on a shared core keeps the network threads off it: ``seiko.rate_loop``). On a machine shared
with other work (a CI runner, a laptop running several stacks at once) real-time priority starves
everything else: a Talos robot service at 500 Hz keeps much of a core busy, and under SCHED_FIFO
that time is lost to every normally scheduled process, the other stacks' drivers and clients
among them. ``SEIKO_REALTIME=0`` in the environment makes the loops run at normal priority (and
never spin) in every process started with it, ``seiko up``'s children included; an explicit
``--priority`` or ``--spin-us`` still wins.
"""

from __future__ import annotations

import argparse
import os

from seiko.rate_loop import SPIN

REALTIME_VARIABLE = "SEIKO_REALTIME"


def realtime_wanted() -> bool:
    """False when the environment says ``SEIKO_REALTIME=0`` (or ``off``, ``no``, ``false``)."""
    return os.environ.get(REALTIME_VARIABLE, "1").strip().lower() not in ("0", "off", "no", "false")


def add_loop_arguments(parser: argparse.ArgumentParser, priority: int, below: str = "") -> None:
    """``--priority`` (default ``priority``, 0 under ``SEIKO_REALTIME=0``; ``below``: what it stays
    under, for the help) and ``--spin-us`` (as ``args.spin``, in seconds: what ``RateLoop`` takes;
    default ``SPIN``, none)."""
    realtime = realtime_wanted()
    off = "" if realtime else f"; {REALTIME_VARIABLE}=0 is set: 0"
    parser.add_argument("--priority", type=int, default=priority if realtime else 0, metavar="P",
                        help="SCHED_FIFO priority of the loop, 1..99, where permitted (0: normal scheduling; "
                             f"default: {priority}{', below ' + below if below else ''}{off})")
    parser.add_argument("--spin-us", dest="spin", type=lambda us: float(us) * 1e-6, default=SPIN, metavar="US",
                        help="busy-wait this long before each tick instead of sleeping: lower jitter for CPU, "
                             f"on a core of its own only (default: {SPIN * 1e6:.0f}; e.g. 300 with isolcpus)")
