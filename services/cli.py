"""The ``seiko`` command line: one entry point, one subcommand per tool or process.

Each subcommand lives in its own module with ``add_arguments(parser)`` and ``main(args) -> int``;
``SUBCOMMANDS`` lists them. A ``UsageError`` from a subcommand (``seiko.services.usage``) ends
it with one line, ``seiko <command>: <message>``, and exit code 2.

``kill -USR1 <pid>`` makes any ``seiko`` process write every thread's stack to its stderr and
carry on: where a process that seems stuck is.

Every ``seiko`` process runs numpy's BLAS on one thread, unless ``OPENBLAS_NUM_THREADS`` in the
environment says otherwise (``BLAS_THREADS``).
"""

from __future__ import annotations

import argparse
import faulthandler
import importlib
import logging
import os
import signal
import sys

# Set before anything imports numpy. OpenBLAS starts a thread per core and splits a product as
# small as the QP's 46 x 50 Hessian across them: 3 % more instructions per Talos step (callgrind),
# and a product that can wait for a core which the simulator or the drivers hold.
BLAS_THREADS = "1"
os.environ.setdefault("OPENBLAS_NUM_THREADS", BLAS_THREADS)

from seiko.stop_signals import STDERR  # noqa: E402 - after the BLAS setting, as every import

SUBCOMMANDS = [
    # (name, module, help)
    ("retarget", "seiko.services.tools.retarget", "run a scenario offline and print a summary"),
    ("preset", "seiko.services.tools.preset", "check a robot preset: its model, limits, effectors, standing and warnings"),
    ("bench", "seiko.services.tools.bench", "time whole retargeting steps (or --e2e: latency over Zenoh)"),
    ("robot", "seiko.services.robot.service", "the robot-side service: SEIKO at a fixed rate over Zenoh"),
    ("operator", "seiko.services.operator.main", "the operator-side process"),
    ("freeze", "seiko.services.operator.freeze", "the supervisor's emergency freeze: take every effector, hold every target"),
    ("adapter", "seiko.services.adapter.main", "an adapter: simulated robot or CAN drives"),
    ("router", "seiko.services.router", "a Zenoh router: the hub of a multi-machine deployment (TLS, access control)"),
    ("up", "seiko.services.launch.up", "start the processes a stack file describes; stop them all on Ctrl-C"),
    ("demo", "seiko.services.launch.demo", "robot + simulated robot + scripted operator on this machine"),
    ("monitor", "seiko.services.monitor.monitor", "the Rerun dashboard of a running robot (file, web or native viewer)"),
    ("compare", "seiko.services.launch.compare", "the demo through SEIKO and through plain IK in physics: balance side by side"),
]


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Every subcommand by name and help; only ``command``'s module is imported (its arguments
    and entry point), so that a process loads what it runs: ``seiko robot`` does not import
    Rerun or MuJoCo, and each process of a stack starts in a fraction of the time."""
    parser = argparse.ArgumentParser(prog="seiko", description="Feasible multi-contact teleoperation (SEIKO)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)
    for name, module_name, help_text in SUBCOMMANDS:
        subparser = sub.add_parser(name, help=help_text)
        if name == command:
            module = importlib.import_module(module_name)
            subparser.description = (module.__doc__ or "").strip().split("\n\n")[0]
            module.add_arguments(subparser)
            subparser.set_defaults(func=module.main)
    return parser


def requested_command(argv: list[str]) -> str | None:
    """The subcommand ``argv`` names: its first word that is not an option (the top-level
    options take no value)."""
    return next((word for word in argv if not word.startswith("-")), None)


def main(argv: list[str] | None = None) -> int:
    faulthandler.register(signal.SIGUSR1, file=STDERR, all_threads=True)
    try:
        return run_subcommand(argv)
    except KeyboardInterrupt:
        # Ctrl-C where no handler of the command's own takes it: the long-running commands stop
        # cleanly on SIGINT (and write their summaries) once they have started; before that they
        # are importing or loading and have nothing to summarize. An interrupt is not a bug.
        return 130


def run_subcommand(argv: list[str] | None) -> int:
    """Parse, configure logging and run the subcommand; a ``UsageError`` becomes one line."""
    # Imported here, like the subcommands, so that a Ctrl-C while they load (a second or more:
    # Pinocchio, Zenoh, Rerun) is inside main's guard.
    from seiko.services.usage import UsageError

    argv = sys.argv[1:] if argv is None else argv
    args = build_parser(requested_command(argv)).parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    try:
        return args.func(args)
    except UsageError as error:
        # One line whatever the message: a list of problems (a joint map's) is joined.
        message = "; ".join(line.strip() for line in str(error).splitlines() if line.strip())
        print(f"seiko {args.command}: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
