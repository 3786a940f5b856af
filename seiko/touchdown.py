"""Touchdown: a free effector that meets a surface stops pushing into it.

A position-controlled effector that touches a surface before its contact is made presses on it
with its servos' stiffness times how far its reference runs on into the surface, a force the
balance of the model knows nothing about: a swing foot lowered a centimetre into a step can tip
a humanoid over, and a hand that the admittance lets bounce off a wall slides along it.

A touchdown is detected on the measured wrench: the force the surface exerts along the
effector's contact normal ``n`` (the preset's normal, else the effector frame's z; it points
from the surface to the robot) reaches ``touchdown_force``. From then on, until the contact is
made or the effector leaves the surface (its pose ``RELEASE_DISTANCE`` off the touchdown plane):

- the target goes no deeper than ``d = PRELOAD_DEPTH`` behind the touchdown plane through the
  effector's pose ``p_0`` (what the servos press with while the contact is made)::

      p_t ← p_t − min(0, (p_t − p_0)·n + d) n

- the admittance acts only along the surface: its normal part would retract the effector from
  the very push the contact is to be made on, and with the lag of the servos make it bounce off
  (in MuJoCo a hand bouncing on a wall slid 2 mm; held, 0.2 mm).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RELEASE_DISTANCE = 0.01  # m off the touchdown plane: the effector has left the surface
PRELOAD_DEPTH = 0.005  # m the target may still go behind the touchdown plane: a light press


@dataclass
class Touchdown:
    """Where a free effector touched a surface: a point of the plane and its normal (world)."""

    point: np.ndarray
    normal: np.ndarray
    force: float  # N along the normal, when it was detected

    def clamp(self, target: np.ndarray) -> np.ndarray:
        """The target, no deeper than ``PRELOAD_DEPTH`` behind the touchdown plane."""
        depth = float((target - self.point) @ self.normal) + PRELOAD_DEPTH
        return target - depth * self.normal if depth < 0.0 else target

    def tangential(self, velocity: np.ndarray) -> np.ndarray:
        """A velocity without its normal component."""
        return velocity - float(velocity @ self.normal) * self.normal

    def left(self, position: np.ndarray) -> bool:
        """Whether the effector at ``position`` is off the surface."""
        return float((position - self.point) @ self.normal) > RELEASE_DISTANCE


def detect(wrench: np.ndarray, normal: np.ndarray, threshold: float, position: np.ndarray) -> Touchdown | None:
    """A touchdown if the measured wrench ``[f; τ]`` (world, on the robot) pushes along the
    unit ``normal`` with at least ``threshold`` N, else None."""
    force = float(np.asarray(wrench[:3]) @ normal)
    if force < threshold:
        return None
    return Touchdown(np.array(position, dtype=float), np.array(normal, dtype=float), force)
