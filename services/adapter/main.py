"""``seiko adapter sim|can``: run an adapter process for a robot preset.

``sim`` drives a simulated robot; ``can`` drives CAN joint drives (``can_adapter``, beside this module).
"""

from __future__ import annotations

import argparse
import logging
import threading
import time

from seiko.adapters.adapter import AdapterConfig, AdapterNode
from seiko.protocol import Keys
from seiko.services import session as zsession
from seiko.services import summary as summaries
from seiko.services import usage
from seiko.services.adapter import can_adapter
from seiko.services.loop_arguments import add_loop_arguments
from seiko.stop_signals import stop_on_signals

log = logging.getLogger("seiko.adapter")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    kinds = parser.add_subparsers(dest="kind", required=True)
    sim = kinds.add_parser("sim", help="a simulated robot")
    add_sim_arguments(sim)
    can = kinds.add_parser("can", help="CAN joint drives (any python-can interface)", description=can_adapter.__doc__.strip().split("\n\n")[0])
    can_adapter.add_arguments(can)


def add_sim_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", default="talos", help=usage.preset_help("talos"))
    parser.add_argument("--backend", default="kinematic", choices=["kinematic", "mujoco"],
                        help="simulation backend: kinematic (ideal tracking, the default) or mujoco (physics, "
                             "what the demo stack runs)")
    parser.add_argument("--scenario", metavar="FILE", help="mujoco: add this scenario's props (walls, tables)")
    parser.add_argument("--stop-on-fall", type=float, metavar="S",
                        help="mujoco: exit S seconds (simulated) after the robot falls")
    parser.add_argument("--rate", type=float, default=1000.0, help="loop rate, Hz (default: 1000)")
    parser.add_argument("--watchdog", type=float, default=0.1, help="s without a reference before holding")
    parser.add_argument("--lockstep", action="store_true",
                        help="step the simulation once per reference, with the robot service in lock-step "
                             "(seiko robot --lockstep), instead of in real time")
    add_loop_arguments(parser, AdapterConfig.realtime_priority, below="the robot service's")
    parser.add_argument("--name", default="sim", help="adapter identity (default: sim)")
    parser.add_argument("--summary", metavar="FILE", help="write a JSON run summary here on exit")
    zsession.add_arguments(parser, robot_side=False)


def main(args: argparse.Namespace) -> int:
    if args.kind == "can":
        return can_adapter.run_can(args)
    stop = threading.Event()
    stop_on_signals(stop)
    preset = usage.load_preset(args.preset)
    robot = usage.build_robot(preset)
    # Checked whatever the backend: a misspelt file is a mistake even where props do not apply.
    props = usage.load_scenario(args.scenario).props if args.scenario else ()
    if args.backend == "mujoco":
        from seiko.adapters.sim.mujoco_backend import standing_backend

        backend = standing_backend(preset, props, clock=None if args.lockstep else time.perf_counter)
    else:
        from seiko.adapters.sim.kinematic import KinematicBackend

        backend = KinematicBackend(robot.q_default[robot.nq_base :])
    model = robot.model
    if args.backend == "mujoco" and args.stop_on_fall is not None:
        threading.Thread(target=_stop_after_fall, args=(backend, args.stop_on_fall, stop), daemon=True).start()
    session = zsession.open_session(args)
    node = AdapterNode(
        session,
        Keys(args.robot_id),
        backend,
        model.lowerPositionLimit[robot.nq_base :],
        model.upperPositionLimit[robot.nq_base :],
        model.velocityLimit[robot.nv_base :],
        AdapterConfig(rate=args.rate, watchdog_timeout=args.watchdog, identity=args.name, lockstep=args.lockstep,
                      realtime_priority=args.priority, spin=args.spin),
    )
    try:
        summary = node.run(stop)
    finally:
        node.close()
        zsession.close_session(session)
    if args.backend == "mujoco":
        summary["sim"] = backend.summary()
    log.info("adapter stopped: %s", summaries.dumps(summary))
    if args.summary:
        summaries.write(args.summary, summary)
    return 0


def _stop_after_fall(backend, delay: float, stop: threading.Event) -> None:
    """Set ``stop`` once the simulated robot has been down for ``delay`` s: nothing more to see."""
    while not stop.wait(0.05):
        fall_time = backend.monitor.fall_time
        if fall_time is not None and backend.time >= fall_time + delay:
            log.warning("the robot fell at %.2f s (simulated): stopping", fall_time)
            stop.set()
