"""``seiko demo``: the whole stack on one machine, over Zenoh on loopback.

It is ``seiko up`` on the shipped demo stack (``stacks/demo.toml``): the robot service, a
simulated robot (adapter) and a scripted operator playing the shipped scenario (reach far beyond
feasibility, make a hand contact, lift a foot) as separate processes; it waits for the script to
end, stops everything and prints a summary: control steps, solve time, end-to-end latency
(operator send → reference at the adapter), loop jitter, the worst feasibility margins and the
fault count. With ``--rerun FILE.rrd`` or ``--serve`` it also runs ``seiko monitor`` (the Rerun
dashboard) on the same endpoint, stopped with the others. The options override the stack file's.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from seiko.services.launch import up
from seiko.services.launch.local_stack import add_scenario_argument, load_scenario_argument
from seiko.services.launch.stack_file import MonitorSection, load_stack

DEMO_STACK = "demo"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--backend", choices=["mujoco", "kinematic"],
                        help="simulated robot: mujoco (physics, the demo stack's) or kinematic (ideal tracking)")
    parser.add_argument("--port", type=int, default=0, help="robot service port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="also run seiko monitor, saving its recording here")
    parser.add_argument("--serve", action="store_true",
                        help="also run seiko monitor with a web viewer on 127.0.0.1 (URL printed)")


def main(args: argparse.Namespace) -> int:
    stack = load_stack(DEMO_STACK)
    if args.scenario:
        loaded = load_scenario_argument(args.scenario, "demo")
        if loaded is None:
            return 2
        path, scenario = loaded
        # The scenario names its robot: `seiko demo --scenario go2_step` runs Go2.
        stack = replace(stack, robot=replace(stack.robot, preset=scenario.robot),
                        operator=replace(stack.operator, scenario_path=path, scenario=scenario))
    if args.backend:
        stack = replace(stack, adapter=replace(stack.adapter, backend=args.backend))
    if args.rerun or args.serve:
        stack = replace(stack, monitor=MonitorSection(Path(args.rerun).resolve() if args.rerun else None, args.serve))
    if args.port:
        stack = replace(stack, port=args.port)
    return up.run(stack, "demo")
