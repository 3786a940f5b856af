"""The Rerun dashboard: an offline run written by ``seiko retarget --rerun`` read back with Rerun's
own reader (``rerun.chunk.RrdReader``). The geometry it draws is tested in ``test_scene.py``."""

from __future__ import annotations

import subprocess
import sys
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import rerun as rr

from seiko.preset import load_preset
from seiko.services.monitor.dashboard import MOVE_TOLERANCE, TIMELINE, blueprint
from seiko.services.monitor.scene import FORCE_SCALE

TALOS = load_preset("talos")

SCENARIO = """
robot = "talos"
dt = 0.002
duration = 1.2

[[events]]
t = 0.2
effector = "left_hand"
offset = [0.15, 0.05, 0.15]

[[props]]
name = "wall"
size = [0.10, 1.6, 2.0]
position = [0.50, 0.30, 1.0]
"""


# --- reading recordings back ---------------------------------------------------------------------------


@dataclass
class Recording:
    """A recording as Rerun stores it: per entity, its temporal rows (sorted by ``time``, in s)
    and its static components; and how many blueprints the file holds."""

    rows: dict[str, dict[str, list]]
    static: dict[str, dict[str, list]]
    blueprints: int

    def times(self, entity: str) -> np.ndarray:
        return np.asarray(self.rows[entity]["time"])

    def column(self, entity: str, component: str) -> list:
        return self.rows[entity][component]

    def last(self, entity: str, component: str):
        return self.rows[entity][component][-1]


def read_recording(path: Path) -> Recording:
    reader = rr.chunk.RrdReader(path)
    rows: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    static: dict[str, dict[str, list]] = defaultdict(dict)
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        names = [n for n in batch.schema.names if n != "rerun.controls.RowId" and n not in ("log_time", "log_tick")]
        if chunk.is_static:
            for name in names:
                static[chunk.entity_path][name] = batch.column(name).to_pylist()[-1]
            continue
        if "time" not in names:
            continue
        for name in names:
            column = batch.column(name)
            if name == "time":  # timestamps and durations, as integer nanoseconds
                values = (np.asarray(column.cast(pa.int64()).to_pylist()) * 1e-9).tolist()
            else:
                values = column.to_pylist()
            rows[chunk.entity_path][name].extend(values)
    for entity, columns in rows.items():
        order = np.argsort(columns["time"], kind="stable")
        for name in list(columns):
            columns[name] = [columns[name][i] for i in order]
    return Recording(dict(rows), dict(static), len(reader.blueprints()))


# --- an offline run -----------------------------------------------------------------------------------------


def test_retarget_writes_a_recording_with_the_run_in_it(tmp_path):
    scenario = tmp_path / "reach.toml"
    scenario.write_text(SCENARIO)
    rrd, npz = tmp_path / "reach.rrd", tmp_path / "reach.npz"
    done = subprocess.run(
        [sys.executable, "-m", "seiko.services.cli", "retarget", str(scenario), "--log", str(npz), "--rerun", str(rrd)],
        capture_output=True, text=True, timeout=180,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    assert f"recording written to {rrd}" in done.stdout
    log = np.load(npz)
    recording = read_recording(rrd)
    robot = TALOS.robot(with_visuals=True)
    assert recording.blueprints == 1

    # One posed entity per visual geometry, each with its mesh; the left arm moved.
    geometries = [g.name for g in robot.visual_model.geometryObjects]
    for name in geometries:
        assert any(k.startswith("Asset3D") or k.startswith("Mesh3D") or k.startswith("Cylinders3D") or k.startswith("Boxes3D")
                   for k in recording.static[f"/world/robot/{name}/mesh"]), name
        assert f"/world/robot/{name}" in recording.rows, name
    hand = np.array(recording.column("/world/robot/arm_left_7_link_0", "Transform3D:translation"))[:, 0]
    assert np.linalg.norm(hand[-1] - hand[0]) > 0.1
    feet = np.array(recording.column("/world/robot/leg_left_6_link_0", "Transform3D:translation"))[:, 0]
    assert len(feet) == 1  # standing feet do not move: logged once

    # Scalars at every step, on the run's time axis, with the run's values.
    steps = len(log["t"])
    times = recording.times("/plots/torque/max")
    assert len(times) == steps and np.allclose(np.diff(times), 0.002, atol=1e-6)
    ratio = np.max(np.abs(log["tau"]) / robot.limits.torque, axis=1)
    assert np.allclose(np.array(recording.column("/plots/torque/max", "Scalars:scalars"))[:, 0], ratio, atol=1e-6)
    assert len(recording.times("/plots/timing/solve_us")) == steps
    normal = np.array(recording.column("/plots/forces/normal", "Scalars:scalars"))
    names = TALOS.effector_names
    assert np.allclose(normal[:, names.index("left_foot")], log["wrench__left_foot"][:, 2], atol=1e-4)

    # Contact force arrows end at the soles, with the logged magnitudes, and carry the weight.
    arrow_times = recording.times("/world/contacts/forces")
    for i in (0, len(arrow_times) // 2, -1):
        k = int(round(arrow_times[i] / 0.002)) - 1
        vectors = np.array(recording.column("/world/contacts/forces", "Arrows3D:vectors")[i])
        expected = sorted(np.linalg.norm(log[f"wrench__{f}"][k, :3]) for f in ("left_foot", "right_foot"))
        assert np.allclose(sorted(np.linalg.norm(vectors, axis=1) / FORCE_SCALE), expected, atol=0.5)
        assert vectors[:, 2].sum() / FORCE_SCALE == pytest.approx(robot.mass * 9.81, rel=0.01)

    # Raw (the scenario's offset from the hand at 0.2 s), filtered and achieved targets.
    raw = recording.rows["/world/targets/left_hand/raw"]
    assert raw["time"] == [pytest.approx(0.2, abs=0.002)]
    filtered = np.array(recording.column("/world/targets/left_hand/filtered", "Transform3D:translation"))[:, 0]
    assert np.allclose(filtered[-1], log["target__left_hand"][-1, :3], atol=2 * MOVE_TOLERANCE)
    start = filtered[0]
    assert np.allclose(raw["Transform3D:translation"][0][0], start + [0.15, 0.05, 0.15], atol=1e-3)

    # Props, the balance drawing, state lanes and the event log.
    assert recording.static["/world/props"]["Boxes3D:labels"] == ["wall"]
    com, projection = np.array(recording.last("/world/balance/com", "Points3D:positions"))
    outline = np.array(recording.last("/world/balance/support", "LineStrips3D:strips")[0])
    assert np.allclose(projection[:2], com[:2]) and projection[2] == pytest.approx(outline[0, 2], abs=2 * MOVE_TOLERANCE)
    edges, to_com = np.diff(outline[:, :2], axis=0), projection[:2] - outline[:-1, :2]
    assert np.all(edges[:, 0] * to_com[:, 1] - edges[:, 1] * to_com[:, 0] > 0)  # standing: CoM over the support polygon
    assert recording.column("/states/contacts/left_foot", "StateChange:state")[0] == ["enabled"]
    assert any("left_hand target offset" in text[0] for text in recording.column("/log", "TextLog:text"))


def test_the_blueprint_opens_on_the_robot_timeline_and_follows_it_live():
    # Everything is logged on TIMELINE; the viewer's own default, log_time, shows the batched
    # plots empty.
    assert blueprint(live=True).time_panel.timeline == TIMELINE == blueprint(live=False).time_panel.timeline
    assert blueprint(live=True).time_panel.play_state == "following"
    assert blueprint(live=False).time_panel.play_state is None  # a recording opens where the viewer likes
