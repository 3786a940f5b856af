"""SIGINT and SIGTERM as a stop request, and a shutdown that cannot hang.

Every long-running ``seiko`` process stops on Ctrl-C and on SIGTERM (what ``timeout``, systemd
and a dying launcher's ``PR_SET_PDEATHSIG`` send): its loop sees ``stop`` set and shuts down in
order (drives disabled, lease released, summaries written). That shutdown talks to libraries
that can block — a Zenoh query or session close towards a peer that died at the same moment, a
CAN write to a bus that is gone — and a process that hangs there outlives its stack, an orphan
at 500 Hz.

So the first signal also arms a deadline (``faulthandler.dump_traceback_later``): if the process
has not exited ``grace`` seconds later, every thread's stack is written to stderr (what hung,
for the log) and the process exits with status 1. The deadline runs on a C thread of its own,
so it fires even while a native call holds the interpreter lock.
"""

from __future__ import annotations

import faulthandler
import signal
import threading

SHUTDOWN_GRACE = 20.0  # s: well above the slowest clean shutdown seen (a CAN adapter's, ~2 s)
# The process's standard error as a descriptor: the log a launcher reads, whatever ``sys.stderr``
# has become meanwhile (a capture without a descriptor, in tests that call a ``main``).
STDERR = 2


def stop_on_signals(stop: threading.Event, grace: float = SHUTDOWN_GRACE) -> None:
    """SIGINT and SIGTERM set ``stop``; the first of them arms the ``grace`` s deadline.

    Call from the main thread (Python delivers signals there).
    """

    armed = False

    def request(_signum: int, _frame: object) -> None:
        nonlocal armed
        if not armed:  # later signals do not push the deadline back
            faulthandler.dump_traceback_later(grace, exit=True, file=STDERR)
            armed = True
        stop.set()

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request)
