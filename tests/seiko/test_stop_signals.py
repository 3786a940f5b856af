"""``stop_on_signals`` in a real child process: SIGTERM sets the stop request, a clean shutdown
exits as it likes, and a shutdown that hangs is ended by the deadline with its stacks written."""

from __future__ import annotations

import signal
import subprocess
import sys

from harness import wait_until

CHILD = """
import sys, threading
from seiko.stop_signals import stop_on_signals

stop = threading.Event()
stop_on_signals(stop, grace=float(sys.argv[1]))
if sys.argv[2] == "signal-inside-the-event":
    import signal
    # What stop.wait() and stop.set() do for a few bytecodes: hold the event's lock. Signals
    # arriving then run their handler right here, in this thread.
    with stop._cond:
        signal.raise_signal(signal.SIGTERM)
        signal.raise_signal(signal.SIGINT)
print("ready", flush=True)
stop.wait()

def shutdown_that_hangs():
    lock = threading.Lock()
    lock.acquire()
    lock.acquire()  # never returns: a peer that will not answer

if sys.argv[2] == "hang":
    shutdown_that_hangs()
print("stopped cleanly", flush=True)
"""


def child(grace: float, shutdown: str) -> subprocess.Popen:
    process = subprocess.Popen([sys.executable, "-c", CHILD, str(grace), shutdown],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    assert process.stdout.readline() == "ready\n"
    return process


def test_sigterm_stops_cleanly_with_the_exit_status_of_the_shutdown():
    process = child(grace=60.0, shutdown="clean")
    process.send_signal(signal.SIGTERM)
    out, err = process.communicate(timeout=60)
    assert process.returncode == 0 and out == "stopped cleanly\n", (out, err)
    assert "Timeout" not in err


def test_a_shutdown_that_hangs_is_ended_by_the_deadline_and_says_where():
    process = child(grace=0.5, shutdown="hang")
    process.send_signal(signal.SIGTERM)
    assert wait_until(lambda: process.poll() is not None, timeout=60.0, period=0.05)
    out, err = process.communicate()
    assert process.returncode == 1 and "stopped cleanly" not in out
    assert "Timeout (0:00:00.500000)!" in err and "shutdown_that_hangs" in err, err


def test_a_second_signal_does_not_push_the_deadline_back():
    """Ctrl-C pressed again and again on a hung process still ends it ``grace`` after the first."""
    process = child(grace=1.0, shutdown="hang")
    process.send_signal(signal.SIGTERM)
    # Signals keep coming, each a tenth of the grace after the last; were each to re-arm the
    # deadline, it would never fire while they come.
    assert wait_until(lambda: process.send_signal(signal.SIGINT) or process.poll() is not None, 60.0, 0.1)
    assert process.returncode == 1, process.communicate()


def test_signals_while_the_event_is_held_still_stop_the_process():
    """A handler that set the event itself would wait for the lock its own thread holds."""
    # Read whole (not through ``child``): both lines come at once, and a readline's buffer would
    # keep the second from ``communicate``.
    process = subprocess.run([sys.executable, "-c", CHILD, "5.0", "signal-inside-the-event"],
                             capture_output=True, text=True, timeout=60)
    assert process.returncode == 0 and process.stdout == "ready\nstopped cleanly\n", process
    assert "Timeout" not in process.stderr
