"""``seiko freeze``: the supervisor's emergency freeze — take every effector, hold every target.

With the robot's supervisor key (the file ``seiko robot --supervisor-key FILE`` made, or a copy
of it), it acquires the lease of every effector as the supervisor: their holders lose them at
once, and the robot holds every target where it is. It keeps the lease while it runs (a holder
must be heard: it streams empty commands) and releases it when interrupted; operators may then
acquire again. Preempted in turn (another supervisor), it says so and exits.
"""

from __future__ import annotations

import argparse
import logging
import os
import threading

from seiko.protocol import Keys
from seiko.services import session as zsession
from seiko.services.operator.client import OperatorClient
from seiko.services.supervisor_key import SupervisorKeyError, read
from seiko.stop_signals import stop_on_signals

log = logging.getLogger("seiko.freeze")

PERIOD = 0.1  # s between the empty commands that keep the lease (its idle timeout is 2 s)


def hold(client: OperatorClient, stop: threading.Event) -> int:
    """Take everything, keep it until ``stop``; 1 if refused or preempted."""
    if not client.acquire(timeout=5.0):
        log.error("the freeze was refused (see the reason above)")
        return 1
    log.warning("FROZEN: %s holds every effector of %s; Ctrl-C releases them", client.identity, client.keys.prefix)
    confirmed = False  # by a status: the newest one may still predate the grant
    while not stop.wait(PERIOD):
        client.send_effectors([])
        for event in client.drain_events():
            log.info("robot: %s", event)
        status = client.latest_status()
        if status is None:
            continue
        if client.holds_its_lease(status):
            confirmed = True
        elif confirmed:
            log.error("the freeze ended: %s no longer holds every effector (held by %s)", client.identity,
                      status.lease_holder or "nobody")
            return 1
    client.release()
    log.info("released: operators may acquire again")
    return 0


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--key", required=True, metavar="FILE", help="the robot's supervisor key file")
    parser.add_argument("--name", default=None, help="supervisor identity (default: supervisor-<pid>)")
    zsession.add_arguments(parser, robot_side=False)


def main(args: argparse.Namespace) -> int:
    try:
        key = read(args.key)
    except SupervisorKeyError as error:
        log.error("%s", error)
        return 2
    stop = threading.Event()
    stop_on_signals(stop)
    session = zsession.open_session(args)
    client = OperatorClient(session, Keys(args.robot_id), args.name or f"supervisor-{os.getpid()}", supervisor_key=key)
    try:
        return hold(client, stop)
    finally:
        client.close()
        zsession.close_session(session)
