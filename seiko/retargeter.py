"""The retargeter: operator commands in, feasible whole-body references out (§6–§7, §14.3).

Per ``update(dt)``:

1. advance the contact-switching state machines (enable ratchet, unloading, release, timeout)
   and push mode;
2. command filters: an enabled contact's filter is held at its contact pose; a free effector's
   target is the filtered operator command (absolute target or clutch-relative tracker pose,
   plus an optional velocity command and the admittance of a measured push), bounded to
   spheres around the *current* effector pose, then low-passed and limited in velocity and
   acceleration — and kept from pushing into a surface it has touched (``seiko.touchdown``);
3. one SEIKO QP. If it fails, the state is held (zero velocity, last feasible q, λ, τ) and the
   failure is reported: ``update`` never raises for a numerical reason;
4. the 2 s fade-in after reset scales the solution (v, λ̇, τ̇) from 0 to 1;
5. integrate, and compute the joint positions sent ahead (``q_j + dt_ahead·v_j``).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Iterable
from dataclasses import dataclass, field, fields

import numpy as np
import pinocchio as pin

from seiko.admittance import admittance_velocity
from seiko.constraint_ratios import constraint_ratios
from seiko.contact import ContactAction, ContactPhase
from seiko.contact_switching import ContactSwitching
from seiko.feasibility import ContactSample
from seiko.filters import (
    FilterPoseCommand,
    PoseFilterParams,
    VelCommandParams,
    clamp_orientation_update_into_sphere,
    clamp_position_update_into_sphere,
)
from seiko.filters import quaternion
from seiko.filters.pose_command import IDENTITY, ZERO
from seiko.preset import Preset, PresetError
from seiko.protocol import EffectorReference, Header, Kind, Reference
from seiko.robot import Robot
from seiko.seiko_qp import SeikoQP, StepTimings
from seiko.solvers import DEFAULT_SOLVER, QPSolver
from seiko.static_id import solve_static_id
from seiko.touchdown import Touchdown, detect
from seiko.wire import all_finite

log = logging.getLogger(__name__)

# "No velocity command" and "no offset", shared: the 2 ms loop allocates none.
_STILL = (ZERO, ZERO)
_NO_OFFSET = (ZERO, IDENTITY)
_NO_WRENCH = np.zeros(6)
_NO_WRENCH.flags.writeable = False


def _nonzero(v: np.ndarray) -> bool:
    """Whether a short vector has a nonzero (or NaN) component: numpy's ``any()`` as floats,
    2.8 against 0.2 µs on six numbers, and the 2 ms loop asks it of every free effector. The
    commands at rest are the shared read-only zeros, known by identity (0.03 µs)."""
    if v is ZERO or v is _NO_WRENCH:
        return False
    return any(v.tolist())


def _finite_pose(position: np.ndarray, rotation: np.ndarray) -> bool:
    """Whether a target pose is finite numbers (a sum of floats: NaN and ±inf propagate)."""
    return math.isfinite(sum(position.tolist()) + sum(rotation.ravel().tolist()))


@dataclass
class PoseCommand:
    """The latest operator command of one effector (world frame).

    ``relative=False``: ``position``/``rotation`` are the target itself (bounded by the filter's
    spheres). ``relative=True``: they are a tracker pose whose displacement while ``clutch`` is
    held moves the target.
    """

    position: np.ndarray
    rotation: np.ndarray
    relative: bool = False
    clutch: bool = False


@dataclass
class UpdateResult:
    ok: bool
    fault: str | None = None
    events: list[str] = field(default_factory=list)
    timings: StepTimings = field(default_factory=StepTimings)
    iterations: int = 0


@dataclass
class StateSnapshot:
    """SEIKO's integrated state at one instant (``Retargeter.snapshot``)."""

    q: np.ndarray
    tau: np.ndarray
    wrenches: dict[str, np.ndarray]


def _params(cls: type, values: dict, where: str):
    allowed = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - allowed)
    if unknown:
        raise PresetError(f"{where}: unknown field {unknown[0]!r}; allowed: {sorted(allowed)}")
    return cls(**values)


class Retargeter:
    """SEIKO with contact switching, push mode, command filters and a start-up fade-in.

    Args:
        preset: the robot preset.
        robot: a model built from it (built here when omitted).
        solver: QP backend name or instance.
        dt_ahead: how far ahead (s) the joint position command is extrapolated.
        fade_in: duration (s) of the linear fade-in of the solution after ``reset``.
    """

    def __init__(
        self,
        preset: Preset,
        robot: Robot | None = None,
        solver: str | QPSolver = DEFAULT_SOLVER,
        dt_ahead: float = 0.006,
        fade_in: float = 2.0,
    ) -> None:
        self.preset = preset
        self.robot = robot if robot is not None else preset.robot()
        self.seiko = SeikoQP(self.robot, preset.effectors, preset.weights, solver, preset.support)
        where = str(preset.source or preset.name)
        self.pose_filter_params = _params(PoseFilterParams, preset.pose_filter, f"{where}: pose_filter")
        force_params = _params(VelCommandParams, preset.force_filter, f"{where}: force_filter")
        self.switching = ContactSwitching(self.seiko, force_params)
        self.filters = {name: FilterPoseCommand(self.pose_filter_params) for name in self.seiko.effectors}
        self.commands: dict[str, PoseCommand | None] = {name: None for name in self.seiko.effectors}
        self.velocity_commands = {name: _STILL for name in self.seiko.effectors}
        self.external_wrenches = {name: _NO_WRENCH for name in self.seiko.effectors}
        # Absolute commands carry no velocity: what pushes (admittance) and streamed velocities
        # add to them is kept as an offset, bounded like the filter's anchor (see update).
        self.offsets = {name: _NO_OFFSET for name in self.seiko.effectors}
        self.base_wrench_command = np.zeros(6)
        self.base_wrench = np.zeros(6)  # the one the last step's equilibrium holds
        self.touchdowns: dict[str, Touchdown] = {}  # free effectors resting on a surface
        self.admittance_enabled = True
        self._held: set[str] = set()  # contacts whose filter is held at the contact pose
        self.dt_ahead = dt_ahead
        self.fade_in = fade_in
        self.time = 0.0
        self.fade_ratio = 0.0
        self.fault: str | None = None
        self.consecutive_failures = 0

    # --- set-up -------------------------------------------------------------------------------

    @property
    def effector_names(self) -> list[str]:
        return list(self.seiko.effectors)

    def reset(self, joint_positions: np.ndarray | None = None) -> bool:
        """Start from ``joint_positions`` (nj, e.g. measured) or the preset's default posture.

        A floating base is placed so that the default contacts are centred on the world origin
        (their mean position at x = y = z = 0), keeping the posture's base orientation. Joints
        outside the enforced limits are clamped into them. Then the static inverse dynamics
        sets the contact wrenches and torques. Returns whether it found an equilibrium.
        """
        seiko, robot = self.seiko, self.robot
        q = initial_configuration(robot, self.preset, joint_positions)
        seiko.q = q
        seiko.v = np.zeros(robot.nv)
        for name in seiko.effectors:
            self.switching.start_disabled(name)
        seiko.update_kinematics()
        seiko.posture_target = q[robot.nq_base :].copy()
        for name, effector in seiko.effectors.items():
            effector.target_position, effector.target_rotation = seiko.effector_pose(name)
            self.filters[name].reset(effector.target_position, effector.target_rotation)
            self.commands[name] = None
            self.velocity_commands[name] = _STILL
            self.external_wrenches[name] = _NO_WRENCH
            self.offsets[name] = _NO_OFFSET
        self._held.clear()
        self.touchdowns.clear()
        seiko.base_wrench = self.base_wrench_command.copy()  # at rest, the static ID balances it at once
        self.base_wrench = seiko.base_wrench.copy()
        for spec in self.preset.effectors:
            if spec.enabled:
                self.switching.start_enabled(spec.name)
        solution = solve_static_id(seiko)
        seiko.hold()
        self.time = 0.0
        self.fade_ratio = 0.0
        self.consecutive_failures = 0
        self.fault = None if solution.ok else f"static inverse dynamics failed: {solution.status.value}"
        return solution.ok

    # --- commands -----------------------------------------------------------------------------

    def set_pose_target(
        self,
        name: str,
        position: np.ndarray,
        rotation: np.ndarray | None = None,
        relative: bool = False,
        clutch: bool = False,
    ) -> str | None:
        """Command an effector pose (world); returns the reason if it is refused.

        A contact (any phase but DISABLED) has no pose to command: its command is refused, not
        stored — a stored one would move the effector on its own once the contact is released.
        Without ``rotation``, the orientation target is kept as it is.
        """
        self._check_effector(name)
        if self.seiko.effectors[name].enabled:
            return f"{name} is a contact ({self.phase(name).value}): break the contact before moving it"
        position = np.asarray(position, dtype=float)
        if position.shape != (3,) or not all_finite(position):
            return f"{name}: a position is 3 finite numbers"
        if rotation is not None and not _is_rotation(np.asarray(rotation, dtype=float)):
            return f"{name}: the orientation is not a rotation"
        if rotation is None:
            previous = self.commands[name]
            rotation = previous.rotation if previous is not None else self.seiko.effectors[name].target_rotation
        self.commands[name] = PoseCommand(
            np.array(position, dtype=float), np.array(rotation, dtype=float), relative, clutch
        )
        return None

    def set_velocity_command(self, name: str, linear: np.ndarray, angular: np.ndarray | None = None) -> str | None:
        """Move the target at (linear m/s, angular rad/s, world) for the next update only;
        returns the reason if refused (not finite)."""
        self._check_effector(name)
        linear = np.array(linear, dtype=float)
        angular = np.zeros(3) if angular is None else np.array(angular, dtype=float)
        if linear.shape != (3,) or angular.shape != (3,) or not (all_finite(linear) and all_finite(angular)):
            return f"{name}: a velocity command is 3 + 3 finite numbers"
        self.velocity_commands[name] = (linear, angular)
        return None

    def set_external_wrench(self, name: str, wrench: np.ndarray | None) -> str | None:
        """The measured external wrench ``[f; τ]`` (N, Nm, world) on an effector, applied on the
        robot; it holds until replaced (``None`` clears it). On a free effector it moves the
        target through the admittance law (``seiko.admittance``); contacts ignore it. Refused
        (returns the reason; the wrench held so far is cleared) when not finite or beyond the
        preset's ``external_wrench`` bounds: a sensor fault must not move the robot."""
        self._check_effector(name)
        if wrench is None:
            self.external_wrenches[name] = _NO_WRENCH
            return None
        wrench = np.array(wrench, dtype=float)
        reason = self._wrench_problem(wrench)
        self.external_wrenches[name] = _NO_WRENCH if reason else wrench
        return f"{name}: {reason}" if reason else None

    def _wrench_problem(self, wrench: np.ndarray) -> str | None:
        spec = self.preset.external_wrench
        # In plain floats: a sensor's wrench arrives every tick, and numpy's per-call cost is
        # most of the check at six numbers.
        values = wrench.tolist() if wrench.shape == (6,) else None
        if values is None or not all(map(math.isfinite, values)):
            return "a wrench is 6 finite numbers [fx, fy, fz, tx, ty, tz]"
        if math.hypot(*values[:3]) > spec.max_force or math.hypot(*values[3:]) > spec.max_torque:
            return f"wrench beyond {spec.max_force:.0f} N / {spec.max_torque:.0f} Nm"
        return None

    def set_base_wrench(self, wrench: np.ndarray | None) -> str | None:
        """A known external wrench on the base ``[f; τ]`` (N, Nm; world axes, torque about the
        base frame origin) — a payload, a tether, a measured push at the torso; ``None`` clears
        it. It enters the equilibrium and the torques, ramped in at the preset's
        ``external_wrench`` rates so the contacts can follow. Returns the reason if refused."""
        wrench = np.zeros(6) if wrench is None else np.array(wrench, dtype=float)
        if not self.robot.floating_base:
            return "a fixed-base robot has no base wrench to balance"
        reason = self._wrench_problem(wrench)
        if reason:
            return f"base {reason}"
        self.base_wrench_command = wrench
        return None

    def request_contact(self, name: str, action: ContactAction | str) -> str | None:
        """Ask to make / break a contact or toggle push mode; returns the reason if refused."""
        self._check_effector(name)
        action = ContactAction(action)
        if action is ContactAction.ENABLE:
            reason = self.switching.request_enable(name)
            if reason is None:
                self.commands[name] = None
                self.velocity_commands[name] = _STILL
                self.offsets[name] = _NO_OFFSET
                self.touchdowns.pop(name, None)
        elif action is ContactAction.DISABLE:
            reason = self.switching.request_disable(name, self.time)
        else:
            reason = self.switching.set_push(name, action is ContactAction.PUSH_ON)
        return reason

    def freeze(self, names: Iterable[str] | None = None) -> None:
        """Hold the target of every free effector among ``names`` (None: all) where it is now
        (its operator is gone or silent, or another operator takes it over).

        The target SEIKO tracks becomes the command; velocity commands and external wrenches
        are dropped; the filters bring a moving target to rest smoothly. The target, not the
        effector pose: at a feasibility boundary, or where the posture task pulls against the
        target, the two differ, and holding the pose would release that trade-off and move
        the robot on its own (the demo's base rose 7 mm).
        """
        effectors = self.seiko.effectors
        for name in effectors if names is None else names:
            effector = effectors[name]
            self.velocity_commands[name] = _STILL
            self.external_wrenches[name] = _NO_WRENCH
            self.switching.set_normal_force_velocity(name, 0.0)
            if not effector.enabled:
                self.commands[name] = PoseCommand(effector.target_position.copy(), effector.target_rotation.copy())
                self.offsets[name] = _NO_OFFSET

    def set_normal_force_velocity(self, name: str, velocity: float) -> str | None:
        """Push mode: change the commanded normal force at ``velocity`` N/s (next update)."""
        self._check_effector(name)
        if not math.isfinite(velocity):
            return f"{name}: a normal force rate is a finite number"
        self.switching.set_normal_force_velocity(name, velocity)
        return None

    def set_streamed_rates(
        self, name: str, linear: np.ndarray, angular: np.ndarray, normal_force_rate: float
    ) -> list[str]:
        """An operator command's streamed rates, for the next update: the target's velocity when
        either part is non-zero, and the push-mode normal force rate when non-zero; returns the
        reasons of those refused."""
        reasons = []
        if _nonzero(np.asarray(linear, dtype=float)) or _nonzero(np.asarray(angular, dtype=float)):
            reasons.append(self.set_velocity_command(name, linear, angular))
        if normal_force_rate:
            reasons.append(self.set_normal_force_velocity(name, normal_force_rate))
        return [reason for reason in reasons if reason]

    # --- the loop -----------------------------------------------------------------------------

    def update(self, dt: float, prepare_next: bool = True) -> UpdateResult:
        """One control step; never raises for a numerical reason (see the module docstring).

        ``prepare_next``: compute the state-dependent part of the next QP now (kinematics and
        equilibrium terms at the new state), so that the next step's filters see the effector
        poses of the new state. A control loop passes False and calls ``prepare`` itself after
        publishing, to keep that work off the command-to-reference path.
        """
        seiko = self.seiko
        before = self.snapshot()
        events = self.switching.update(self.time, dt)
        for name in self.switching.released:
            # Tracking starts where the contact was: nothing commanded before it moves it.
            self.commands[name] = None
            self.velocity_commands[name] = _STILL
            self.offsets[name] = _NO_OFFSET
        for name, effector in seiko.effectors.items():
            flt = self.filters[name]
            if effector.enabled:
                # Held at the contact pose, so that tracking restarts from there on release.
                # The pose is fixed while the contact lasts: resetting once is enough.
                if name not in self._held:
                    flt.reset(effector.target_position, effector.target_rotation)
                    self._held.add(name)
                continue
            self._held.discard(name)
            center_p, center_R = seiko.effector_pose(name)
            command = self.commands[name]
            v_lin, v_ang = self.velocity_commands[name]
            touchdown = self._touchdown(name, center_p, center_R, events)
            if self.admittance_enabled and _nonzero(self.external_wrenches[name]):
                a_lin, a_ang = admittance_velocity(self.external_wrenches[name], effector.spec.admittance_params)
                if touchdown is not None:
                    a_lin = touchdown.tangential(a_lin)
                v_lin, v_ang = v_lin + a_lin, v_ang + a_ang
            if command is None:
                raw_p, raw_R, relative, clutch = center_p, center_R, True, False
            elif command.relative:
                raw_p, raw_R, relative, clutch = command.position, command.rotation, True, command.clutch
            else:
                raw_p, raw_R = self._offset_absolute(name, command, v_lin, v_ang, dt, center_p, center_R)
                relative, clutch = False, False
            if flt.params.use_raw_vr_pose != relative:
                flt.params = _with_mode(self.pose_filter_params, relative)
            effector.target_position, effector.target_rotation = flt.update(
                dt, clutch, raw_p, raw_R, v_lin, v_ang, center_p, center_R
            )
            if touchdown is not None:
                effector.target_position = touchdown.clamp(effector.target_position)
            self.velocity_commands[name] = _STILL
            if not _finite_pose(effector.target_position, effector.target_rotation):
                # Cannot happen with validated inputs; if it does, it must not reach the QP.
                flt.reset(center_p, center_R)
                effector.target_position, effector.target_rotation = center_p, center_R
                self.commands[name] = None
                events.append(f"{name}: non-finite target refused; the filter restarts from the effector")
        try:
            step = seiko.solve(dt)
        except Exception as error:  # noqa: BLE001 - the loop must survive any model/solver error
            log.exception("SEIKO step raised")
            seiko.hold()
            return self._failed(f"SEIKO step raised {type(error).__name__}: {error}", events)
        if not step.ok:
            seiko.hold()
            return self._failed(f"QP {step.status.value} ({step.message}); holding the last feasible state", events, step)
        seiko.integrate(dt, self.fade_ratio)
        if not seiko.state_is_finite():
            self.restore(before)
            return self._failed("the step produced a non-finite state: refused, the state restored", events, step)
        self.base_wrench = seiko.base_wrench.copy()
        self._ramp_base_wrench(dt)
        self.fade_ratio = min(1.0, self.fade_ratio + dt / self.fade_in) if self.fade_in > 0 else 1.0
        self.time += dt
        self.consecutive_failures = 0
        self.fault = None
        if prepare_next:
            self.prepare(dt)
        return UpdateResult(True, None, events, step.timings, step.iterations)

    def snapshot(self) -> StateSnapshot:
        """SEIKO's state (q, τ, the contact wrenches), for ``restore``."""
        seiko = self.seiko
        return StateSnapshot(
            seiko.q.copy(), seiko.tau.copy(), {n: e.wrench.copy() for n, e in seiko.effectors.items() if e.enabled}
        )

    def restore(self, snapshot: StateSnapshot) -> None:
        """Back to a snapshot's state, at rest: after a refused step, the robot continues from
        the last state it published, not from one nobody saw (continuity of the references)."""
        seiko = self.seiko
        seiko.q = snapshot.q.copy()
        seiko.tau = snapshot.tau.copy()
        for name, wrench in snapshot.wrenches.items():
            effector = seiko.effectors[name]
            if effector.enabled and effector.wrench.shape == wrench.shape:
                effector.wrench = wrench.copy()
        seiko.hold()
        seiko.update_kinematics()

    def _touchdown(self, name: str, position: np.ndarray, rotation: np.ndarray, events: list[str]) -> Touchdown | None:
        """The free effector's touchdown (``seiko.touchdown``): detected on its measured wrench,
        kept until it leaves the surface or its contact is made."""
        current = self.touchdowns.get(name)
        if current is not None:
            if not current.left(position):
                return current
            del self.touchdowns[name]
            events.append(f"{name}: off the surface")
        spec = self.seiko.effectors[name].spec
        wrench = self.external_wrenches[name]
        if spec.touchdown_threshold <= 0.0 or not _nonzero(wrench):
            return None
        normal = np.asarray(spec.normal, dtype=float) if spec.normal is not None else rotation[:, 2]
        touchdown = detect(wrench, normal / np.linalg.norm(normal), spec.touchdown_threshold, position)
        if touchdown is not None:
            self.touchdowns[name] = touchdown
            events.append(f"{name}: touchdown ({touchdown.force:.0f} N): it pushes no deeper until the contact is made")
        return touchdown

    def _ramp_base_wrench(self, dt: float) -> None:
        """Move the base wrench of the next steps toward the command, at the preset's rates
        (scaled by the fade-in, which scales the contacts' wrench rates that must follow)."""
        difference = self.base_wrench_command - self.seiko.base_wrench
        if not _nonzero(difference):
            return
        spec = self.preset.external_wrench
        step = np.array([spec.force_rate] * 3 + [spec.torque_rate] * 3) * (dt * self.fade_ratio)
        self.seiko.base_wrench = self.seiko.base_wrench + np.clip(difference, -step, step)

    def prepare(self, dt: float) -> None:
        """The next QP's state-dependent part (``SeikoQP.prepare``); never raises."""
        try:
            self.seiko.prepare(dt)
        except Exception:  # noqa: BLE001 - the next update reports the problem
            log.exception("preparing the next step failed")

    def _offset_absolute(self, name, command, v_lin, v_ang, dt, center_p, center_R):
        """An absolute target moved by the velocity commands received on top of it.

        The offset integrates ``dt·v`` (and ``dt·ω``) but, like the filter's anchor, the moved
        target may not leave the spheres around the current effector pose: pushing against a
        feasibility boundary does not wind it up.
        """
        offset = self.offsets[name]
        moving = _nonzero(v_lin) or _nonzero(v_ang)
        if offset is _NO_OFFSET and not moving:
            return command.position, command.rotation
        offset_p, offset_R = offset
        if moving:
            radius_p, radius_R = self.pose_filter_params.clamp_radius_lin, self.pose_filter_params.clamp_radius_ang
            moved_p = clamp_position_update_into_sphere(center_p, radius_p, command.position + offset_p, dt * v_lin)
            moved_R = clamp_orientation_update_into_sphere(center_R, radius_R, offset_R @ command.rotation, dt * v_ang)
            offset_p, offset_R = moved_p - command.position, moved_R @ command.rotation.T
            self.offsets[name] = (offset_p, offset_R)
        return command.position + offset_p, offset_R @ command.rotation

    def _failed(self, fault: str, events: list[str], step=None) -> UpdateResult:
        self.consecutive_failures += 1
        self.fault = fault
        return UpdateResult(
            False, fault, events, step.timings if step else StepTimings(), step.iterations if step else 0
        )

    # --- outputs ------------------------------------------------------------------------------

    def phase(self, name: str) -> ContactPhase:
        return self.switching.phase(name)

    def reference(self, header: Header | None = None, command_seq: int = 0, command_stamp: float = 0.0) -> Reference:
        """The whole-body reference now, as the robot service publishes it: ``header`` (default: an
        unsent one, seq 0, stamped with this retargeter's ``time``) and the newest operator
        command applied (``command_seq``, ``command_stamp``). Per effector: its phase, its wrench
        (planes local ``[f; τ]``, points the world force; zeros when disabled), the filtered
        target and the contact frame (a plane's target frame, a point's frame ``C``)."""
        seiko = self.seiko
        effectors = []
        for name, effector in seiko.effectors.items():
            if effector.enabled:
                wrench = effector.wrench.copy() if effector.is_plane else effector.world_force()
            else:
                wrench = np.zeros(effector.size)
            # In floats (bit-identical to pin.Quaternion(R).coeffs(), a third of its cost); a
            # plane's contact frame is its target frame, converted once.
            target = np.array(quaternion.from_array(effector.target_rotation))
            contact_frame = target.copy() if effector.is_plane else np.array(quaternion.from_array(effector.contact_rotation))
            effectors.append(EffectorReference(
                name, self.switching.phase(name), wrench, effector.target_position.copy(), target, contact_frame,
            ))
        return Reference(
            header or Header(Kind.REFERENCE, 0, self.time, "", 0), command_seq, command_stamp,
            seiko.q.copy(), seiko.v.copy(), seiko.tau.copy(), seiko.ahead_joint_positions(self.dt_ahead),
            effectors, self.base_wrench.copy(),
        )

    def contact_samples(self) -> list[ContactSample]:
        """The enabled contacts in the form the feasibility check takes."""
        samples = []
        for effector in self.seiko.contacts:
            samples.append(
                ContactSample(
                    spec=effector.spec,
                    wrench=effector.wrench.copy() if effector.is_plane else effector.world_force(),
                    target_position=effector.target_position.copy(),
                    target_rotation=effector.target_rotation.copy(),
                    rotation=effector.contact_rotation.copy(),
                    normal_force_max=effector.normal_force_max,
                )
            )
        return samples

    def constraint_ratios(self) -> dict[str, float]:
        return constraint_ratios(self.seiko)

    def active_constraints(self) -> list[str]:
        return self.seiko.active_constraints()

    def effector_pose(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        self._check_effector(name)
        return self.seiko.effector_pose(name)

    def _check_effector(self, name: str) -> None:
        if name not in self.seiko.effectors:
            raise KeyError(f"unknown effector {name!r}; {self.preset.name} has {self.effector_names}")


def initial_configuration(robot: Robot, preset: Preset, joint_positions: np.ndarray | None = None) -> np.ndarray:
    """The configuration SEIKO starts from (and a simulator should start the robot in).

    Joints: ``joint_positions`` (nj, e.g. measured) or the preset's default posture, clamped
    into the enforced limits. A floating base keeps the posture's orientation and is placed so
    that the preset's default contacts are centred on the world origin (their mean position at
    x = y = z = 0).
    """
    q = robot.q_default.copy()
    if joint_positions is not None:
        joints = np.asarray(joint_positions, dtype=float)
        if joints.shape != (robot.nj,) or not np.all(np.isfinite(joints)):
            raise ValueError(f"expected {robot.nj} finite joint positions, got shape {joints.shape}")
        q[robot.nq_base :] = joints
    joints = q[robot.nq_base :]
    lower, upper = robot.limits.position_lower, robot.limits.position_upper
    for i in np.nonzero((joints < lower) | (joints > upper))[0]:
        log.warning("joint %s at %.3f is outside [%.3f, %.3f]: clamped", robot.joint_names[i], joints[i], lower[i], upper[i])
    joints[:] = np.minimum(np.maximum(joints, lower), upper)
    defaults = [e for e in preset.effectors if e.enabled]
    if robot.floating_base and defaults:
        data = robot.model.createData()
        pin.framesForwardKinematics(robot.model, data, q)
        centre = np.mean([data.oMf[robot.frame_id(e.frame)].translation for e in defaults], axis=0)
        q[:3] -= centre
    return q


def _is_rotation(rotation: np.ndarray) -> bool:
    """Finite, ``R Rᵀ = I`` as ``np.allclose(R Rᵀ, I, atol=1e-6)`` has it (1.1e-5 on the diagonal,
    1e-6 off it) and ``det R > 0``: in floats, since every pose command passes here (numpy's
    allclose and det took ~50 µs of a command tick per effector)."""
    if rotation.shape != (3, 3):
        return False
    rows = rotation.tolist()
    if not all(math.isfinite(value) for row in rows for value in row):
        return False
    (a, b, c), (d, e, f), (g, h, i) = rows
    for diagonal in (a * a + b * b + c * c, d * d + e * e + f * f, g * g + h * h + i * i):
        if not abs(diagonal - 1.0) <= 1.1e-5:
            return False
    for off in (a * d + b * e + c * f, a * g + b * h + c * i, d * g + e * h + f * i):
        if not abs(off) <= 1e-6:
            return False
    return a * (e * i - f * h) - b * (d * i - f * g) + c * (d * h - e * g) > 0.0


def _with_mode(params: PoseFilterParams, relative: bool) -> PoseFilterParams:
    values = {f.name: getattr(params, f.name) for f in fields(params)}
    values["use_raw_vr_pose"] = relative
    return PoseFilterParams(**values)


def rotation_from_wxyz(wxyz) -> np.ndarray:
    """Rotation matrix of a unit quaternion given as ``[w, x, y, z]``."""
    w, x, y, z = (float(c) for c in wxyz)
    return quaternion.to_matrix(quaternion.normalized((x, y, z, w)))
