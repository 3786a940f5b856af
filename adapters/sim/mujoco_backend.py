"""The MuJoCo backend: the robot under rigid-body physics, joints driven by PD servos.

Each actuated joint tracks the commanded position with the feed-forward torque of the
reference, like a joint drive in impedance mode::

    τ = clamp(kp·(q* − q) + kd·(q̇* − q̇) + τ_ff, ±τ_max)

with ``q̇*`` the reference joint velocity (zero while holding). Physics runs at the model's
timestep (0.5 ms by default): each ``step(dt)`` advances ``round(dt / timestep)`` substeps.

Measured: joint positions, velocities and actuator torques (robot joint order), the base pose
``[x y z qx qy qz qw]`` (world) and, per effector, the wrench the world exerts on the robot
there — the contact forces on the effector's collision geoms plus any external wrench
applied with ``apply_external_wrench`` (what a force/torque sensor at the effector reads) —
as ``[f; τ]`` in world axes at the effector frame origin (N, Nm).

Headless (the default), ``step(dt)`` simulates exactly ``dt``: a test drives the backend
directly (``command`` + ``step`` in a loop) as fast as the machine allows. Under an
``AdapterNode`` (with ``clock=time.perf_counter``), its rate loop paces the ticks and each
step catches the simulation up with the wall clock, so that late ticks on a loaded machine do
not slow simulated time down.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import mujoco
import numpy as np

from seiko.adapters.adapter import Measurement
from seiko.adapters.sim.balance import BalanceLimits, BalanceMonitor
from seiko.adapters.sim.mjcf import SimModel, SimOptions, build_model
from seiko.contact import ContactPhase
from seiko.environment import Prop
from seiko.preset import Preset
from seiko.protocol import Reference
from seiko.retargeter import Retargeter

MAX_CATCH_UP = 10  # ticks a late real-time step may simulate at once


@dataclass
class _Push:
    """An external wrench on an effector: world ``[f; τ]`` at its frame origin, until ``end`` (s)."""

    effector: str
    wrench: np.ndarray
    end: float


class MujocoBackend:
    """A ``Backend`` (see ``seiko.adapters.adapter``) simulating ``sim``'s robot.

    Args:
        sim: the compiled model (``seiko.adapters.sim.mjcf.build_model``).
        q0: the initial configuration (Pinocchio order; e.g. ``initial_configuration``).
        torques0: the feed-forward torques held until the first command (nj, Nm), e.g. the
            static torques of ``q0``; zeros when omitted.
        monitor: balance figures to keep (``seiko.adapters.sim.balance``), or none.
        contacts0: the effectors in contact before the first reference (for the monitor).
        clock: the wall clock (s) to keep simulated time up with, e.g. ``time.perf_counter``;
            none: headless, each ``step(dt)`` simulates exactly ``dt``.
    """

    def __init__(
        self,
        sim: SimModel,
        q0: np.ndarray,
        torques0: np.ndarray | None = None,
        monitor: BalanceMonitor | None = None,
        contacts0: Iterable[str] = (),
        clock: Callable[[], float] | None = None,
    ) -> None:
        self.sim = sim
        self.model = sim.model
        self.data = mujoco.MjData(self.model)
        self.data.qpos[:] = sim.qpos_of(np.asarray(q0, dtype=float))
        mujoco.mj_forward(self.model, self.data)
        self.nj = len(sim.joint_names)
        self.nv_base = 6 if sim.base_qpos is not None else 0
        self._position = self.data.qpos[sim.qpos].copy()
        self._velocity = np.zeros(self.nj)
        self._torque = np.zeros(self.nj) if torques0 is None else np.array(torques0, dtype=float)
        self._reference_base = self._base_pose()
        self._contacts = set(contacts0)
        self._pushes: list[_Push] = []
        self.monitor = monitor
        self.step_cpu = 0.0  # s of this thread's CPU time spent in step()
        self.clock = clock
        self.dropped = 0.0  # s of wall-clock time the simulation gave up catching up (real time)
        self._wall_origin: float | None = None  # clock time at simulated time 0
        self._names = list(sim.effectors)
        self._sites = np.array([sim.effectors[n].site for n in self._names], dtype=int)
        self._bodies = np.array([sim.effectors[n].body for n in self._names], dtype=int)
        self._write_controls()

    # --- Backend -----------------------------------------------------------------------------

    def command(self, positions: np.ndarray, torques: np.ndarray, reference: Reference) -> None:
        """Track ``positions`` (rad) with ``torques`` (Nm) as feed-forward, at the reference's velocity."""
        self._position = np.array(positions, dtype=float)
        self._torque = np.array(torques, dtype=float)
        v = reference.v[self.nv_base :]
        self._velocity = v.copy() if v.shape == (self.nj,) else np.zeros(self.nj)
        if self.nv_base and reference.q.shape[0] == self.nj + 7:
            self._reference_base = reference.q[:7].copy()
        if reference.effectors:
            self._contacts = {e.name for e in reference.effectors if e.phase is not ContactPhase.DISABLED}
        self._write_controls()

    def hold(self) -> None:
        """Keep the last position and torque command, at rest (zero velocity reference)."""
        self._velocity[:] = 0.0
        self._write_controls()

    def step(self, dt: float) -> Measurement:
        """Simulate ``dt`` seconds (whole timesteps) and measure.

        In real time (with a ``clock``), the simulation instead catches up with the clock since
        the first step: a late tick simulates the time it missed, up to ``MAX_CATCH_UP`` ticks'
        worth; beyond that the rest is dropped (counted in ``dropped``).
        """
        start = time.thread_time()
        timestep = self.model.opt.timestep
        substeps = max(1, int(round(dt / timestep)))
        if self.clock is not None:
            now = self.clock()
            if self._wall_origin is None:
                self._wall_origin = now - self.time
            behind = int(round((now - self._wall_origin - self.time) / timestep))
            if behind > MAX_CATCH_UP * substeps:
                self.dropped += (behind - MAX_CATCH_UP * substeps) * timestep
                self._wall_origin += (behind - MAX_CATCH_UP * substeps) * timestep
                behind = MAX_CATCH_UP * substeps
            substeps = max(0, behind)
        self._apply_pushes()
        if substeps:
            mujoco.mj_step(self.model, self.data, nstep=substeps)
        measurement = self.measure()
        if self.monitor is not None:
            self.monitor.update(self.time, measurement.base_pose, self._reference_base, self.effector_frames(), self._contacts)
        self.step_cpu += time.thread_time() - start
        return measurement

    def summary(self) -> dict:
        """JSON-ready run figures: simulated time, CPU cost, balance (when monitored)."""
        summary = {
            "sim_time": self.time,
            "cpu_per_sim_second": self.step_cpu / self.time if self.time > 0 else 0.0,
            "dropped_time": self.dropped,
        }
        if self.monitor is not None:
            summary["balance"] = self.monitor.summary()
        return summary

    # --- interaction ---------------------------------------------------------------------------

    def apply_external_wrench(self, effector: str, wrench_world: np.ndarray, duration: float) -> None:
        """Push on ``effector`` with world ``[f; τ]`` (N, Nm) at its frame origin for ``duration`` s.

        Several pushes add up. The wrench is re-applied at the moving frame every ``step``.
        """
        if effector not in self.sim.effectors:
            raise KeyError(f"unknown effector {effector!r}; the model has {sorted(self.sim.effectors)}")
        wrench = np.asarray(wrench_world, dtype=float)
        if wrench.shape != (6,) or not np.all(np.isfinite(wrench)):
            raise ValueError(f"expected a finite 6-vector [f; tau], got {wrench!r}")
        self._pushes.append(_Push(effector, wrench.copy(), self.time + duration))

    # --- state -------------------------------------------------------------------------------

    @property
    def contacts(self) -> set[str]:
        """The effectors the newest reference treats as contacts (any phase but DISABLED)."""
        return set(self._contacts)

    @property
    def time(self) -> float:
        """Simulated time (s)."""
        return float(self.data.time)

    def measure(self) -> Measurement:
        """The current state: joints (robot order; actuator torques, clamped), base pose, wrenches."""
        sim, data = self.sim, self.data
        return Measurement(
            positions=data.qpos[sim.qpos].copy(),
            velocities=data.qvel[sim.dof].copy(),
            torques=data.qfrc_actuator[sim.dof].copy(),
            base_pose=self._base_pose(),
            wrenches=self.effector_wrenches(),
        )

    def effector_frames(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Effector → (world position, world rotation) of its frame, as simulated."""
        data = self.data
        return {
            name: (data.site_xpos[e.site].copy(), data.site_xmat[e.site].reshape(3, 3).copy())
            for name, e in self.sim.effectors.items()
        }

    def effector_wrenches(self) -> dict[str, np.ndarray]:
        """Effector → world ``[f; τ]`` on the robot at its frame origin: contacts + pushes.

        Each effector has its own body; MuJoCo's ``cfrc_ext`` is the external wrench on it
        (contact forces and ``xfrc_applied``), ``[τ; f]`` with τ about the subtree centre of
        mass of the body's root: shifted here to the frame origin ``p``, τ_p = τ_c + (c − p) × f.
        """
        model, data = self.model, self.data
        mujoco.mj_rnePostConstraint(model, data)
        external = data.cfrc_ext[self._bodies]
        centre = data.subtree_com[model.body_rootid[self._bodies]]
        force = external[:, 3:]
        wrenches = np.concatenate((force, external[:, :3] + _cross(centre - data.site_xpos[self._sites], force)), axis=1)
        return {name: wrenches[i] for i, name in enumerate(self._names)}

    # --- internals -----------------------------------------------------------------------------

    def _base_pose(self) -> np.ndarray:
        a = self.sim.base_qpos
        if a is None:
            return np.zeros(0)
        qpos = self.data.qpos
        return np.concatenate([qpos[a : a + 3], qpos[a + 4 : a + 7], qpos[a + 3 : a + 4]])

    def _write_controls(self) -> None:
        sim, ctrl = self.sim, self.data.ctrl
        ctrl[sim.servo] = self._position
        # The servo damps towards zero velocity; kd·q̇* turns that into velocity tracking.
        ctrl[sim.feedforward] = self._torque + sim.kd * self._velocity

    def _apply_pushes(self) -> None:
        """``xfrc_applied`` acts at each body's centre of mass: move each push there."""
        data = self.data
        data.xfrc_applied[:] = 0.0
        now = self.time
        self._pushes = [p for p in self._pushes if p.end > now]
        for push in self._pushes:
            effector = self.sim.effectors[push.effector]
            force, torque = push.wrench[:3], push.wrench[3:]
            lever = data.site_xpos[effector.site] - data.xipos[effector.body]
            data.xfrc_applied[effector.body, :3] += force
            data.xfrc_applied[effector.body, 3:] += torque + np.cross(lever, force)


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise ``a × b`` of two (k, 3) arrays: the expression ``np.cross`` evaluates, without its
    axis handling (five times its cost for a few rows, at every tick)."""
    (a0, a1, a2), (b0, b1, b2) = a.T, b.T
    return np.column_stack((a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0))


def standing_backend(
    preset: Preset,
    props: tuple[Prop, ...] = (),
    options: SimOptions = SimOptions(),
    limits: BalanceLimits = BalanceLimits(),
    clock: Callable[[], float] | None = None,
) -> MujocoBackend:
    """The preset's robot standing where SEIKO starts it, balance monitored.

    The configuration is ``initial_configuration`` (default contacts centred on the world
    origin: plane contacts rest on the ground at z = 0), the feed-forward torques are the
    static torques of SEIKO's static inverse dynamics there, so the robot stands before the
    first reference arrives. ``props`` add to the preset's.
    """
    retargeter = Retargeter(preset)
    if not retargeter.reset():
        raise RuntimeError(f"{preset.name}: no static equilibrium at the initial configuration: {retargeter.fault}")
    sim = build_model(preset, retargeter.robot, props, options)
    monitor = BalanceMonitor({e.name: e.normal for e in preset.effectors}, limits)
    contacts = {e.name for e in preset.effectors if e.enabled}
    return MujocoBackend(sim, retargeter.seiko.q.copy(), retargeter.seiko.tau.copy(), monitor, contacts, clock)
