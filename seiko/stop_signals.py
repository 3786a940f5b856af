"""SIGINT and SIGTERM as a stop request, and a shutdown that cannot hang.

Every long-running ``seiko`` process stops on Ctrl-C and on SIGTERM (what ``timeout``, systemd
and a dying launcher's ``PR_SET_PDEATHSIG`` send): its loop sees ``stop`` set and shuts down in
order (drives disabled, lease released, summaries written). That shutdown talks to libraries
that can block — a Zenoh query or session close towards a peer that died at the same moment, a
CAN write to a bus that is gone — and a process that hangs there outlives its stack, an orphan
at 500 Hz.

The handler itself never touches ``stop``: Python runs a signal handler in the main thread
between two bytecodes, possibly while that thread holds the event's (non-reentrant) lock — in
``stop.wait()``, or inside the handler's own ``stop.set()`` when a second signal follows the
first — and setting the event there would wait for that lock forever (seen: an adapter that
got two SIGTERMs as its launcher was killed hung until the deadline). The handler puts the
request on a ``queue.SimpleQueue`` (reentrant by design) and a helper thread sets ``stop``.

So the first signal also arms a deadline (``faulthandler.dump_traceback_later``): if the process
has not exited ``grace`` seconds later, every thread's stack is written to stderr (what hung,
for the log) and the process exits with status 1. The deadline runs on a C thread of its own,
so it fires even while a native call holds the interpreter lock.
"""

from __future__ import annotations

import faulthandler
import queue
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
    requests: queue.SimpleQueue[int] = queue.SimpleQueue()

    def set_stop() -> None:
        requests.get()
        stop.set()

    threading.Thread(target=set_stop, name="stop-on-signal", daemon=True).start()

    def request(signum: int, _frame: object) -> None:
        nonlocal armed
        if not armed:  # later signals do not push the deadline back
            faulthandler.dump_traceback_later(grace, exit=True, file=STDERR)
            armed = True
        requests.put(signum)

    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, request)
