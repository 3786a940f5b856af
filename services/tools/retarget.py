"""``seiko retarget SCENARIO.toml|SESSION.jsonl [--log OUT.npz] [--rerun OUT.rrd]``: a scenario
run offline, or a recorded operator session replayed offline (``seiko operator --record``); no
networking."""

from __future__ import annotations

import argparse
import sys

import numpy as np

from seiko.offline import RunLog, run_scenario
from seiko.preset import Preset, PresetError, load_preset
from seiko.recording import RecordingError, load_recording
from seiko.replay import replay_recording
from seiko.scenario import Scenario, ScenarioError, available_scenarios, load_scenario, parse_scenario, scenario_path
from seiko.solvers import DEFAULT_SOLVER, SOLVERS

SESSION_SUFFIX = ".jsonl"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scenario", help=f"scenario TOML file, or a shipped one by name ({', '.join(available_scenarios())}), "
                                         f"or a recorded session ({SESSION_SUFFIX}, from seiko operator --record)")
    parser.add_argument("--log", help="write the run to this NPZ file")
    parser.add_argument("--rerun", metavar="FILE.rrd", help="write the run as a Rerun recording (open it: rerun FILE.rrd)")
    parser.add_argument("--solver", choices=SOLVERS, default=DEFAULT_SOLVER)


def main(args: argparse.Namespace) -> int:
    return retarget(args.scenario, args.log, args.solver, args.rerun)


def retarget(name_or_path: str, log_path: str | None, solver: str, rerun_path: str | None = None) -> int:
    if name_or_path.endswith(SESSION_SUFFIX):
        return _replay(name_or_path, log_path, solver, rerun_path)
    try:
        path = scenario_path(name_or_path)
        scenario = load_scenario(path)
        preset = load_preset(scenario.robot)
        # Validate effector names against the robot before running anything.
        allowed = preset.effector_names + (["object"] if preset.bimanual else [])
        parse_scenario(path.read_text(), source=path, effectors=allowed)
        robot = None if preset.bimanual else preset.robot()  # a broken model: one line, here
    except (ScenarioError, PresetError, KeyError, FileNotFoundError) as error:
        message = error.args[0] if isinstance(error, KeyError) and error.args else error
        print(f"seiko retarget: {message}", file=sys.stderr)
        return 2
    try:
        run = run_scenario(scenario, preset, solver, robot)
    except PresetError as error:  # no static equilibrium to start from
        print(f"seiko retarget: {error}", file=sys.stderr)
        return 2
    print(f"scenario {path} on {preset.name} ({solver}), dt {scenario.dt * 1e3:.1f} ms, {scenario.duration:.1f} s")
    return _report(run, preset, scenario, log_path, rerun_path)


def _replay(path: str, log_path: str | None, solver: str, rerun_path: str | None) -> int:
    """A recorded session, replayed as the robot service would have applied it (``seiko.replay``)."""
    try:
        recording = load_recording(path)
        preset = load_preset(recording.header.preset)
        run = replay_recording(recording, preset, solver, preset.robot())
    except (RecordingError, PresetError, FileNotFoundError, IsADirectoryError) as error:
        print(f"seiko retarget: {error}", file=sys.stderr)
        return 2
    header = recording.header
    print(f"session {path}: {header.operator} ({header.input}) on {preset.name} ({solver}), "
          f"{len(recording.messages)} messages over {recording.duration:.1f} s, replayed at {header.rate_hz:.0f} Hz")
    return _report(run, preset, None, log_path, rerun_path)


def _report(run: RunLog, preset: Preset, scenario: Scenario | None, log_path: str | None, rerun_path: str | None) -> int:
    for line in run.summary.lines():
        print("  " + line)
    if log_path:
        np.savez_compressed(log_path, **run.arrays)
        print(f"log written to {log_path}")
    if rerun_path:
        from seiko.services.monitor.dashboard import record_run  # Rerun loads only when asked for

        record_run(run, preset, scenario, rerun_path)
        print(f"recording written to {rerun_path}")
    return 0 if run.summary.infeasible_steps == 0 else 1
