"""The Rerun dashboard of a robot: what is drawn and plotted, and how it is laid out.

Everything the project logs to Rerun goes through here: ``seiko.services.monitor.monitor`` feeds a
``Dashboard`` live from Zenoh, ``record_run`` writes an offline ``seiko retarget`` run. (``seiko/``
never imports Rerun.) What is drawn where — frames, arrows, pyramids, polygons — is computed
in ``seiko.services.monitor.scene``, without Rerun; this module logs it. Frames: world, z up;
units SI, except where an entity name says otherwise.

Entities::

    /world/robot/<geometry>           one Transform3D per visual geometry, posed from the reference q
    /world/measured/<geometry>        the measured posture (joints/state + base pose): a translucent ghost
    /world/props                      the environment's boxes (preset and scenario props)
    /world/targets/<effector>/raw     the operator's input pose (cmd/effectors; offline: scenario events)
    /world/targets/<effector>/filtered  the filtered target the QP tracks (reference)
    /world/targets/<effector>/achieved  the effector frame at q (forward kinematics)
    /world/contacts/forces|torques    contact force / torque on the robot, FORCE_SCALE m/N, TORQUE_SCALE m/Nm
    /world/contacts/cones             the QP's friction pyramids |f_x|, |f_y| <= mu_p f_n around each contact normal
    /world/contacts/measured          measured external wrenches (wrench/<effector>), same scales
    /world/balance/com                the centre of mass and its vertical projection on the support plane
    /world/balance/com_line           the vertical through the CoM, down to that plane
    /world/balance/support            convex hull of the enabled contacts' horizontal projections
    /plots/timing/*                   solve, step time and loop jitter p99 (us)
    /plots/latency/*                  loop period, end-to-end latency, monitor lag (ms)
    /plots/torque/*                   max and per-joint |tau| / tau_max
    /plots/forces/normal              normal force per effector (N; 0 when disabled)
    /plots/ratios/*                   friction and CoP ratios per contact; the robot's ten most saturated constraints
    /plots/equilibrium/base_residual  max |base row of G(q) - sum J^T lambda| (N, Nm)
    /states/contacts/<effector>, /states/robot, /states/lease  state lanes
    /states/leases/<effector>         who holds each effector's lease
    /log                              contact changes, events, rejections, faults, lease and liveliness

Rows are buffered per entity and sent at ``flush``: several rows in one ``send_columns`` (scalars
at 500 Hz, an offline run at once), a single row with ``log`` (the live 3D scene). Poses and
shapes that did not change by more than MOVE_TOLERANCE are not logged again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin
import rerun as rr
import rerun.blueprint as rrb

from seiko.contact import ContactPhase
from seiko.environment import Prop
from seiko.feasibility import ContactSample, FeasibilityChecker
from seiko.offline import RunLog
from seiko.preset import Preset
from seiko.protocol import EffectorReference
from seiko.robot import Robot
from seiko.scenario import PoseEvent, Scenario
from seiko.seiko_qp import contact_frame
from seiko.services.monitor.scene import (
    ContactDrawing,
    Kinematics,
    balance,
    contact_arrows,
    contact_ratios,
    friction_pyramids,
    loaded_contacts,
    local_wrench,
    measured_wrench_arrows,
    quaternion_matrix,
)

APP_ID = "seiko"
TIMELINE = "time"
MOVE_TOLERANCE = 2e-4  # m, and rad-like for rotations: smaller pose changes are not re-logged
LIVE_WINDOW = 20.0  # s of history the live time series show

PHASE_COLORS = {
    "disabled": (150, 150, 150), "enabling": (240, 200, 40), "enabled": (60, 180, 75), "disabling": (240, 130, 40),
}
ROBOT_STATE_COLORS = {
    "initializing": (150, 150, 150), "running": (60, 180, 75), "frozen": (80, 140, 230), "holding": (220, 50, 50),
}

GHOST_COLOR = (110, 160, 255, 45)
RAW_COLOR = (255, 120, 0)
FILTERED_COLOR = (0, 200, 220)
FORCE_COLOR = (255, 150, 0)
TORQUE_COLOR = (190, 80, 220)
MEASURED_COLOR = (230, 40, 40)
CONE_COLOR = (120, 200, 120)
SUPPORT_COLOR = (40, 160, 60)
COM_COLOR = (230, 30, 30)
PROP_COLOR = (170, 140, 110, 90)

_NATIVE_MESHES = {".stl", ".obj", ".glb", ".gltf"}


# --- buffered rows ---------------------------------------------------------------------------------------


class Rows:
    """Rows of one entity, sent together at ``flush``.

    Several rows go out in one ``send_columns`` call; a single row through ``log``, which costs
    about a quarter of a one-row ``send_columns`` (measured: 80 vs 320 us for a Transform3D).
    ``partitioned`` fields hold a variable number of instances per row (arrows, line strips).
    """

    def __init__(self, entity: str, archetype: type, partitioned: tuple[str, ...] = ()) -> None:
        self.entity = entity
        self.archetype = archetype
        self.partitioned = partitioned
        self.times: list[float] = []
        self.values: dict[str, list] = {}

    def add(self, time: float, **fields) -> None:
        self.times.append(time)
        for name, value in fields.items():
            self.values.setdefault(name, []).append(value)

    def flush(self, recording: rr.RecordingStream, clock: str) -> None:
        if not self.times:
            return
        if len(self.times) == 1:
            recording.set_time(TIMELINE, **{clock: self.times[0]})
            recording.log(self.entity, self.archetype(**{name: rows[0] for name, rows in self.values.items()}))
        else:
            columns = {}
            for name, rows in self.values.items():
                if name in self.partitioned:
                    columns[name] = [item for row in rows for item in row]
                else:
                    columns[name] = np.asarray(rows)
            batch = self.archetype.columns(**columns)
            if self.partitioned:
                batch = batch.partition([len(row) for row in self.values[self.partitioned[0]]])
            index = rr.TimeColumn(TIMELINE, **{clock: np.asarray(self.times)})
            recording.send_columns(self.entity, indexes=[index], columns=batch)
        self.times = []
        self.values = {}


# --- the dashboard -----------------------------------------------------------------------------------------


def blueprint(live: bool) -> rrb.Blueprint:
    """The layout on first open, on the ``time`` timeline: the 3D scene with state lanes and the
    event log on the left, the time series stacked on the right. Live, the viewer follows the
    newest data and plots show the last ``LIVE_WINDOW`` seconds."""
    window = (
        rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-LIVE_WINDOW),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        )
        if live
        else None
    )

    def plot(name: str, origin: str, legend: bool = True) -> rrb.TimeSeriesView:
        return rrb.TimeSeriesView(name=name, origin=origin, time_ranges=window, plot_legend=rrb.PlotLegend(visible=legend))

    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial3DView(
                    name="robot",
                    origin="/world",
                    eye_controls=rrb.EyeControls3D(
                        position=[1.55, -2.25, 1.35], look_target=[0.2, 0.05, 0.6], eye_up=[0, 0, 1]
                    ),
                    line_grid=rrb.LineGrid3D(visible=True, spacing=0.25),
                ),
                rrb.StateTimelineView(name="contacts and robot state", origin="/states", time_ranges=window),
                rrb.TextLogView(name="events", origin="/log"),
                row_shares=[4.6, 3.0, 1.6],
            ),
            rrb.Vertical(
                plot("solve / step time, jitter p99 (us)", "/plots/timing"),
                plot("period, end-to-end latency, monitor lag (ms)", "/plots/latency"),
                plot("torque ratio |tau|/tau_max (max, per joint)", "/plots/torque", legend=False),
                plot("normal forces (N)", "/plots/forces"),
                plot("constraint ratios (friction, CoP per contact; the robot's top 10)", "/plots/ratios", legend=False),
                plot("base equilibrium residual (N, Nm)", "/plots/equilibrium", legend=False),
            ),
            column_shares=[3.0, 2.0],
        ),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        # Open on the robot's clock, the timeline everything is logged on (the viewer's default
        # would be ``log_time``, on which the batched plots look empty), following it live.
        rrb.TimePanel(state="collapsed", timeline=TIMELINE, play_state="following" if live else None),
    )


@dataclass
class _Lane:
    """A state lane that logs only changes."""

    rows: Rows
    value: str | None = None


@dataclass
class Dashboard:
    """Draws one robot into a recording. Call the logging methods with the time each sample
    describes (``clock``: "timestamp", s since the UNIX epoch, live; "duration", s, offline),
    then ``flush`` to send what they buffered.

    ``scene``, ``measured``, ``measured_wrenches``, ``raw_target`` and ``target_pose`` draw; the
    others plot and log events.
    """

    recording: rr.RecordingStream
    preset: Preset
    robot: Robot
    props: tuple[Prop, ...] = ()
    clock: str = "timestamp"
    ghost: bool = True
    kinematics: Kinematics = field(init=False)
    _rows: dict[str, Rows] = field(init=False, default_factory=dict)
    _lanes: dict[str, _Lane] = field(init=False, default_factory=dict)
    _last_poses: dict[str, np.ndarray] = field(init=False, default_factory=dict)
    _drawn: dict[str, tuple[tuple[int, ...], np.ndarray]] = field(init=False, default_factory=dict)

    def __post_init__(self) -> None:
        self.kinematics = Kinematics(self.robot, self.preset.effectors)
        self.geometry_names = [rr.escape_entity_path_part(g.name) for g in self.robot.visual_model.geometryObjects]
        self.effector_names = self.preset.effector_names
        self.planes = [e for e in self.preset.effectors if e.is_plane]
        self.torque_limits = self.robot.limits.torque
        self._log_static()

    # --- setup ---------------------------------------------------------------------------------------

    def _log_static(self) -> None:
        rec = self.recording
        rec.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._log_meshes("/world/robot", None)
        if self.ghost:
            self._log_meshes("/world/measured", GHOST_COLOR)
        if self.props:
            rec.log("/world/props", rr.Boxes3D(
                centers=[p.position for p in self.props],
                half_sizes=[np.asarray(p.size) / 2 for p in self.props],
                quaternions=[[*p.orientation_wxyz[1:], p.orientation_wxyz[0]] for p in self.props],
                labels=[p.name for p in self.props],
                colors=PROP_COLOR,
                fill_mode=rr.components.FillMode.TransparentFillMajorWireframe,
            ), static=True)
        for name in self.effector_names:
            self.target_style(name)
            rec.log(f"/states/contacts/{name}", self._state_style(PHASE_COLORS), static=True)
        rec.log("/states/robot", self._state_style(ROBOT_STATE_COLORS), static=True)
        rec.log("/world/contacts/forces", rr.Arrows3D.from_fields(colors=FORCE_COLOR, radii=0.008), static=True)
        rec.log("/world/contacts/torques", rr.Arrows3D.from_fields(colors=TORQUE_COLOR, radii=0.006), static=True)
        rec.log("/world/contacts/measured", rr.Arrows3D.from_fields(colors=MEASURED_COLOR, radii=0.008), static=True)
        rec.log("/world/contacts/cones", rr.LineStrips3D.from_fields(colors=CONE_COLOR, radii=0.002), static=True)
        rec.log("/world/balance/support", rr.LineStrips3D.from_fields(colors=SUPPORT_COLOR, radii=0.006), static=True)
        rec.log("/world/balance/com", rr.Points3D.from_fields(colors=COM_COLOR, radii=[0.03, 0.015]), static=True)
        rec.log("/world/balance/com_line", rr.LineStrips3D.from_fields(colors=COM_COLOR, radii=0.003), static=True)
        series = {
            "/plots/timing/solve_us": ("QP solve", (230, 80, 40)),
            "/plots/timing/step_us": ("whole step", (40, 120, 230)),
            "/plots/timing/jitter_p99_us": ("period jitter p99", (150, 150, 150)),
            "/plots/latency/period_ms": ("loop period", (40, 120, 230)),
            "/plots/latency/end_to_end_ms": ("operator → reference", (230, 80, 40)),
            "/plots/latency/monitor_lag_ms": ("monitor lag", (150, 150, 150)),
            "/plots/torque/max": ("max", (220, 30, 30)),
            "/plots/equilibrium/base_residual": ("base residual", (40, 120, 230)),
        }
        for entity, (name, color) in series.items():
            rec.log(entity, rr.SeriesLines(names=name, colors=color, widths=2.0), static=True)
        rec.log("/plots/torque/joints", rr.SeriesLines(names=self.robot.joint_names, widths=0.8), static=True)
        rec.log("/plots/forces/normal", rr.SeriesLines(names=self.effector_names, widths=1.5), static=True)
        friction = [f"friction {name}" for name in self.effector_names]
        rec.log("/plots/ratios/friction", rr.SeriesLines(names=friction, widths=1.5), static=True)
        if self.planes:
            cop = [f"CoP {e.name}" for e in self.planes]
            rec.log("/plots/ratios/cop", rr.SeriesLines(names=cop, widths=1.5), static=True)

    def target_style(self, name: str) -> None:
        """How ``/world/targets/<name>/*`` look: an orange ball (raw), a cyan one (filtered), axes."""
        base, rec = f"/world/targets/{name}", self.recording
        origin = [[0.0, 0.0, 0.0]]
        raw = rr.Points3D(origin, radii=0.022, colors=RAW_COLOR, labels=f"{name} (operator)", show_labels=False)
        filtered = rr.Points3D(origin, radii=0.014, colors=FILTERED_COLOR, labels=f"{name} (filtered)", show_labels=False)
        rec.log(f"{base}/raw", raw, static=True)
        rec.log(f"{base}/raw", rr.TransformAxes3D(0.06), static=True)
        rec.log(f"{base}/filtered", filtered, static=True)
        rec.log(f"{base}/achieved", rr.TransformAxes3D(0.1), static=True)

    @staticmethod
    def _state_style(colors: dict[str, tuple[int, int, int]]) -> rr.StateConfiguration:
        return rr.StateConfiguration(values=list(colors), labels=list(colors), colors=list(colors.values()))

    def _log_meshes(self, root: str, color: tuple[int, ...] | None) -> None:
        """The visual model's geometries, static, each under its own posed entity."""
        for name, geometry in zip(self.geometry_names, self.robot.visual_model.geometryObjects):
            archetype = mesh_archetype(geometry, color)
            if archetype is not None:
                self.recording.log(f"{root}/{name}/mesh", archetype, static=True)

    # --- buffering -----------------------------------------------------------------------------------

    def rows(self, entity: str, archetype: type, partitioned: tuple[str, ...] = ()) -> Rows:
        rows = self._rows.get(entity)
        if rows is None:
            rows = self._rows[entity] = Rows(entity, archetype, partitioned)
        return rows

    def scalar(self, entity: str, time: float, value) -> None:
        self.rows(entity, rr.Scalars).add(time, scalars=np.atleast_1d(np.asarray(value, dtype=float)))

    def text(self, time: float, text: str, level: str = "INFO") -> None:
        self.rows("/log", rr.TextLog).add(time, text=text, level=level)

    def state(self, lane: str, time: float, value: str, describe: str | None = None) -> None:
        """Log ``value`` on the lane ``/states/<lane>`` when it changes (and the change as text)."""
        entry = self._lanes.get(lane)
        if entry is None:
            entry = self._lanes[lane] = _Lane(self.rows(f"/states/{lane}", rr.StateChange))
        if entry.value == value:
            return
        if describe is not None:
            self.text(time, f"{describe}: {value}" if entry.value is None else f"{describe}: {entry.value} → {value}")
        entry.value = value
        entry.rows.add(time, state=value)

    def flush(self, series: bool = True) -> None:
        """Send the buffered rows; time series (Scalars) only if ``series``, so that they can go
        out in larger, fewer batches than the scene."""
        for rows in self._rows.values():
            if series or rows.archetype is not rr.Scalars:
                rows.flush(self.recording, self.clock)

    # --- drawing -------------------------------------------------------------------------------------

    def _poses(self, root: str, time: float, translations: np.ndarray, rotations: np.ndarray) -> None:
        """One Transform3D row per geometry that moved by more than MOVE_TOLERANCE since it was last logged."""
        for i in np.flatnonzero(self._moved(root, np.concatenate([translations, rotations.reshape(-1, 9)], axis=1))):
            rows = self.rows(f"{root}/{self.geometry_names[i]}", rr.Transform3D)
            rows.add(time, translation=translations[i], mat3x3=rotations[i])

    def _draw(self, entity: str, archetype: type, time: float, partitioned: tuple[str, ...] = (), **fields) -> None:
        """Add a row to ``entity`` unless it draws the same as the last one: same instance counts
        and every number within MOVE_TOLERANCE. Skipping what did not change is what keeps a
        standing robot nearly free to draw."""
        items = [x for value in fields.values() for x in (value if isinstance(value, list) else [value])]
        parts = [np.asarray(x, dtype=float).ravel() for x in items]
        signature = np.concatenate(parts) if parts else np.zeros(0)
        shape = tuple(len(part) for part in parts)
        last = self._drawn.get(entity)
        if last is not None and last[0] == shape and (
            not signature.size or np.max(np.abs(signature - last[1])) <= MOVE_TOLERANCE
        ):
            return
        self._drawn[entity] = (shape, signature)
        self.rows(entity, archetype, partitioned).add(time, **fields)

    def _moved(self, key: str, poses: np.ndarray) -> np.ndarray:
        """Which rows of ``poses`` (flattened translation and rotation) differ from the last ones logged
        under ``key`` by more than MOVE_TOLERANCE (``_draw`` for many entities at once)."""
        last = self._last_poses.get(key)
        if last is None:
            self._last_poses[key] = poses.copy()
            return np.ones(len(poses), bool)
        moved = np.max(np.abs(poses - last), axis=1) > MOVE_TOLERANCE
        last[moved] = poses[moved]
        return moved

    def scene(self, time: float, q: np.ndarray, effectors: list[EffectorReference]) -> list[ContactDrawing]:
        """The reference posture ``q``, the filtered and achieved effector poses, the contact
        wrenches and cones, the CoM and the support polygon; returns the loaded contacts."""
        kin = self.kinematics
        kin.update(q)
        self._poses("/world/robot", time, *kin.geometry_poses())
        for e in effectors:
            position, rotation = kin.frame(e.name)
            self._draw(f"/world/targets/{e.name}/achieved", rr.Transform3D, time, translation=position, mat3x3=rotation)
            self._draw(f"/world/targets/{e.name}/filtered", rr.Transform3D, time,
                       translation=e.target_position, mat3x3=quaternion_matrix(e.target_orientation))
        contacts = loaded_contacts(kin, self.preset, effectors)
        self.contacts(time, contacts)
        self.balance(time, kin.com, contacts)
        return contacts

    def contacts(self, time: float, contacts: list[ContactDrawing]) -> None:
        """Force and torque arrows ending at each contact point, and the friction pyramids."""
        forces, torques = contact_arrows(contacts)
        self._draw("/world/contacts/forces", rr.Arrows3D, time, ("origins", "vectors"),
                   origins=forces.origins, vectors=forces.vectors)
        self._draw("/world/contacts/torques", rr.Arrows3D, time, ("origins", "vectors"),
                   origins=torques.origins, vectors=torques.vectors)
        self._draw("/world/contacts/cones", rr.LineStrips3D, time, ("strips",), strips=friction_pyramids(contacts))

    def balance(self, time: float, com: np.ndarray, contacts: list[ContactDrawing]) -> None:
        """The CoM, the vertical through it down to the support plane, and the support polygon."""
        drawn = balance(com, contacts)
        self._draw("/world/balance/com", rr.Points3D, time, ("positions",), positions=[drawn.com, drawn.projection])
        self._draw("/world/balance/com_line", rr.LineStrips3D, time, ("strips",),
                   strips=[np.stack([drawn.com, drawn.projection])])
        self._draw("/world/balance/support", rr.LineStrips3D, time, ("strips",),
                   strips=[drawn.support] if drawn.support is not None else [])

    def measured(self, time: float, q: np.ndarray) -> None:
        """The ghost: the measured configuration (full q, Pinocchio order)."""
        kin = self.kinematics
        kin.update(q)
        self._poses("/world/measured", time, *kin.geometry_poses())

    def measured_wrenches(self, time: float, q: np.ndarray, wrenches: dict[str, tuple[bool, np.ndarray]]) -> None:
        """Measured external wrenches ``{effector: (local, [f; tau])}`` drawn at the effector
        frames of ``q``; ``local`` wrenches are in the effector frame, the others in world axes."""
        self.kinematics.update(q)
        arrows = measured_wrench_arrows(self.kinematics, wrenches)
        self._draw("/world/contacts/measured", rr.Arrows3D, time, ("origins", "vectors"),
                   origins=arrows.origins, vectors=arrows.vectors)

    def target_pose(self, time: float, name: str, kind: str, position: np.ndarray, orientation: np.ndarray) -> None:
        """The ``kind`` ("filtered", "achieved") pose of a target without a robot frame, such as a
        carried object (world; quaternion xyzw)."""
        rotation = quaternion_matrix(orientation)
        self._draw(f"/world/targets/{name}/{kind}", rr.Transform3D, time, translation=position, mat3x3=rotation)

    def raw_target(self, time: float, effector: str, position: np.ndarray, orientation: np.ndarray) -> None:
        """The operator's input pose of an effector (world; quaternion xyzw)."""
        rotation = quaternion_matrix(orientation)
        self._draw(f"/world/targets/{effector}/raw", rr.Transform3D, time, translation=position, mat3x3=rotation)

    # --- plots ---------------------------------------------------------------------------------------

    def posture_scalars(self, time: float, tau: np.ndarray) -> None:
        ratios = np.abs(tau) / self.torque_limits
        self.scalar("/plots/torque/max", time, ratios.max() if ratios.size else 0.0)
        self.scalar("/plots/torque/joints", time, ratios)

    def contact_scalars(self, time: float, effectors: list[EffectorReference]) -> None:
        """Normal forces, friction and CoP ratios of every effector (0 N / NaN when not loaded)."""
        normal, friction, cop = [], [], {}
        for e in effectors:
            spec = self.preset.effector(e.name)
            local = local_wrench(spec, e)
            normal.append(float(local[2]))
            friction_ratio, cop[e.name] = contact_ratios(spec, local)
            friction.append(friction_ratio)
        self.scalar("/plots/forces/normal", time, normal)
        self.scalar("/plots/ratios/friction", time, friction)
        if self.planes:
            self.scalar("/plots/ratios/cop", time, [cop[e.name] for e in self.planes])

    def phases(self, time: float, phases: dict[str, str]) -> None:
        for name, phase in phases.items():
            self.state(f"contacts/{name}", time, phase, describe=name)


def mesh_archetype(geometry: pin.GeometryObject, color: tuple[int, ...] | None):
    """A Rerun archetype for one visual geometry, in its own frame; ``None`` if unsupported.

    STL/OBJ/glTF files at unit scale are sent as files (Asset3D); other meshes (.dae, scaled or
    mirrored) from the triangles Coal loaded, already scaled (Mesh3D; a mirror flips the winding
    back); Coal primitives as Rerun primitives.
    """
    rgba = tuple(int(c) for c in (np.asarray(geometry.meshColor) * 255).round()) if color is None else color
    shape = geometry.geometry
    scale = np.asarray(geometry.meshScale)
    if Path(geometry.meshPath).suffix.lower() in _NATIVE_MESHES and np.allclose(scale, 1.0):
        return rr.Asset3D(path=geometry.meshPath, albedo_factor=rgba)
    if hasattr(shape, "num_tris"):
        vertices = np.asarray(shape.vertices())
        corners = (shape.tri_indices(i) for i in range(shape.num_tris))
        triangles = np.array([[c[0], c[1], c[2]] for c in corners], dtype=np.uint32).reshape(-1, 3)
        if np.prod(np.sign(scale)) < 0:
            triangles = triangles[:, ::-1]
        return rr.Mesh3D(vertex_positions=vertices, triangle_indices=triangles, albedo_factor=rgba)
    kind = type(shape).__name__
    if kind == "Box":
        return rr.Boxes3D(half_sizes=[shape.halfSide], colors=rgba, fill_mode=rr.components.FillMode.Solid)
    if kind == "Sphere":
        return rr.Ellipsoids3D(half_sizes=[[shape.radius] * 3], colors=rgba, fill_mode=rr.components.FillMode.Solid)
    if kind == "Cylinder":
        return rr.Cylinders3D(
            lengths=[2 * shape.halfLength], radii=[shape.radius], colors=rgba, fill_mode=rr.components.FillMode.Solid
        )
    if kind == "Capsule":
        return rr.Capsules3D(lengths=[2 * shape.halfLength], radii=[shape.radius], colors=rgba)
    return None


# --- an offline run --------------------------------------------------------------------------------------


def record_run(run: RunLog, preset: Preset, scenario: Scenario | None, path: str | Path, scene_rate: float = 50.0) -> None:
    """Write an offline run (``seiko.offline.run_scenario``) to ``path`` (.rrd) on the ``time``
    timeline (s from the start): scalars at every step, the 3D scene at ``scene_rate`` Hz.

    The run log has no contact phases (only enabled or not), no measured posture and no network
    timing, so those entities are absent. Raw targets are the scenario's pose events (an
    ``offset`` taken from the effector pose when the event fires, as ``run_scenario`` does). A
    carried object (``object__pose``, ``object__target``: bimanual runs) is drawn as a target.
    """
    recording = rr.RecordingStream(APP_ID)
    recording.save(str(path), default_blueprint=blueprint(live=False))
    props = preset.props + (scenario.props if scenario else ())
    dashboard = Dashboard(recording, preset, preset.robot(with_visuals=True), props, clock="duration", ghost=False)
    arrays = run.arrays
    times = arrays["t"]
    steps = len(times)
    dt = float(np.median(np.diff(times))) if steps > 1 else 1.0
    every = max(1, int(round(1.0 / (scene_rate * dt))))
    checker = FeasibilityChecker(dashboard.robot)
    frames: dict[str, np.ndarray] = {}  # point contact frames C, set when a contact is made
    events = list(scenario.events) if scenario else []
    pose_events = [e for e in events if isinstance(e, PoseEvent)]
    carried = "object__pose" in arrays
    if carried:
        dashboard.target_style("object")
    for k in range(steps):
        t = float(times[k])
        q = arrays["q"][k]
        effectors = _effectors_at(arrays, k, preset, dashboard, frames)
        dashboard.scalar("/plots/timing/solve_us", t, arrays["solve_time"][k] * 1e6)
        dashboard.scalar("/plots/timing/step_us", t, arrays["step_time"][k] * 1e6)
        dashboard.posture_scalars(t, arrays["tau"][k])
        dashboard.phases(t, {e.name: e.phase.value for e in effectors})
        while pose_events and pose_events[0].t <= t + 1e-9:
            event = pose_events.pop(0)
            if event.effector == "object" and carried:
                pose = arrays["object__pose"][max(k - 1, 0)]
                before = pose[:3], quaternion_matrix(pose[3:])
            else:
                dashboard.kinematics.update(arrays["q"][max(k - 1, 0)])
                before = dashboard.kinematics.frame(event.effector)
            _raw_target_of_event(dashboard, event, t, *before)
        if k % every == 0 or k == steps - 1:
            dashboard.scene(t, q, effectors)
            if carried:
                pose, target = arrays["object__pose"][k], arrays["object__target"][k]
                dashboard.target_pose(t, "object", "achieved", pose[:3], pose[3:])
                dashboard.target_pose(t, "object", "filtered", target[:3], target[3:])
            samples = [
                ContactSample(preset.effector(e.name), e.wrench, e.target_position, quaternion_matrix(e.target_orientation),
                              quaternion_matrix(e.contact_orientation))
                for e in effectors if e.phase is not ContactPhase.DISABLED
            ]
            base_wrench = arrays["base_wrench"][k] if "base_wrench" in arrays else None
            residual = checker.check(q, arrays["tau"][k], samples, base_wrench).base_residual
            dashboard.scalar("/plots/equilibrium/base_residual", t, residual)
        dashboard.contact_scalars(t, effectors)
    for t, text in run.summary.events:
        level = "WARN" if ("rejected" in text or "INFEASIBLE" in text) else "INFO"
        dashboard.text(t, text, level)
    dashboard.flush()
    recording.flush()
    recording.disconnect()


def _effectors_at(
    arrays: dict, k: int, preset: Preset, dashboard: Dashboard, frames: dict[str, np.ndarray]
) -> list[EffectorReference]:
    """Step ``k`` of a run log as the references the robot would publish. A point contact's frame
    C is rebuilt as SEIKO makes it: z the preset's normal, x from the effector frame at contact."""
    effectors = []
    for spec in preset.effectors:
        enabled = bool(arrays[f"enabled__{spec.name}"][k])
        target = arrays[f"target__{spec.name}"][k]
        orientation = target[3:]
        if not spec.is_plane:
            if not enabled:
                frames.pop(spec.name, None)
            elif spec.name not in frames:
                dashboard.kinematics.update(arrays["q"][k])
                rotation = dashboard.kinematics.frame(spec.name)[1]
                frames[spec.name] = pin.Quaternion(contact_frame(spec.normal, rotation)).coeffs()
            orientation = frames.get(spec.name, orientation)
        effectors.append(EffectorReference(
            spec.name, ContactPhase.ENABLED if enabled else ContactPhase.DISABLED, arrays[f"wrench__{spec.name}"][k],
            target[:3], target[3:], orientation,
        ))
    return effectors


def _raw_target_of_event(
    dashboard: Dashboard, event: PoseEvent, time: float, position: np.ndarray, rotation: np.ndarray
) -> None:
    """The raw target of a scenario pose event, from the pose (world) it starts at."""
    target = np.asarray(event.position, float) if event.position is not None else position + np.asarray(event.offset, float)
    if event.orientation_wxyz is not None:
        w, x, y, z = event.orientation_wxyz
        orientation = np.array([x, y, z, w])
    else:
        orientation = pin.Quaternion(rotation).coeffs()
    dashboard.raw_target(time, event.effector, target, orientation)
