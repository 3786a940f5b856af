"""CAN joint drivers: protocols, joint maps, the driver loop, an emulator and a Zenoh CAN bus.

Modules, one concept each:

- :mod:`~seiko.adapters.can.codec` — the :class:`JointCodec` interface, motor-space command/feedback
- :mod:`~seiko.adapters.can.mit` — MIT mini-cheetah mode (CubeMars AK, Damiao), actuator ranges table
- :mod:`~seiko.adapters.can.odrive` — ODrive CANSimple
- :mod:`~seiko.adapters.can.transmission` — joint space ↔ motor space (gear, direction, offset)
- :mod:`~seiko.adapters.can.joint_map` — the TOML joint map and its validation
- :mod:`~seiko.adapters.can.link` — one bus: errors, bus-off, re-open with backoff
- :mod:`~seiko.adapters.can.driver` — :class:`CanJointDriver`, the fixed-rate loop with watchdog
- :mod:`~seiko.adapters.can.emulator` — emulated actuators for tests (thread or process)
- :mod:`~seiko.adapters.can.zenoh_bus` — python-can interface ``"zenoh"`` (frames over Zenoh)
- :mod:`~seiko.adapters.can.bench` — loop-rate benchmark

Typical use by an adapter process::

    jm = load_joint_map("deploy/can/quadruped_go2_mit.toml")
    with CanJointDriver(jm) as driver:
        driver.enable()
        while running:
            driver.command(q_ref, qd_ref, tau_ref)
            publish(driver.state(), driver.status().as_dict())
"""

from seiko.adapters.can.codec import JointCodec, MotorCommand, MotorFeedback
from seiko.adapters.can.driver import (
    CanJointDriver,
    DriverMode,
    DriverStatus,
    JointFeedback,
    JointMode,
    JointStatus,
    LoopTiming,
)
from seiko.adapters.can.joint_map import JointMap, JointMapError, JointSpec, load_joint_map, loads_joint_map
from seiko.adapters.can.link import BusStatus, LinkState

__all__ = [
    "BusStatus",
    "CanJointDriver",
    "DriverMode",
    "DriverStatus",
    "JointCodec",
    "JointMap",
    "JointFeedback",
    "JointMapError",
    "JointMode",
    "JointSpec",
    "JointStatus",
    "LinkState",
    "LoopTiming",
    "MotorCommand",
    "MotorFeedback",
    "load_joint_map",
    "loads_joint_map",
]
