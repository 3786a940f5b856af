"""Child processes that die with their parent: no orphans, even when the launcher is killed.

A launcher (``seiko up``, ``seiko demo``, the monitor's viewer server) stops its children
itself on SIGINT and SIGTERM. That cannot work when the launcher is SIGKILLed, crashes in C, or
its terminal goes away: its children, in their own process groups, would be reparented to init
and keep running (a robot service and an adapter at 500 Hz). Linux's ``PR_SET_PDEATHSIG`` asks
the kernel to signal a child when its parent dies, whatever the cause; ``die_with_parent`` sets
it in the child between ``fork`` and ``exec`` (``subprocess.Popen(preexec_fn=...)``).

Why this and not a watchdog: a watchdog thread in every child (polling ``getppid()``) needs code
in each entry point (``seiko`` subcommands, the CAN emulator, the rerun viewer binary, which is
not ours) and acts late; the kernel's signal reaches any executable at once.

Two caveats, both handled by the callers:

- The signal fires when the *thread* that forked the child exits, not the process: spawn from
  the main thread (or from a thread that lives as long as the process).
- ``preexec_fn`` runs Python in the forked child, which is unsafe only if it takes a lock another
  thread held at the fork. The function is resolved before the fork, so the child imports
  nothing, and glibc's ``fork`` resets malloc's locks in the child.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
from collections.abc import Callable

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>

_libc = ctypes.CDLL(None, use_errno=True) if sys.platform.startswith("linux") else None


def die_with_parent(signum: int = signal.SIGTERM) -> Callable[[], None] | None:
    """A ``preexec_fn``: the child gets ``signum`` when this process dies; None off Linux.

    SIGTERM by default: every ``seiko`` process stops cleanly on it (drives disabled, summaries
    written). If the parent is already gone when the child sets it (it died during the fork:
    the kernel would never send it), the child exits before it ever runs.
    """
    if _libc is None:
        return None
    prctl = _libc.prctl
    parent = os.getpid()

    def preexec() -> None:
        prctl(PR_SET_PDEATHSIG, signum, 0, 0, 0)
        if os.getppid() != parent:
            os._exit(1)

    return preexec
