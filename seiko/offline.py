"""Run a scenario offline: the retargeter stepped at ``dt``, every state checked and logged.

The log is a dict of arrays (the ``seiko retarget --log`` NPZ contract):

- ``t`` (N); ``q`` (N×nq, Pinocchio order); ``tau`` (N×nj); ``solve_time`` (N, s, the QP);
  ``step_time`` (N, s, the whole update); ``base_wrench`` (N×6, the known external wrench on
  the base that the equilibrium holds, world ``[f; τ]``);
- per effector E: ``wrench__E`` (plane: N×6 local [f; τ]; point: N×3 world), zero while
  disabled; ``enabled__E`` (N, bool); ``normal__E`` (N×3, the world contact normal while
  enabled — a plane's frame z, a point's contact frame z — zero otherwise); ``target__E`` (N×7,
  filtered target position and quaternion xyzw);
- ``meta``: a JSON string describing the model, effectors (contact kind, μ, the friction safety
  factor and the Coulomb coefficient ``mu_coulomb`` = their product the forces must respect,
  CoP rectangle, normal-force bounds, preset normal) and limits used.

An outside checker verifies friction from the log alone: for a point, ``f = wrench__E``,
``f_n = f · normal__E``; for a plane, ``f = wrench__E[:3]`` local, ``f_n = f_z``; then
``‖f − f_n n‖ <= mu_coulomb · f_n``.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from seiko.bimanual import BimanualQP
from seiko.feasibility import ContactSample, FeasibilityChecker, WorstMargins
from seiko.preset import EffectorSpec, Preset, PresetError, load_preset
from seiko.retargeter import Retargeter, rotation_from_wxyz
from seiko.robot import Robot
from seiko.scenario import BaseWrenchEvent, ContactEvent, PoseEvent, Scenario, WrenchEvent
from seiko.solvers import DEFAULT_SOLVER


MAX_EVENTS_SHOWN = 40


@dataclass
class RunSummary:
    steps: int
    failed_steps: int
    infeasible_steps: int
    step_time_p50: float
    step_time_p99: float
    solve_time_p50: float
    solve_time_p99: float
    max_torque_ratio: float
    max_base_residual: float
    max_friction_ratio: float
    max_cop_ratio: float
    min_position_margin: float
    max_contact_drift: float
    min_com_margin: float  # m, the CoM inside the support polygon on flat ground (inf: never flat)
    target_errors: dict[str, float]  # final distance, achieved pose to the commanded target (m)
    events: list[tuple[float, str]] = field(default_factory=list)

    def lines(self) -> list[str]:
        out = [
            f"steps               {self.steps}  (failed QPs: {self.failed_steps}, infeasible: {self.infeasible_steps})",
            f"step time           p50 {self.step_time_p50 * 1e6:7.0f} us   p99 {self.step_time_p99 * 1e6:7.0f} us",
            f"QP solve time       p50 {self.solve_time_p50 * 1e6:7.0f} us   p99 {self.solve_time_p99 * 1e6:7.0f} us",
            f"max torque ratio    {self.max_torque_ratio:.4f}",
            f"max equilibrium residual {self.max_base_residual:.2e} N (base, or carried object)",
            f"max friction ratio  {self.max_friction_ratio:.4f}",
            f"max CoP ratio       {self.max_cop_ratio:.4f}",
            f"min joint margin    {self.min_position_margin:.4f} rad",
            f"max contact drift   {self.max_contact_drift * 1e3:.4f} mm",
            f"min CoM margin      {self.min_com_margin * 1e3:.1f} mm (inside the support polygon, flat ground)",
        ]
        for name, error in self.target_errors.items():
            out.append(f"final target error  {name}: {error * 1e3:.1f} mm")
        for t, event in self.events[:MAX_EVENTS_SHOWN]:
            out.append(f"event  {t:7.3f} s  {event}")
        if len(self.events) > MAX_EVENTS_SHOWN:
            out.append(f"... and {len(self.events) - MAX_EVENTS_SHOWN} more events")
        return out


@dataclass
class RunLog:
    arrays: dict[str, np.ndarray]
    summary: RunSummary


def _effector_meta(spec: EffectorSpec) -> dict:
    return {
        "frame": spec.frame,
        "contact": spec.contact,
        "mu": spec.friction,
        "friction_safety": spec.friction_safety,
        "mu_coulomb": spec.coulomb_friction,
        "normal": list(spec.normal) if spec.normal is not None else None,
        "cop_half_size": list(spec.cop_half_size) if spec.is_plane else None,
        "normal_force": list(spec.normal_force),
    }


def _summary(
    arrays: dict[str, np.ndarray], failed: int, infeasible: int, worst: WorstMargins, residual: float,
    errors: dict[str, float], events: list[tuple[float, str]],
) -> RunSummary:
    n = arrays["t"].shape[0]
    step_times, solve_times = arrays["step_time"], arrays["solve_time"]
    return RunSummary(
        steps=n,
        failed_steps=failed,
        infeasible_steps=infeasible,
        step_time_p50=float(np.median(step_times)) if n else 0.0,
        step_time_p99=float(np.percentile(step_times, 99)) if n else 0.0,
        solve_time_p50=float(np.median(solve_times)) if n else 0.0,
        solve_time_p99=float(np.percentile(solve_times, 99)) if n else 0.0,
        max_torque_ratio=worst.torque_ratio,
        max_base_residual=residual,
        max_friction_ratio=worst.friction_ratio,
        max_cop_ratio=worst.cop_ratio,
        min_position_margin=float(worst.position_margin),
        max_contact_drift=worst.contact_drift,
        min_com_margin=float(worst.com_margin),
        target_errors=errors,
        events=events,
    )


def robot_meta(retargeter: Retargeter) -> dict:
    """What a log reader needs to interpret the arrays without the preset."""
    robot, preset = retargeter.robot, retargeter.preset
    limits = robot.limits
    return {
        "preset": preset.name,
        "urdf": str(robot.urdf_path),
        "root_joint": "free_flyer" if robot.floating_base else "fixed",
        "joint_names": robot.joint_names,
        "effectors": {e.name: _effector_meta(e) for e in preset.effectors},
        "limits": limits.as_dict(),
    }


class StepLog:
    """An offline run, one step at a time: each ``step`` updates the retargeter, checks the state
    with the independent feasibility check and logs it (the arrays of the module docstring)."""

    def __init__(self, retargeter: Retargeter, steps: int, origin: float = 0.0) -> None:
        self.retargeter = retargeter
        self.origin = origin  # s of retargeter time logged as t = 0
        self.checker = FeasibilityChecker(retargeter.robot, com_margin=retargeter.preset.support.com_margin)
        robot = retargeter.robot
        self.arrays: dict[str, np.ndarray] = {
            "t": np.zeros(steps),
            "q": np.zeros((steps, robot.nq)),
            "tau": np.zeros((steps, robot.nj)),
            "solve_time": np.zeros(steps),
            "step_time": np.zeros(steps),
            "base_wrench": np.zeros((steps, 6)),
        }
        for name in retargeter.effector_names:
            size = retargeter.seiko.effectors[name].size
            self.arrays[f"wrench__{name}"] = np.zeros((steps, size))
            self.arrays[f"enabled__{name}"] = np.zeros(steps, dtype=bool)
            self.arrays[f"normal__{name}"] = np.zeros((steps, 3))
            self.arrays[f"target__{name}"] = np.zeros((steps, 7))
        self.events: list[tuple[float, str]] = []
        self.failed = self.infeasible = 0
        self.worst = WorstMargins()
        self.k = 0

    def event(self, text: str) -> None:
        self.events.append((self.retargeter.time - self.origin, text))

    def step(self, dt: float) -> None:
        retargeter, arrays, k = self.retargeter, self.arrays, self.k
        start = time.perf_counter()
        result = retargeter.update(dt)
        arrays["step_time"][k] = time.perf_counter() - start
        arrays["solve_time"][k] = result.timings.solve
        self.events.extend((retargeter.time - self.origin, e) for e in result.events)
        if not result.ok:
            self.failed += 1
            self.event(result.fault or "step failed")
        report = self.checker.check(
            retargeter.seiko.q, retargeter.seiko.tau, retargeter.contact_samples(), retargeter.base_wrench
        )
        if not report.feasible:
            self.infeasible += 1
            self.event("INFEASIBLE: " + report.summary())
        self.worst.add(report)
        reference = retargeter.reference()
        arrays["t"][k] = retargeter.time - self.origin
        arrays["q"][k] = reference.q
        arrays["tau"][k] = reference.tau
        arrays["base_wrench"][k] = reference.base_wrench
        for name in retargeter.effector_names:
            effector, sent = retargeter.seiko.effectors[name], reference.effector(name)
            arrays[f"wrench__{name}"][k] = sent.wrench
            arrays[f"enabled__{name}"][k] = effector.enabled
            if effector.enabled:
                arrays[f"normal__{name}"][k] = effector.support_pose()[2][:, 2]
            arrays[f"target__{name}"][k, :3] = sent.target_position
            arrays[f"target__{name}"][k, 3:] = sent.target_orientation
        self.k += 1

    def finish(self, commanded: dict[str, np.ndarray]) -> RunLog:
        """The run, its summary with the final distance of each ``commanded`` effector to its
        last commanded position."""
        retargeter = self.retargeter
        errors = {
            name: float(np.linalg.norm(retargeter.effector_pose(name)[0] - position))
            for name, position in commanded.items()
        }
        summary = _summary(self.arrays, self.failed, self.infeasible, self.worst, self.worst.base_residual, errors, self.events)
        self.arrays["meta"] = np.array(json.dumps(robot_meta(retargeter)))
        return RunLog(self.arrays, summary)


def start_retargeter(preset: Preset, solver: str = DEFAULT_SOLVER, robot: Robot | None = None) -> Retargeter:
    """A retargeter reset in the preset's default posture. Raises ``PresetError`` if the robot
    cannot even start: no static equilibrium there (``seiko preset check`` says why)."""
    retargeter = Retargeter(preset, robot=robot, solver=solver)
    if not retargeter.reset():
        raise PresetError(f"{preset.location}: cannot start in the default posture: {retargeter.fault}")
    return retargeter


def run_scenario(
    scenario: Scenario, preset: Preset | None = None, solver: str = DEFAULT_SOLVER, robot: Robot | None = None
) -> RunLog:
    """Run ``scenario`` on ``preset`` (by default the one it names), its ``robot`` model built
    when not given. Raises ``PresetError`` if the preset's robot cannot even start: no static
    equilibrium in its default posture and contacts (``seiko preset check`` says why)."""
    preset = preset or load_preset(scenario.robot)
    if preset.bimanual is not None:
        return run_bimanual_scenario(scenario, preset, solver)
    retargeter = start_retargeter(preset, solver, robot)
    log = StepLog(retargeter, scenario.steps)
    commanded: dict[str, np.ndarray] = {}
    events = list(scenario.events)
    pushes: dict[str, float] = {}  # effector -> time its external wrench ends
    for _ in range(scenario.steps):
        while events and events[0].t <= retargeter.time + 1e-9:
            event = events.pop(0)
            if isinstance(event, WrenchEvent):
                retargeter.set_external_wrench(event.effector, np.array(event.wrench))
                pushes[event.effector] = event.t + event.duration
                log.event(_describe(event))
                continue
            if isinstance(event, BaseWrenchEvent):
                reason = retargeter.set_base_wrench(np.array(event.wrench))
                log.event(f"rejected base wrench: {reason}" if reason else _describe(event))
                continue
            reason = _apply(retargeter, event, commanded)
            log.event(reason or _describe(event))
        for name, end in list(pushes.items()):
            if retargeter.time >= end - 1e-9:
                retargeter.set_external_wrench(name, None)
                del pushes[name]
        log.step(scenario.dt)
    return log.finish(commanded)


def _apply(retargeter: Retargeter, event, commanded: dict) -> str | None:
    if isinstance(event, PoseEvent):
        position, rotation = retargeter.effector_pose(event.effector)
        target = np.array(event.position) if event.position is not None else position + np.array(event.offset)
        target_rotation = rotation_from_wxyz(event.orientation_wxyz) if event.orientation_wxyz else None
        reason = retargeter.set_pose_target(event.effector, target, target_rotation)
        if reason:
            return f"rejected pose of {event.effector}: {reason}"
        commanded[event.effector] = target
        return None
    assert isinstance(event, ContactEvent)
    reason = retargeter.request_contact(event.contact, event.action)
    return f"rejected {event.action.value} {event.contact}: {reason}" if reason else None


def _describe(event) -> str:
    if isinstance(event, BaseWrenchEvent):
        return f"base wrench {list(event.wrench)}"
    if isinstance(event, WrenchEvent):
        return f"{event.effector} pushed with {list(event.wrench)} for {event.duration} s"
    if isinstance(event, PoseEvent):
        what = f"offset {list(event.offset)}" if event.offset is not None else f"position {list(event.position)}"
        return f"{event.effector} target {what}"
    return f"{event.action.value} {event.contact}"


OBJECT = "object"  # the effector name scenarios use for the object of a bimanual preset


def run_bimanual_scenario(scenario: Scenario, preset: Preset, solver: str = DEFAULT_SOLVER) -> RunLog:
    """A bimanual preset: ``effector = "object"`` pose events move the carried object."""
    qp = BimanualQP(preset, solver=solver)
    if qp.fault:
        raise PresetError(f"{preset.location}: cannot start in the default posture: {qp.fault}")
    robot = qp.robot
    checker = FeasibilityChecker(robot)
    n = scenario.steps
    hands = [h.name for h in qp.hands]
    arrays: dict[str, np.ndarray] = {
        "t": np.zeros(n), "q": np.zeros((n, robot.nq)), "tau": np.zeros((n, robot.nj)),
        "solve_time": np.zeros(n), "step_time": np.zeros(n),
        "object__pose": np.zeros((n, 7)), "object__target": np.zeros((n, 7)), "object__equilibrium_error": np.zeros(n),
    }
    for name in hands:
        arrays[f"wrench__{name}"] = np.zeros((n, 6))
        arrays[f"enabled__{name}"] = np.ones(n, dtype=bool)
        arrays[f"normal__{name}"] = np.zeros((n, 3))
        arrays[f"target__{name}"] = np.zeros((n, 7))
    events = list(scenario.events)
    log_events: list[tuple[float, str]] = []
    commanded = None
    failed = infeasible = 0
    worst = WorstMargins()
    for k in range(n):
        while events and events[0].t <= qp.time + 1e-9:
            event = events.pop(0)
            if not (isinstance(event, PoseEvent) and event.effector == OBJECT):
                log_events.append((qp.time, f"ignored (bimanual presets take object poses): {_describe(event)}"))
                continue
            target = np.array(event.position) if event.position is not None else qp.object_position + np.array(event.offset)
            rotation = rotation_from_wxyz(event.orientation_wxyz) if event.orientation_wxyz else None
            qp.set_object_target(target, rotation)
            commanded = target
            log_events.append((qp.time, _describe(event)))
        start = time.perf_counter()
        result = qp.update(scenario.dt)
        arrays["step_time"][k] = time.perf_counter() - start
        arrays["solve_time"][k] = result.timings.solve
        if not result.ok:
            failed += 1
            log_events.append((qp.time, result.message))
        # Grasps move with the object: no drift check, the closure equality keeps them rigid.
        samples = [ContactSample(hand.spec, hand.wrench.copy(), None, None) for hand in qp.hands]
        report = checker.check(qp.q, qp.tau, samples)
        if not report.feasible:
            infeasible += 1
            log_events.append((qp.time, "INFEASIBLE: " + report.summary()))
        worst.add(report)
        arrays["t"][k], arrays["q"][k], arrays["tau"][k] = qp.time, qp.q, qp.tau
        arrays["object__pose"][k] = np.concatenate((qp.object_position, pin.Quaternion(qp.object_rotation).coeffs()))
        arrays["object__target"][k] = np.concatenate((qp.target_position, pin.Quaternion(qp.target_rotation).coeffs()))
        arrays["object__equilibrium_error"][k] = qp.equilibrium_residual
        world_target = pin.SE3(qp.target_rotation, qp.target_position)
        for i, name in enumerate(hands):
            arrays[f"wrench__{name}"][k] = qp.hands[i].wrench
            arrays[f"normal__{name}"][k] = qp.data.oMf[qp.hands[i].frame_id].rotation[:, 2]
            target = world_target * qp.hand_in_object[i]
            arrays[f"target__{name}"][k] = np.concatenate((target.translation, pin.Quaternion(target.rotation).coeffs()))
    errors = {OBJECT: float(np.linalg.norm(qp.object_position - commanded))} if commanded is not None else {}
    # The object's equilibrium is the bimanual counterpart of the base's (fixed base: 0).
    residual = float(np.max(arrays["object__equilibrium_error"])) if n else 0.0
    summary = _summary(arrays, failed, infeasible, worst, residual, errors, log_events)
    meta = {
        "preset": preset.name, "urdf": "composed", "root_joint": "fixed", "joint_names": robot.joint_names,
        "object_mass": qp.object_mass,
        "effectors": {h.name: _effector_meta(h.spec) for h in qp.hands},
        "limits": robot.limits.as_dict(),
    }
    arrays["meta"] = np.array(json.dumps(meta))
    return RunLog(arrays, summary)
