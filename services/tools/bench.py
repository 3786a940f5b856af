"""``seiko bench``: time whole retargeting steps (filters + QP build + solve + integrate).

Each configuration is reset, warmed up, then stepped at dt = 2 ms while its free effectors
follow slow circles (so the QP has real work: moving targets, changing active sets). It
reports the median and p99 of the step time and the split between the model terms (Pinocchio),
the QP assembly and the solver.

The configurations take their timed steps in turns (``ROUNDS`` of them, each a tenth of the
steps), not one after the other: a virtual machine's speed drifts over seconds (the build VM
has run 1.8× slower for tens of seconds at a time), and timed back to back one configuration
could get a slow stretch its neighbour did not — "four contacts / two contacts" then read
0.53× once. In turns, every configuration samples the same stretches.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from seiko.bimanual import BimanualQP
from seiko.preset import Preset, available_presets, load_preset
from seiko.retargeter import Retargeter
from seiko.solvers import DEFAULT_SOLVER, SOLVERS
from seiko.services.launch.local_stack import LocalStack

DT = 0.002
ROUNDS = 10


@dataclass(frozen=True)
class BenchConfig:
    name: str
    robot: str
    description: str
    enable: tuple[str, ...] = ()  # effectors made contacts at reset, beyond the preset's


CONFIGS = (
    BenchConfig("talos_feet_hands_tracked", "talos", "Talos, two plane feet, both hands tracked"),
    BenchConfig(
        "talos_feet_hands_points", "talos", "Talos, plane feet + both hands as point contacts",
        enable=("left_hand", "right_hand"),
    ),
    BenchConfig("g1_feet", "g1", "G1, two plane feet, both hands tracked"),
    BenchConfig("anymal_four_feet", "anymal", "ANYmal, four point feet"),
    BenchConfig("dual_panda", "dual_panda", "two Pandas carrying a 3 kg box (bimanual)"),
)


def _preset_with_contacts(preset: Preset, enable: tuple[str, ...]) -> Preset:
    effectors = tuple(
        dataclasses.replace(e, enabled=True) if e.name in enable else e for e in preset.effectors
    )
    return dataclasses.replace(preset, effectors=effectors)


def circle(k: int) -> np.ndarray:
    """The offset (m) of a slow 5 cm circle, 0.25 Hz, at step ``k``: moving targets keep the QP busy."""
    phase = 2 * math.pi * 0.25 * k * DT
    return 0.05 * np.array([math.cos(phase) - 1.0, math.sin(phase), 0.5 * math.sin(phase)])


@dataclass
class TimedConfig:
    """One configuration, set up and warmed up, timed ``steps`` steps at a time.

    ``command(k)`` sets the targets of step ``k``, ``update()`` runs the step (its result has
    ``ok`` and ``timings``), ``variables()`` is the size of the QP.
    """

    config: BenchConfig
    solver: str
    command: Callable[[int], None]
    update: Callable[[], object]
    variables: Callable[[], int]
    k: int = 0
    failures: int = 0
    totals: list[float] = field(default_factory=list)
    model: list[float] = field(default_factory=list)
    assembly: list[float] = field(default_factory=list)
    solve: list[float] = field(default_factory=list)

    def run(self, steps: int, timed: bool = True) -> None:
        for _ in range(steps):
            self.command(self.k)
            self.k += 1
            start = time.perf_counter()
            result = self.update()
            elapsed = time.perf_counter() - start
            self.failures += not result.ok
            if timed:
                self.totals.append(elapsed)
                self.model.append(result.timings.model)
                self.assembly.append(result.timings.assembly)
                self.solve.append(result.timings.solve)

    def result(self) -> dict:
        """The statistics of the timed steps (µs)."""
        us = 1e6
        return {
            "description": self.config.description,
            "solver": self.solver,
            "steps": len(self.totals),
            "failures": self.failures,
            "median_us": float(np.median(self.totals) * us),
            "p99_us": float(np.percentile(self.totals, 99) * us),
            "model_us": float(np.median(self.model) * us),
            "assembly_us": float(np.median(self.assembly) * us),
            "solve_us": float(np.median(self.solve) * us),
            "variables": int(self.variables()),
        }


def set_up(config: BenchConfig, solver: str, warmup: int = 500) -> TimedConfig:
    """``config`` reset and stepped ``warmup`` steps, untimed."""
    preset = load_preset(config.robot)
    if preset.bimanual is not None:
        qp = BimanualQP(preset, solver=solver)
        qp.fade_in = 0.0
        origin = qp.object_position.copy()
        timed = TimedConfig(
            config, solver, lambda k: qp.set_object_target(origin + circle(k)), lambda: qp.update(DT),
            lambda: qp.robot.nj + 12,
        )
    else:
        retargeter = Retargeter(_preset_with_contacts(preset, config.enable), solver=solver, fade_in=0.0)
        if not retargeter.reset():
            raise RuntimeError(f"{config.name}: {retargeter.fault}")
        free = [n for n in retargeter.effector_names if not retargeter.seiko.effectors[n].enabled]
        origins = {n: retargeter.effector_pose(n)[0] for n in free}

        def command(k: int) -> None:
            for name in free:
                retargeter.set_pose_target(name, origins[name] + circle(k))

        timed = TimedConfig(
            config, solver, command, lambda: retargeter.update(DT), lambda: retargeter.seiko.solution_x.shape[0]
        )
    timed.run(warmup, timed=False)
    return timed


def configurations(robots: list[str] | None) -> list[BenchConfig]:
    """The configurations of ``robots`` (all of ``CONFIGS`` when None); a shipped robot without
    one of its own is timed as its preset stands (its own contacts, every free effector tracked)."""
    if not robots:
        return list(CONFIGS)
    chosen = [config for config in CONFIGS if config.robot in robots]
    covered = {config.robot for config in chosen}
    chosen += [BenchConfig(f"{robot}_preset", robot, f"{robot}, the preset's own contacts") for robot in robots if robot not in covered]
    return chosen


def run(robots: list[str] | None = None, solver: str = "daqp", steps: int = 3000, rounds: int = ROUNDS) -> dict[str, dict]:
    """Every configuration's ``steps`` timed steps, in ``rounds`` turns (see the module docstring)."""
    timed = [set_up(config, solver) for config in configurations(robots)]
    for turn in range(rounds):
        for config in timed:
            config.run(steps * (turn + 1) // rounds - steps * turn // rounds)
    return {config.config.name: config.result() for config in timed}


def format_table(results: dict[str, dict]) -> str:
    header = f"{'configuration':28s} {'solver':6s} {'n':>4s} {'median us':>10s} {'p99 us':>8s} {'model':>7s} {'assembly':>9s} {'solve':>7s} {'fail':>5s}"
    rows = [header, "-" * len(header)]
    for name, r in results.items():
        rows.append(
            f"{name:28s} {r['solver']:6s} {r['variables']:4d} {r['median_us']:10.0f} {r['p99_us']:8.0f} "
            f"{r['model_us']:7.0f} {r['assembly_us']:9.0f} {r['solve_us']:7.0f} {r['failures']:5d}"
        )
    two = results.get("talos_feet_hands_tracked")
    four = results.get("talos_feet_hands_points")
    if two and four:
        rows.append(f"four contacts / two contacts (Talos): {four['median_us'] / two['median_us']:.2f}x")
    return "\n".join(rows)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--robot", action="append", choices=available_presets(), help="only these robots (repeatable)")
    parser.add_argument("--solver", choices=SOLVERS, default=DEFAULT_SOLVER)
    parser.add_argument("--steps", type=int, default=3000, help="timed steps per configuration")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--e2e", action="store_true", help="end-to-end latency and loop jitter over Zenoh (3 processes)")
    parser.add_argument("--seconds", type=float, default=15.0, help="duration of the --e2e run")


def main(args: argparse.Namespace) -> int:
    return bench(args.robot, args.solver, args.json, args.steps, args.e2e, args.seconds)


def bench(robots: list[str] | None, solver: str, as_json: bool, steps: int, e2e: bool = False, seconds: float = 15.0) -> int:
    if e2e:
        result = run_e2e(robots[0] if robots else "talos", seconds=seconds)
        print(json.dumps(result, indent=2) if as_json else format_e2e(result))
        return 0
    results = run(robots, solver, steps)
    print(json.dumps(results, indent=2) if as_json else format_table(results))
    return 0


E2E_SCENARIO = """robot = "{robot}"
duration = {duration}
[[events]]
t = 0.5
effector = "{effector}"
offset = [0.1, 0.0, 0.1]
"""


def run_e2e(robot: str = "talos", effector: str = "left_hand", seconds: float = 15.0, rate: float = 500.0) -> dict:
    """Robot service + kinematic adapter + operator at 100 Hz, as three processes on loopback.

    End-to-end latency: operator ``put`` → the first reference carrying that command received
    by the adapter (send stamp to arrival, one clock). Jitter: the robot loop's period error.
    """
    stack = LocalStack(Path(tempfile.mkdtemp(prefix="seiko-e2e-")))
    scenario = stack.workdir / "e2e.toml"
    scenario.write_text(E2E_SCENARIO.format(robot=robot, duration=seconds, effector=effector))
    stack.robot(robot, "--rate", str(rate))
    stack.adapter(robot, "--rate", str(rate))
    try:
        time.sleep(2.0)
        stack.operator(scenario, "bench", "--rate", "100")
        early = stack.wait_for_operator(seconds + 60)
    finally:
        stack.stop()
    robot_summary, adapter_summary = stack.summary("robot"), stack.summary("adapter")
    if early or robot_summary is None or adapter_summary is None:
        raise RuntimeError(f"end-to-end run failed ({early or 'no summaries'}):\n{stack.log_tails()}")
    return {
        "robot": robot,
        "rate_hz": rate,
        "latency_p50_ms": adapter_summary["latency_ms"][0],
        "latency_p99_ms": adapter_summary["latency_ms"][1],
        "commands": adapter_summary["commands_seen"],
        "jitter_p99_us": robot_summary["period_jitter_p99_us"],
        "overruns": robot_summary["overruns"],
        "ticks": robot_summary["ticks"],
        "step_p50_us": robot_summary["step_time_us"][0],
        "step_p99_us": robot_summary["step_time_us"][1],
        "faults": robot_summary["faults"],
    }


def format_e2e(result: dict) -> str:
    return "\n".join([
        f"end-to-end, {result['robot']} at {result['rate_hz']:.0f} Hz, operator at 100 Hz, loopback ({result['commands']} commands)",
        f"  latency operator put -> reference at adapter   p50 {result['latency_p50_ms']:.2f} ms   p99 {result['latency_p99_ms']:.2f} ms",
        f"  robot loop period jitter                       p99 {result['jitter_p99_us']:.0f} us   overruns {result['overruns']} / {result['ticks']}",
        f"  robot step                                     p50 {result['step_p50_us']:.0f} us   p99 {result['step_p99_us']:.0f} us   faults {result['faults']}",
    ])
