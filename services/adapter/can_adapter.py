"""``seiko adapter can``: a robot's joints on CAN drives (any python-can interface).

::

    seiko adapter can --preset go2 --map deploy/can/quadruped_go2_mit.toml            # socketcan, as mapped
    seiko adapter can --preset go2 --map ... --interface zenoh --bus-connect tcp/...  # a CAN-over-Zenoh gateway

The driver enables the drives at start, tracks ``reference`` and falls back to damping, then
disable, when references stop (its own watchdog, the one nearest to the hardware).
"""

from __future__ import annotations

import argparse
import json
import logging
import threading
from pathlib import Path

import can

from seiko.adapters.adapter import AdapterConfig, AdapterNode
from seiko.adapters.can.backend import CanBackend
from seiko.adapters.can.driver import CanJointDriver
from seiko.adapters.can.joint_map import JointMap, JointMapError, load_joint_map
from seiko.protocol import Keys
from seiko.services import session as zsession
from seiko.services import summary as summaries
from seiko.services import usage
from seiko.services.loop_arguments import add_loop_arguments
from seiko.stop_signals import stop_on_signals

log = logging.getLogger("seiko.adapter")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--preset", required=True, help=usage.preset_help(None) + ", whose joints the map drives")
    parser.add_argument("--map", required=True, help="joint map TOML (deploy/can/*.toml)")
    parser.add_argument("--interface", help="python-can interface for every channel (default: the map's)")
    parser.add_argument("--channel-prefix", default="", help="python-can channel = prefix + channel name")
    parser.add_argument("--bus-connect", action="append", help="zenoh CAN interface: endpoint of the gateway")
    parser.add_argument("--bus-listen", action="append", help="zenoh CAN interface: endpoint to listen on")
    parser.add_argument("--rate", type=float, default=500.0, help="reference loop rate, Hz (default: 500)")
    parser.add_argument("--watchdog", type=float, default=0.1, help="s without a reference before holding")
    parser.add_argument("--name", default="can", help="adapter identity (default: can)")
    add_loop_arguments(parser, AdapterConfig.realtime_priority, below="the robot service's")
    parser.add_argument("--enable-timeout", type=float, default=5.0, help="s to wait for every drive to enable")
    parser.add_argument("--driver-rate", type=float, help="CAN exchange rate, Hz (default: the map's)")
    parser.add_argument("--reply-timeout", type=float, help="s without a reply before a joint faults (default: the map's)")
    parser.add_argument("--summary", metavar="FILE", help="write a JSON run summary here on exit")
    zsession.add_arguments(parser, robot_side=False)


def run_can(args: argparse.Namespace) -> int:
    stop = threading.Event()
    stop_on_signals(stop)
    preset = usage.load_preset(args.preset)
    robot = usage.build_robot(preset)
    if not Path(args.map).is_file():
        raise usage.UsageError(f"no such joint map file: {args.map}")
    try:
        joint_map = load_joint_map(args.map)
    except JointMapError as error:
        raise usage.UsageError(f"joint map {error}") from None
    if args.interface:
        options = {}
        if args.interface == "zenoh":
            options = {k: v for k, v in (("connect", args.bus_connect), ("listen", args.bus_listen)) if v}
        joint_map = joint_map.with_buses(args.interface, args.channel_prefix, **options)
    if args.driver_rate:
        joint_map = joint_map.with_driver(rate_hz=args.driver_rate)
    if args.reply_timeout:
        joint_map = joint_map.with_driver(reply_timeout=args.reply_timeout)
    driver = CanJointDriver(joint_map)
    backend = CanBackend(driver, robot.joint_names, robot.nv_base)
    session = zsession.open_session(args)  # first: a mistake there leaves the drives untouched
    try:
        driver.start()
    except can.CanInitializationError as error:  # no such interface or device: the setup, not a bug
        zsession.close_session(session)
        raise usage.UsageError(f"{error}{_bus_hint(joint_map)}") from None
    node = None
    try:
        if not driver.enable(timeout=args.enable_timeout):
            log.error("drives not all enabled: %s", json.dumps(driver.status().faults))
        node = AdapterNode(
            session, Keys(args.robot_id), backend,
            robot.model.lowerPositionLimit[robot.nq_base :], robot.model.upperPositionLimit[robot.nq_base :],
            robot.model.velocityLimit[robot.nv_base :],
            AdapterConfig(rate=args.rate, watchdog_timeout=args.watchdog, identity=args.name,
                          realtime_priority=args.priority, spin=args.spin),
        )
        summary = node.run(stop)
        summary["driver"] = driver.status().as_dict()
    finally:
        if node is not None:
            node.close()
        driver.disable()
        driver.stop()
        zsession.close_session(session)
    log.info("CAN adapter stopped: %s", summaries.dumps({k: v for k, v in summary.items() if k != "driver"}))
    if args.summary:
        summaries.write(args.summary, summary)
    return 0


def _bus_hint(joint_map: JointMap) -> str:
    """What to look at when a SocketCAN bus does not open; nothing to add for other interfaces."""
    if any(channel.interface == "socketcan" for channel in joint_map.channels.values()):
        return " (is the interface up? `ip link show`; without hardware, python -m seiko.adapters.can.emulator)"
    return ""
