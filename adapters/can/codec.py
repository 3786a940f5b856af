"""The joint-codec interface: what every CAN actuator protocol must provide.

A codec turns one actuator's commands into :class:`can.Message` frames and that
actuator's replies back into measurements. It works in **motor space** (the
actuator's output shaft, radians, rad/s, Nm, after the actuator's own gearbox);
the joint layer (:mod:`seiko.adapters.can.transmission`) converts to and from joint
space. Codecs know nothing about buses, threads or time.

Command law every codec must realise on the actuator (the MIT "impedance" law)::

    tau = kp * (position - theta) + kd * (velocity - omega) + torque

with ``theta, omega`` the measured motor position and velocity.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import can


@dataclass(frozen=True, slots=True)
class MotorCommand:
    """One impedance set-point in motor space.

    Units: position rad, velocity rad/s, kp Nm/rad, kd Nm·s/rad, torque Nm
    (feed-forward).
    """

    position: float
    velocity: float
    kp: float
    kd: float
    torque: float


@dataclass(frozen=True, slots=True)
class MotorFeedback:
    """What one received frame says about one actuator, in motor space.

    Protocols that spread the state over several frames (ODrive) fill only the
    fields their frame carries and leave the rest ``None``.

    Units: position rad, velocity rad/s, torque Nm, temperatures °C.
    ``error_code`` is the protocol's own code (0 = no error). ``enabled`` is
    what the actuator reports about its power stage (``None`` when the
    protocol does not say).
    """

    position: float | None = None
    velocity: float | None = None
    torque: float | None = None
    temperature: float | None = None
    motor_temperature: float | None = None
    error_code: int | None = None
    enabled: bool | None = None


class JointCodec(Protocol):
    """Frames for one actuator. Every method returns the frames to send, in order."""

    #: Arbitration ids on which this actuator's replies can arrive.
    feedback_ids: frozenset[int]
    #: Whether feedback carries ``enabled``; if so, an enable is confirmed only by it.
    reports_enabled: bool

    def command(self, cmd: MotorCommand) -> list[can.Message]:
        """Frames that set the impedance set-point ``cmd``."""
        ...

    def enable(self) -> list[can.Message]:
        """Frames that power the actuator's control loop."""
        ...

    def disable(self) -> list[can.Message]:
        """Frames that put the actuator in its idle (no torque) state."""
        ...

    def estop(self) -> list[can.Message]:
        """The protocol's emergency stop (falls back to :meth:`disable`)."""
        ...

    def set_zero(self) -> list[can.Message]:
        """Frames that make the current shaft position the actuator's zero."""
        ...

    def clear_errors(self) -> list[can.Message]:
        """Frames that clear latched actuator errors (empty if the protocol has none)."""
        ...

    def decode(self, msg: can.Message) -> MotorFeedback | None:
        """The feedback in ``msg`` if it comes from this actuator, else ``None``."""
        ...
