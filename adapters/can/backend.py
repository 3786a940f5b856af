"""The CAN backend of the adapter node: a robot's joints driven through ``CanJointDriver``.

Joint order: the adapter speaks the robot's joint order (the preset's); the joint map may list
the joints in any order and must name every one of them. Commands go out as MIT-style
impedance set-points — the reference's joint positions (sent ahead), its joint velocities as
velocity feed-forward and its static torques as torque feed-forward, with the map's gains.

Safety is layered: the driver clamps and slews every set-point and has its own watchdog (no
fresh command for ``command_timeout`` → damping, kp = 0 and kd > 0, then disable), which is the
one that acts on the hardware. ``hold()`` (the node's reference watchdog) therefore simply stops
commanding and lets the driver go to damping. When references flow again after the watchdog
disabled the drives, they are re-enabled: the driver starts every joint from its measured
position, so resuming is bumpless.
"""

from __future__ import annotations

import logging
import time

import numpy as np

from seiko.adapters.adapter import Measurement
from seiko.adapters.can.driver import CanJointDriver, DriverMode
from seiko.protocol import Reference

log = logging.getLogger(__name__)

ENABLE_RETRY = 0.5  # s between enable requests while the drives stay disabled


class CanBackend:
    def __init__(self, driver: CanJointDriver, joint_names: list[str], nv_base: int) -> None:
        missing = [n for n in joint_names if n not in driver.joint_names]
        if missing:
            raise ValueError(f"the joint map does not drive {missing}; it has {list(driver.joint_names)}")
        extra = [n for n in driver.joint_names if n not in joint_names]
        if extra:
            raise ValueError(f"the joint map drives joints the robot does not have: {extra}")
        # robot order -> map order, and back
        self._to_map = np.array([joint_names.index(n) for n in driver.joint_names])
        self._to_robot = np.array([list(driver.joint_names).index(n) for n in joint_names])
        self.driver = driver
        self.nv_base = nv_base
        self._enable_requested = -np.inf

    def command(self, positions: np.ndarray, torques: np.ndarray, reference: Reference) -> None:
        now = time.monotonic()
        if self.driver.mode is DriverMode.DISABLED and now - self._enable_requested > ENABLE_RETRY:
            log.info("references flowing and the drives are disabled: enabling")
            self._enable_requested = now
            self.driver.enable(timeout=0.0)
        velocities = reference.v[self.nv_base :]
        self.driver.command(
            positions[self._to_map], velocities=velocities[self._to_map], torques=torques[self._to_map]
        )

    def hold(self) -> None:
        log.warning("no reference: the drives go to damping on the driver's watchdog")

    def step(self, dt: float) -> Measurement:
        state = self.driver.state()
        order = self._to_robot
        positions = state.positions[order]
        # Until every joint has reported (NaN before), nothing is published: the robot service
        # must initialize from a complete measurement.
        valid = bool(np.all(np.isfinite(positions)))
        return Measurement(
            np.nan_to_num(positions), np.nan_to_num(state.velocities[order]), np.nan_to_num(state.torques[order]),
            valid=valid,
        )
