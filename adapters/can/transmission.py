"""Joint space ↔ motor space through an ideal, lossless transmission.

With gear ratio ``g > 0`` (motor turns per joint turn, after the actuator's own
gearbox), direction ``d ∈ {+1, -1}`` and joint offset ``q0`` (joint position at
motor zero, rad)::

    q     = d * theta / g + q0          theta = g * d * (q - q0)
    q_dot = d * omega / g               omega = g * d * q_dot
    tau_j = g * d * tau_m               tau_m = d * tau_j / g      (power tau*q_dot conserved)
    kp_j  = g**2 * kp_m                 kp_m  = kp_j / g**2        (same for kd)

Joint units: rad, rad/s, Nm, Nm/rad, Nm·s/rad; motor units the same, motor side.
"""

from __future__ import annotations

from dataclasses import dataclass

from seiko.adapters.can.codec import MotorCommand


@dataclass(frozen=True, slots=True)
class Transmission:
    """Gear ratio, direction and offset between one joint and its actuator."""

    gear_ratio: float = 1.0
    direction: int = 1
    offset: float = 0.0

    def position_to_motor(self, q: float) -> float:
        return self.gear_ratio * self.direction * (q - self.offset)

    def position_to_joint(self, theta: float) -> float:
        return self.direction * theta / self.gear_ratio + self.offset

    def velocity_to_motor(self, q_dot: float) -> float:
        return self.gear_ratio * self.direction * q_dot

    def velocity_to_joint(self, omega: float) -> float:
        return self.direction * omega / self.gear_ratio

    def torque_to_motor(self, tau: float) -> float:
        return self.direction * tau / self.gear_ratio

    def torque_to_joint(self, tau_m: float) -> float:
        return self.gear_ratio * self.direction * tau_m

    def gain_to_motor(self, k: float) -> float:
        return k / self.gear_ratio**2

    def command_to_motor(self, q: float, q_dot: float, kp: float, kd: float, tau: float) -> MotorCommand:
        """A joint-space impedance set-point as the actuator must see it."""
        return MotorCommand(
            position=self.position_to_motor(q),
            velocity=self.velocity_to_motor(q_dot),
            kp=self.gain_to_motor(kp),
            kd=self.gain_to_motor(kd),
            torque=self.torque_to_motor(tau),
        )
