"""The kinematic backend: ideal tracking, no physics.

The measured joints are exactly the last commanded ones, velocities their finite difference,
torques the reference's; the base pose is the reference's. Useful for fast tests and for
running the stack where physics does not matter.
"""

from __future__ import annotations

import numpy as np

from seiko.adapters.adapter import Measurement
from seiko.protocol import Reference


class KinematicBackend:
    def __init__(self, initial_positions: np.ndarray) -> None:
        self.positions = np.array(initial_positions, dtype=float)
        self._previous = self.positions.copy()
        self.torques = np.zeros_like(self.positions)
        self.base_pose = np.zeros(0)

    def command(self, positions: np.ndarray, torques: np.ndarray, reference: Reference) -> None:
        self.positions = np.array(positions, dtype=float)
        self.torques = np.array(torques, dtype=float)
        if reference.q.shape[0] == self.positions.shape[0] + 7:
            self.base_pose = reference.q[:7].copy()

    def hold(self) -> None:
        """Keep the last commanded positions."""

    def step(self, dt: float) -> Measurement:
        velocities = (self.positions - self._previous) / dt
        self._previous = self.positions.copy()
        return Measurement(self.positions.copy(), velocities, self.torques.copy(), self.base_pose.copy())
