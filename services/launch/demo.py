"""``seiko demo``: the whole stack on one machine, over Zenoh on loopback.

It starts the robot service, a simulated robot (adapter) and a scripted operator playing the
shipped scenario (reach far beyond feasibility, make a hand contact, lift a foot) as separate
processes, waits for the script to end, stops everything and prints a summary: control steps,
solve time, end-to-end latency (operator send → reference at the adapter), loop jitter, the worst
feasibility margins and the fault count. With ``--rerun FILE.rrd`` or ``--serve`` it also runs
``seiko monitor`` (the Rerun dashboard) on the same endpoint, stopped with the others.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from seiko.adapters.sim.balance import balance_rows
from seiko.services.launch.local_stack import LocalStack, add_scenario_argument, free_port, load_scenario_argument



def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--backend", default="mujoco", choices=["mujoco", "kinematic"],
                        help="simulated robot: mujoco (physics, default) or kinematic (ideal tracking)")
    parser.add_argument("--port", type=int, default=0, help="robot service port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="also run seiko monitor, saving its recording here")
    parser.add_argument("--serve", action="store_true",
                        help="also run seiko monitor with a web viewer on 127.0.0.1 (URL printed)")


def main(args: argparse.Namespace) -> int:
    loaded = load_scenario_argument(args.scenario, "demo")
    if loaded is None:
        return 2
    scenario_path, scenario = loaded
    stack = LocalStack(Path(tempfile.mkdtemp(prefix="seiko-demo-")), args.port)
    print(f"seiko demo: {scenario.robot}, scenario {scenario_path.name} ({scenario.duration:.0f} s), "
          f"robot service on {stack.endpoint}, logs in {stack.workdir}")
    stack.robot(scenario.robot)
    # Physics: the scenario's props; one tick per reference (500 Hz), the physics substeps at 2 kHz.
    props = ["--scenario", str(scenario_path), "--rate", "500"] if args.backend == "mujoco" else []
    stack.adapter(scenario.robot, "--backend", args.backend, *props)
    interactive = sys.stdout.isatty()  # a terminal gets one updating line, a log a line per 5 s
    printed = -1

    def progress(elapsed: float) -> None:
        nonlocal printed
        if interactive:
            print(f"\r  running {elapsed:5.1f} / {scenario.duration:.0f} s", end="", flush=True)
        elif int(elapsed // 5) > printed:
            printed = int(elapsed // 5)
            print(f"  running {elapsed:5.1f} / {scenario.duration:.0f} s", flush=True)

    try:
        start_monitor(args, stack, scenario_path)
        time.sleep(1.5)  # the robot initializes from the adapter's first joint state
        stack.operator(scenario_path, "demo-operator")
        early = stack.wait_for_operator(scenario.duration + 30, progress, period=0.5)
        if interactive:
            print()
        if early:
            print(f"the run ended early: {early}", file=sys.stderr)
    finally:
        codes = stack.stop()
    robot_summary, adapter_summary = stack.summary("robot"), stack.summary("adapter")
    if robot_summary is None or adapter_summary is None:
        print(f"summaries missing; see the logs in {stack.workdir}\n{stack.log_tails()}", file=sys.stderr)
        return 1
    print(format_summary(robot_summary, adapter_summary))
    operator_log = (stack.workdir / "operator.log").read_text()
    rejected = operator_log.count("robot rejected")
    print(f"  operator rejections logged        {rejected}")
    if args.rerun:
        print(f"  dashboard recording               {args.rerun}  (open it: rerun {args.rerun})")
    ok = robot_summary["faults"] == 0 and robot_summary["infeasible"] == 0 and all(c == 0 for c in codes.values())
    ok = ok and not adapter_summary.get("sim", {}).get("balance", {}).get("fell", False)
    return 0 if ok else 1


def start_monitor(args: argparse.Namespace, stack: LocalStack, scenario_path: Path) -> None:
    """``seiko monitor`` with the sinks asked for, once it draws (so the recording starts with the
    script); nothing when no dashboard was asked for."""
    sinks = ["--save", args.rerun] if args.rerun else []
    if args.serve:
        from seiko.services.monitor.monitor import viewer_urls

        grpc_port, web_port = free_port(), free_port()
        sinks += ["--serve", "--grpc-port", str(grpc_port), "--web-port", str(web_port)]
        web, grpc = viewer_urls(grpc_port, web_port)
        print(f"  dashboard: {web}  (native viewer: rerun {grpc})")
    if not sinks:
        return
    monitor = stack.start("monitor", ["monitor", "--scenario", str(scenario_path), *sinks])
    log_path = stack.workdir / "monitor.log"
    deadline = time.monotonic() + 30.0
    while monitor.poll() is None and time.monotonic() < deadline and "monitoring" not in log_path.read_text():
        time.sleep(0.2)


def format_summary(robot: dict, adapter: dict) -> str:
    worst = robot["worst"]
    rows = [
        ("control steps", f"{robot['ticks']}  (references published: {robot['published']}, overruns: {robot['overruns']})"),
        ("step time (retargeting)", "p50 {:.0f} us   p99 {:.0f} us".format(*robot["step_time_us"])),
        ("QP solve time", "p50 {:.0f} us   p99 {:.0f} us".format(*robot["solve_time_us"])),
        ("end-to-end latency", "p50 {:.2f} ms   p99 {:.2f} ms   ({} commands)".format(*adapter["latency_ms"], adapter["commands_seen"])),
        ("loop period jitter", f"p99 {robot['period_jitter_p99_us']:.0f} us"),
        ("worst torque ratio", f"{worst['torque_ratio']:.4f}"),
        ("worst friction ratio", f"{worst['friction_ratio']:.4f}"),
        ("worst CoP ratio", f"{worst['cop_ratio']:.4f}"),
        ("worst base residual", f"{worst['base_residual']:.2e} N"),
        ("infeasible references", f"{robot['infeasible']}"),
        ("faults", f"{robot['faults']}"),
        ("QP solver fallbacks", f"{robot['solver_fallbacks']}  (solved by the fallback unless also a fault)"),
        ("adapter watchdog trips", f"{adapter['watchdog_trips']}"),
    ]
    if "sim" in adapter:
        rows += balance_rows(adapter["sim"]["balance"])
        rows.append(("physics: CPU cost", f"{adapter['sim']['cpu_per_sim_second']:.2f} s per simulated s"))
    width = max(len(name) for name, _ in rows)
    return "\n".join(["summary"] + [f"  {name:<{width}}   {value}" for name, value in rows])


