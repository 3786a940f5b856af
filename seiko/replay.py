"""A recorded operator session (``seiko.recording``) replayed offline, as the robot service
would have applied it: ``seiko retarget SESSION.jsonl``.

The replay steps the retargeter at the robot's rate (the recording's ``rate_hz``) and applies
each message at the step of the tick the live robot applied it in, where the recording knows
it (its ``applied`` lines, from the robot's statuses), else at the first step at or after the
time it was sent; the way the robot service's tick does (``seiko.services.robot.service``), in
the same order:

1. contact requests, then base wrenches (a ``base`` frame one turned into world axes by the
   base orientation), in the order they were sent;
2. the newest effector commands: their pose targets (``absolute`` or ``relative`` with the
   clutch); with no effector command for ``command_timeout`` the targets freeze where they
   are, as the robot's do when its operator goes quiet (the live robot starts frozen too);
3. their velocities and normal force rates, acting for ``velocity_timeout`` after the message;
4. pushes, as the measured external wrench of their effector for ``wrench_timeout`` after
   each message (what an ideal sensor would report; a physics simulation measures less);
5. one step, checked and logged as ``seiko.offline`` does for a scenario.

Before t = 0 the replay holds the robot frozen for as long as the live robot had run (the
header's ``robot_ticks``, up to the retargeter's start-up fade-in), so that the replayed
motions start from a faded-in solver, as the live ones did. It runs ``tail`` seconds past the
last message, so the last motions settle.

Applied at the robot's ticks, a replay reproduces the live references while the robot moves,
not only where it rests. What it cannot reproduce: the timing of a message whose tick is
unknown (a lost status, a version 1 recording: it is applied when it was sent, milliseconds
before the robot did), a physics simulation's measured joints and wrenches, and a robot
restart during the session.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from seiko.filters import quaternion
from seiko.offline import RunLog, StepLog, start_retargeter
from seiko.preset import Preset, PresetError, load_preset
from seiko.protocol import EffectorCommand, PoseMode, WrenchFrame
from seiko.recording import BaseWrenchMessage, ContactMessage, EffectorsMessage, PushMessage, Recording
from seiko.retargeter import Retargeter
from seiko.robot import Robot
from seiko.solvers import DEFAULT_SOLVER


@dataclass(frozen=True)
class ReplayTiming:
    """The robot service's timeouts (its ``RobotConfig`` defaults; a test keeps them equal)."""

    command_timeout: float = 0.5  # s without an effector command: the targets freeze
    velocity_timeout: float = 0.1  # s a streamed velocity keeps acting after its message
    wrench_timeout: float = 0.1  # s a push keeps acting after its message


class _Replayer:
    """The robot service's handling of operator messages, one tick at a time (no network)."""

    def __init__(self, retargeter: Retargeter, log: StepLog, timing: ReplayTiming) -> None:
        self.retargeter, self.log, self.timing = retargeter, log, timing
        self.names = set(retargeter.effector_names)
        self.last_command: EffectorsMessage | None = None
        self.frozen = True
        self.pushes: dict[str, tuple[np.ndarray, float]] = {}  # effector -> (world wrench, time)
        self.commanded: dict[str, np.ndarray] = {}  # effector -> its last absolute target position

    def tick(self, now: float, due: list) -> None:
        """Apply the messages ``due`` at replay time ``now`` (s since the recording's start)."""
        fresh = None
        for message in due:
            if isinstance(message, ContactMessage):
                self._contact(message)
            elif isinstance(message, BaseWrenchMessage):
                self._base_wrench(message)
            elif isinstance(message, PushMessage):
                if message.effector in self.names:
                    self.pushes[message.effector] = (np.array(message.wrench), message.t)
                else:
                    self.log.event(f"push on unknown effector {message.effector!r} ignored")
            elif self._known(message):
                fresh = message
        if fresh is not None:
            self.last_command = fresh
        stale = self.last_command is None or now - self.last_command.t > self.timing.command_timeout
        if stale:
            if not self.frozen:
                self.retargeter.freeze()
                self.frozen = True
                self.log.event(f"targets frozen: no command for {self.timing.command_timeout:.2f} s")
        elif fresh is not None:
            self.frozen = False
            self._poses(fresh.commands)
        if not self.frozen and self.last_command is not None and now - self.last_command.t < self.timing.velocity_timeout:
            self._rates(self.last_command.commands)
        for name, (wrench, sent) in self.pushes.items():
            self.retargeter.set_external_wrench(name, wrench if now - sent < self.timing.wrench_timeout else None)

    def _known(self, message: EffectorsMessage) -> bool:
        unknown = [c.name for c in message.commands if c.name not in self.names]
        if unknown:
            self.log.event(f"rejected effector commands: unknown effector {unknown[0]!r}")
        return not unknown

    def _contact(self, message: ContactMessage) -> None:
        if message.effector not in self.names:
            self.log.event(f"rejected {message.action.value}: unknown effector {message.effector!r}")
            return
        reason = self.retargeter.request_contact(message.effector, message.action)
        what = f"{message.action.value} {message.effector}"
        self.log.event(f"rejected {what}: {reason}" if reason else f"{what} requested")

    def _base_wrench(self, message: BaseWrenchMessage) -> None:
        wrench = np.array(message.wrench)
        if message.frame is WrenchFrame.LOCAL:
            rotation = pin.Quaternion(self.retargeter.seiko.q[3:7]).toRotationMatrix()
            wrench = np.concatenate((rotation @ wrench[:3], rotation @ wrench[3:]))
        reason = self.retargeter.set_base_wrench(wrench)
        self.log.event(f"rejected base wrench: {reason}" if reason else f"base wrench {np.round(wrench, 1).tolist()}")

    def _poses(self, commands: tuple[EffectorCommand, ...]) -> None:
        for command in commands:
            if command.mode is PoseMode.NONE:
                continue
            rotation = quaternion.to_matrix(quaternion.normalized(command.orientation.tolist()))
            relative = command.mode is PoseMode.RELATIVE
            reason = self.retargeter.set_pose_target(command.name, command.position, rotation, relative=relative, clutch=command.clutch)
            if reason:
                self.log.event(f"rejected pose of {command.name}: {reason}")
            elif not relative:
                self.commanded[command.name] = np.array(command.position)

    def _rates(self, commands: tuple[EffectorCommand, ...]) -> None:
        for command in commands:
            for reason in self.retargeter.set_streamed_rates(
                command.name, command.linear_velocity, command.angular_velocity, command.normal_force_rate
            ):
                self.log.event(f"rejected rates of {command.name}: {reason}")


def replay_recording(
    recording: Recording, preset: Preset | None = None, solver: str = DEFAULT_SOLVER, robot: Robot | None = None,
    tail: float = 2.0, timing: ReplayTiming = ReplayTiming(),
) -> RunLog:
    """Replay ``recording`` on ``preset`` (by default the one its header names); the log's ``t``
    is the recording's time (0 at its start). Raises ``PresetError`` if the robot cannot start."""
    preset = preset or load_preset(recording.header.preset)
    if preset.bimanual is not None:
        raise PresetError(f"{preset.location}: a bimanual preset runs offline only; no session to replay")
    dt = 1.0 / recording.header.rate_hz
    retargeter = start_retargeter(preset, solver, robot)
    retargeter.freeze()  # the robot service starts frozen, until its operator's first command
    ticks = recording.header.robot_ticks
    lead_in = retargeter.fade_in if ticks is None else min(ticks * dt, retargeter.fade_in)
    for _ in range(int(round(lead_in / dt))):
        retargeter.update(dt)
    origin = retargeter.time
    steps = int(np.ceil((recording.duration + tail) / dt - 1e-9)) + 1
    log = StepLog(retargeter, steps, origin)
    replayer = _Replayer(retargeter, log, timing)
    messages = at_robot_ticks(recording)
    index = 0
    for k in range(steps):
        now = k * dt
        due = []
        while index < len(messages) and messages[index].t <= now + 1e-9:
            due.append(messages[index])
            index += 1
        replayer.tick(now, due)
        log.step(dt)
    return log.finish(replayer.commanded)


def at_robot_ticks(recording: Recording) -> list:
    """The messages, each timed at the replay step of the tick that applied it live, where known.

    The live robot applied a message in tick ``N`` (its status's ``ticks`` after that tick's
    step); the replay's step ``k`` (time ``k·dt``) is the robot's tick ``robot_ticks + k + 1``.
    A message the robot sent no tick for was overtaken in its inbox by a newer one of the same
    kind within a tick (effector commands: only the newest counts), so it takes the tick of the
    next message that has one — where the newer one overrides it, as live; a message after
    the last known tick keeps the time it was sent, or that tick's if later (the robot applies
    messages in their order), and pushes theirs (the simulated robot's, never the robot
    service's). Messages of one step keep their sending order.
    """
    origin = recording.header.robot_ticks
    if origin is None:
        return list(recording.messages)
    dt = 1.0 / recording.header.rate_hz
    timed, tick = [], None
    for message in reversed(recording.messages):
        if getattr(message, "seq", None) is not None:
            tick = message.tick if message.tick is not None else tick
            if tick is not None:
                message = dataclasses.replace(message, t=max(0.0, (tick - origin - 1) * dt))
        timed.append(message)
    ordered, latest = [], 0.0
    for message in reversed(timed):
        if getattr(message, "seq", None) is not None:
            if message.t < latest:
                message = dataclasses.replace(message, t=latest)
            latest = message.t
        ordered.append(message)
    return sorted(ordered, key=lambda m: m.t)
