"""The ``seiko`` command line: one entry point, one subcommand per tool or process."""

from __future__ import annotations

import argparse
import logging
import sys

from seiko.preset import available_presets
from seiko.solvers import DEFAULT_SOLVER, SOLVERS


def _retarget(args: argparse.Namespace) -> int:
    from services.retarget import main

    return main(args.scenario, args.log, args.solver)


def _bench(args: argparse.Namespace) -> int:
    from services.bench import main

    return main(args.robot, args.solver, args.json, args.steps, args.e2e, args.seconds)


def _robot(args: argparse.Namespace) -> int:
    from services.robot import main

    return main(args)


def _operator(args: argparse.Namespace) -> int:
    from services.operator import main

    return main(args)


def _adapter(args: argparse.Namespace) -> int:
    from services.adapter_cli import main

    return main(args)


def _demo(args: argparse.Namespace) -> int:
    from services.demo import main

    return main(args)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="seiko", description="Feasible multi-contact teleoperation (SEIKO)")
    parser.add_argument("-v", "--verbose", action="store_true", help="debug logging")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("retarget", help="run a scenario offline and print a summary")
    p.add_argument("scenario", help="scenario TOML file")
    p.add_argument("--log", help="write the run to this NPZ file")
    p.add_argument("--solver", choices=SOLVERS, default=DEFAULT_SOLVER)
    p.set_defaults(func=_retarget)

    p = sub.add_parser("bench", help="time whole retargeting steps")
    p.add_argument("--robot", action="append", choices=available_presets(), help="only these robots (repeatable)")
    p.add_argument("--solver", choices=SOLVERS, default=DEFAULT_SOLVER)
    p.add_argument("--steps", type=int, default=3000, help="timed steps per configuration")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--e2e", action="store_true", help="end-to-end latency and loop jitter over Zenoh (3 processes)")
    p.add_argument("--seconds", type=float, default=15.0, help="duration of the --e2e run")
    p.set_defaults(func=_bench)

    from services import adapter_cli, demo, operator, robot

    p = sub.add_parser("robot", help="the robot-side service: SEIKO at a fixed rate over Zenoh")
    robot.add_arguments(p)
    p.set_defaults(func=_robot)

    p = sub.add_parser("operator", help="the operator-side process")
    operator.add_arguments(p)
    p.set_defaults(func=_operator)

    p = sub.add_parser("adapter", help="an adapter: simulated robot or CAN drives")
    adapter_cli.add_arguments(p)
    p.set_defaults(func=_adapter)

    p = sub.add_parser("demo", help="robot + simulated robot + scripted operator on this machine")
    demo.add_arguments(p)
    p.set_defaults(func=_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(
        level=logging.DEBUG if args.verbose else logging.INFO,
        format="%(asctime)s %(levelname)s %(name)s: %(message)s",
    )
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
