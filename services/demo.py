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
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from adapters.sim.balance import balance_rows
from seiko.scenario import ScenarioError, available_scenarios, load_scenario
from services.launch import DEFAULT_SCENARIO, free_port, resolve_scenario, spawn, stop, tail



def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", help=f"scenario file, or a shipped one by name ({', '.join(available_scenarios())}; "
                        f"default: {DEFAULT_SCENARIO})")
    parser.add_argument("--backend", default="mujoco", choices=["mujoco", "kinematic"],
                        help="simulated robot: mujoco (physics, default) or kinematic (ideal tracking)")
    parser.add_argument("--port", type=int, default=0, help="robot service port on 127.0.0.1 (default: a free one)")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="also run seiko monitor, saving its recording here")
    parser.add_argument("--serve", action="store_true",
                        help="also run seiko monitor with a web viewer on 127.0.0.1 (URL printed)")


def main(args: argparse.Namespace) -> int:
    try:
        scenario_path = resolve_scenario(args.scenario)
        scenario = load_scenario(scenario_path)
    except (ScenarioError, FileNotFoundError) as error:
        print(f"seiko demo: {error}", file=sys.stderr)
        return 2
    port = args.port or free_port()
    endpoint = f"tcp/127.0.0.1:{port}"
    workdir = Path(tempfile.mkdtemp(prefix="seiko-demo-"))
    net = ["--connect", endpoint]
    print(f"seiko demo: {scenario.robot}, scenario {scenario_path.name} ({scenario.duration:.0f} s), "
          f"robot service on {endpoint}, logs in {workdir}")
    robot = spawn(["robot", "--preset", scenario.robot, "--listen", endpoint, "--summary", str(workdir / "robot.json")],
                   workdir / "robot.log")
    # Physics: the scenario's props; one tick per reference (500 Hz), the physics substeps at 2 kHz.
    props = ["--scenario", str(scenario_path), "--rate", "500"] if args.backend == "mujoco" else []
    adapter = spawn(["adapter", "sim", "--preset", scenario.robot, "--backend", args.backend, *props, *net,
                      "--summary", str(workdir / "adapter.json")], workdir / "adapter.log")
    processes = [robot, adapter]
    try:
        monitor = start_monitor(args, net, scenario_path, workdir)
        if monitor is not None:
            processes.append(monitor)
        time.sleep(1.5)  # the robot initializes from the adapter's first joint state
        operator = spawn(["operator", "--input", f"scenario:{scenario_path}", "--exit-at-end", "--name", "demo-operator", *net],
                          workdir / "operator.log")
        processes.append(operator)
        start, printed = time.monotonic(), -1
        interactive = sys.stdout.isatty()  # a terminal gets one updating line, a log a line per 5 s
        while operator.poll() is None:
            elapsed = time.monotonic() - start
            if interactive:
                print(f"\r  running {elapsed:5.1f} / {scenario.duration:.0f} s", end="", flush=True)
            elif int(elapsed // 5) > printed:
                printed = int(elapsed // 5)
                print(f"  running {elapsed:5.1f} / {scenario.duration:.0f} s", flush=True)
            if elapsed > scenario.duration + 30:
                print("\noperator did not finish", file=sys.stderr)
                break
            if robot.poll() is not None or adapter.poll() is not None:
                print("\na process exited early", file=sys.stderr)
                break
            time.sleep(0.5)
        if interactive:
            print()
    finally:
        codes = [stop(p) for p in reversed(processes)]
    try:
        robot_summary = json.loads((workdir / "robot.json").read_text())
        adapter_summary = json.loads((workdir / "adapter.json").read_text())
    except (OSError, json.JSONDecodeError) as error:
        print(f"summaries missing ({error}); see the logs in {workdir}", file=sys.stderr)
        for name in ("robot", "adapter", "operator"):
            print(f"--- {name}.log (tail) ---\n" + tail(workdir / f"{name}.log"), file=sys.stderr)
        return 1
    print(format_summary(robot_summary, adapter_summary))
    operator_log = (workdir / "operator.log").read_text()
    rejected = operator_log.count("robot rejected")
    print(f"  operator rejections logged        {rejected}")
    if args.rerun:
        print(f"  dashboard recording               {args.rerun}  (open it: rerun {args.rerun})")
    ok = robot_summary["faults"] == 0 and robot_summary["infeasible"] == 0 and all(c == 0 for c in codes)
    ok = ok and not adapter_summary.get("sim", {}).get("balance", {}).get("fell", False)
    return 0 if ok else 1


def start_monitor(
    args: argparse.Namespace, net: list[str], scenario_path: Path, workdir: Path
) -> subprocess.Popen | None:
    """``seiko monitor`` with the sinks asked for, once it draws (so the recording starts with the
    script); ``None`` when no dashboard was asked for."""
    sinks = ["--save", args.rerun] if args.rerun else []
    if args.serve:
        from services.monitor import viewer_urls

        grpc_port, web_port = free_port(), free_port()
        sinks += ["--serve", "--grpc-port", str(grpc_port), "--web-port", str(web_port)]
        web, grpc = viewer_urls(grpc_port, web_port)
        print(f"  dashboard: {web}  (native viewer: rerun {grpc})")
    if not sinks:
        return None
    log_path = workdir / "monitor.log"
    monitor = spawn(["monitor", *net, "--scenario", str(scenario_path), *sinks], log_path)
    deadline = time.monotonic() + 30.0
    while monitor.poll() is None and time.monotonic() < deadline and "monitoring" not in log_path.read_text():
        time.sleep(0.2)
    return monitor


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
        ("adapter watchdog trips", f"{adapter['watchdog_trips']}"),
    ]
    if "sim" in adapter:
        rows += balance_rows(adapter["sim"]["balance"])
        rows.append(("physics: CPU cost", f"{adapter['sim']['cpu_per_sim_second']:.2f} s per simulated s"))
    width = max(len(name) for name, _ in rows)
    return "\n".join(["summary"] + [f"  {name:<{width}}   {value}" for name, value in rows])


