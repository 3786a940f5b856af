"""``seiko compare``: the same scripted commands through SEIKO and through plain IK, in physics.

Runs a scenario twice through real processes on loopback — the robot service, the MuJoCo
simulated robot (with the scenario's props) and the scripted operator — once with SEIKO as
usual, once with ``seiko robot --plain-ik`` (every feasibility constraint and the check off),
and prints what the physics measured in both runs side by side: base height and tilt errors
against the reference, the slip of every contact, and whether the robot fell. A run stops a
second after its robot falls.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

from seiko.services.launch.local_stack import LocalStack, add_scenario_argument, load_scenario_argument

ADAPTER_RATE = "500"  # Hz: one tick per reference; the physics substeps at 2 kHz


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_scenario_argument(parser)
    parser.add_argument("--lockstep", action="store_true",
                        help="simulate in lock-step with the robot service (reproducible on a loaded machine) "
                             "instead of in real time")


def main(args: argparse.Namespace) -> int:
    loaded = load_scenario_argument(args.scenario, "compare")
    if loaded is None:
        return 2
    scenario_path, scenario = loaded
    workdir = Path(tempfile.mkdtemp(prefix="seiko-compare-"))
    print(f"seiko compare: {scenario.robot}, scenario {scenario_path.name} ({scenario.duration:.0f} s), logs in {workdir}")
    runs = {}
    for label, robot_args in (("SEIKO", []), ("plain IK", ["--plain-ik"])):
        print(f"  running {label} ...", flush=True)
        run = run_physics(
            scenario_path, scenario.robot, scenario.duration, robot_args, workdir / label.replace(" ", "_"), args.lockstep
        )
        if run is None:
            return 1
        runs[label] = run.balance
    print(format_comparison(runs))
    seiko = runs["SEIKO"]
    return 0 if not seiko["fell"] and not seiko["slipped"] else 1


@dataclass(frozen=True)
class PhysicsRun:
    """The JSON summaries of one run: the simulated robot's (``sim``) and the robot service's."""

    sim: dict
    robot: dict

    @property
    def balance(self) -> dict:
        return self.sim["balance"]


def run_physics(
    scenario_path: Path, preset: str, duration: float, robot_args: list[str], workdir: Path, lockstep: bool = False
) -> PhysicsRun | None:
    """One run of the stack on the MuJoCo backend, or None (and the logs' tails) if it broke.

    ``lockstep``: the simulated robot and the robot service advance together (one physics tick
    per reference), at whatever speed the machine allows; else both follow the clock. Either
    way the scenario plays on the robot's clock."""
    stack = LocalStack(workdir)
    step = ["--lockstep"] if lockstep else []
    stack.robot(preset, *step, *robot_args)
    stack.adapter(preset, "--backend", "mujoco", "--scenario", str(scenario_path), "--rate", ADAPTER_RATE,
                  "--stop-on-fall", "1.0", *step)
    try:
        # The operator acquires the lease once the robot answers; the script starts with the
        # robot's ticks (it initializes from the simulated robot's first joint state).
        stack.operator(scenario_path, "compare-operator")
        # Or until the adapter stops, a second after a fall; lock-step may be slower than real time.
        stack.wait_for_operator(3 * duration + 60)
    finally:
        stack.stop()
    adapter, robot = stack.summary("adapter"), stack.summary("robot")
    if adapter is None or "sim" not in adapter or robot is None:
        print(f"summaries missing; see the logs in {workdir}\n{stack.log_tails()}", file=sys.stderr)
        return None
    return PhysicsRun(adapter["sim"], robot)


def format_comparison(runs: dict[str, dict]) -> str:
    """The balance summaries of several runs (label → ``BalanceMonitor.summary()``), in columns."""
    labels = list(runs)
    contacts = sorted({name for summary in runs.values() for name in summary["slip_max"]})

    def fell(summary: dict) -> str:
        return f"YES, at {summary['fall_time']:.1f} s" if summary["fell"] else "no"

    rows = [
        ("simulated time", [f"{runs[k]['sim_time']:.1f} s" for k in labels]),
        ("fell", [fell(runs[k]) for k in labels]),
        ("base height error max", [f"{runs[k]['base_height_error_max'] * 1e3:.1f} mm" for k in labels]),
        ("base tilt error max", [f"{runs[k]['base_tilt_error_max_deg']:.1f} deg" for k in labels]),
    ]
    for name in contacts:
        values = [runs[k]["slip_max"].get(name) for k in labels]
        rows.append((f"slip {name}", ["-" if v is None else f"{v * 1e3:.1f} mm" for v in values]))
    rows.append(("slipped (> limit)", ["YES" if runs[k]["slipped"] else "no" for k in labels]))
    limits = runs[labels[0]]["limits"]
    name_width = max(len(name) for name, _ in rows)
    width = max(16, *(len(v) for _, values in rows for v in values))
    header = f"  {'':<{name_width}}   " + "   ".join(f"{k:<{width}}" for k in labels)
    lines = [f"balance in physics (fall: base height error > {limits['base_height'] * 1e3:.0f} mm; "
             f"slip limit {limits['slip'] * 1e3:.0f} mm)", header]
    lines += [f"  {name:<{name_width}}   " + "   ".join(f"{v:<{width}}" for v in values) for name, values in rows]
    return "\n".join(lines)
