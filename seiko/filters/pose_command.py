"""Operator pose commands to bounded, smooth effector targets (seiko_algorithm.md §6.1, §6.2).

Poses are passed as a pair ``(position (3,), rotation (3, 3))`` of numpy arrays in the world
frame, not as ``pin.SE3``: every step works on the two parts separately (sphere clamps, lowpass,
bang-bang), so an SE3 object would only add construction cost on a 2 ms path.

Orientation offsets are WORLD-frame rotation vectors: ``log3(R_a R_bᵀ)`` carries ``R_b`` onto
``R_a`` and an update by ``δ`` is ``exp3(δ) R``.

``FilterPoseCommand``'s cycle is one compiled call (``seiko/_pose_command.cpp``) over its
state vector; ``PoseCommandProcessing`` (the clutch) works on floats, its rotation product on
quaternions (``seiko.filters.quaternion``): each numpy operation on a 3-vector or a 3x3 matrix
costs about a microsecond of call overhead, the float arithmetic a fraction of that.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from seiko import _pose_command
from seiko.filters import quaternion
from seiko.filters.quaternion import Quaternion, Vector3

# The zero vector and the identity rotation, read-only and shared: "no motion" on the 2 ms path
# (here and in ``seiko.retargeter``) allocates nothing.
ZERO = np.zeros(3)
ZERO.flags.writeable = False
IDENTITY = np.eye(3)
IDENTITY.flags.writeable = False
_STATE: dict[str, tuple[int, int]] = _pose_command.STATE


def yaw_split(rotation: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split ``R = R_yaw R_rp`` with ZYX Euler angles: ``R_yaw = Rz(atan2(R10, R00))``.

    ``R_rp = R_yawᵀ R`` is the remaining pitch-roll part ``Ry(pitch) Rx(roll)``. Computing it
    as a product (rather than from Euler angles) keeps ``R_yaw R_rp = R`` exact even at the
    ±90° pitch singularity, where the yaw itself is arbitrary.
    """
    yaw = math.atan2(rotation[1, 0], rotation[0, 0])
    c, s = math.cos(yaw), math.sin(yaw)
    r_yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return r_yaw, r_yaw.T @ rotation


class PoseCommandProcessing:
    """Clutch processing of an absolute tracker pose into a relative displacement (§6.1).

    While the clutch is released the offset follows the raw pose and the displacement is zero
    (``position = 0``, ``rotation = I``). While it is held, with the offset frozen at the last
    released pose and split as ``R_off = R_yaw R_rp``::

        position = R_yawᵀ · scaling_lin · (p_raw − p_off)
        rotation = R_yawᵀ · R_raw · R_rpᵀ  =  R_yawᵀ (R_raw R_offᵀ) R_yaw

    i.e. the world displacement since the press, expressed in a frame aligned with the
    operator's heading at the press (so that "forward" on the tracker is "forward" for the robot
    whatever way the operator faces). FilterPoseCommand's compiled cycle does the same; this is
    the clutch on its own, on floats (the rotation product on quaternions).
    """

    def __init__(self, scaling_lin: float = 1.0) -> None:
        self.scaling_lin = float(scaling_lin)
        self.is_integrating = False
        self._position: Vector3 = (0.0, 0.0, 0.0)
        self._rotation: Quaternion = quaternion.IDENTITY
        self._offset_p: Sequence[float] = (0.0, 0.0, 0.0)
        self._offset_rows: Sequence[Sequence[float]] = IDENTITY.tolist()
        self._yaw_cos, self._yaw_sin = 1.0, 0.0
        self._yaw_T: Quaternion = quaternion.IDENTITY
        self._rp_T: Quaternion = quaternion.IDENTITY

    @property
    def position(self) -> np.ndarray:
        """The last displacement's position (a new array)."""
        return np.array(self._position)

    @property
    def rotation(self) -> np.ndarray:
        """The last displacement's rotation (a new array)."""
        return quaternion.to_matrix(self._rotation)

    def reset(self, raw_p: np.ndarray, raw_R: np.ndarray) -> None:
        """Take ``(raw_p, raw_R)`` as the offset, with the clutch released."""
        self._release(np.asarray(raw_p, dtype=float).tolist(), np.asarray(raw_R, dtype=float).tolist())

    def _release(self, raw_p: Sequence[float], raw_rows: Sequence[Sequence[float]]) -> None:
        self._offset_p, self._offset_rows = raw_p, raw_rows
        self.is_integrating = False
        self._position = (0.0, 0.0, 0.0)
        self._rotation = quaternion.IDENTITY

    def update(self, is_clutch: bool, raw_p: np.ndarray, raw_R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Return the displacement ``(position, rotation)`` as new arrays. While released the raw
        pose becomes the offset."""
        raw_p, raw_rows = np.asarray(raw_p, dtype=float).tolist(), np.asarray(raw_R, dtype=float).tolist()
        if not is_clutch:
            self._release(raw_p, raw_rows)
            return self.position, self.rotation
        if not self.is_integrating:
            # The offset is frozen from the press on, so split it once per press.
            r_yaw, r_rp = yaw_split(np.array(self._offset_rows))
            self._yaw_cos, self._yaw_sin = float(r_yaw[0, 0]), float(r_yaw[1, 0])
            self._yaw_T = quaternion.from_array(r_yaw.T)
            self._rp_T = quaternion.from_array(r_rp.T)
        (px, py, pz), (ox, oy, oz) = raw_p, self._offset_p
        scaling, c, s = self.scaling_lin, self._yaw_cos, self._yaw_sin
        dx, dy, dz = scaling * (px - ox), scaling * (py - oy), scaling * (pz - oz)
        # R_yawᵀ = [[c, s, 0], [−s, c, 0], [0, 0, 1]]
        self._position = (c * dx + s * dy, c * dy - s * dx, dz)
        raw_q = quaternion.from_matrix(raw_rows)
        self._rotation = quaternion.multiply(quaternion.multiply(self._yaw_T, raw_q), self._rp_T)
        self.is_integrating = True
        return self.position, self.rotation


@dataclass(frozen=True)
class PoseFilterParams:
    """Parameters of ``FilterPoseCommand``; the defaults are the Talos values (§5.1).

    ``use_raw_vr_pose``: True = relative (clutch) mode, the raw pose is a tracker pose whose
    displacements while the clutch is held move the target; False = absolute mode, the raw pose
    IS the target, bounded to the clamp spheres around the center pose.
    ``is_local_frame``: velocity commands and relative displacements are expressed in the
    center (current effector) frame instead of the world frame.
    """

    use_raw_vr_pose: bool = True
    is_local_frame: bool = False
    scaling_lin: float = 1.0
    clamp_radius_lin: float = 0.03  # m
    clamp_radius_ang: float = 0.2  # rad
    cutoff_freq: float = 2.0  # Hz
    max_vel_lin: float = 0.2  # m/s
    max_acc_lin: float = 2.0  # m/s²
    max_vel_ang: float = 1.0  # rad/s
    max_acc_ang: float = 3.0  # rad/s²

    def __post_init__(self) -> None:
        for name in ("clamp_radius_lin", "clamp_radius_ang"):
            if not 0.0 <= getattr(self, name) < math.inf:
                raise ValueError(f"{name} must be non-negative and finite, got {getattr(self, name)}")
        for name in ("cutoff_freq", "max_vel_lin", "max_acc_lin", "max_vel_ang", "max_acc_ang"):
            if not 0.0 < getattr(self, name) < math.inf:
                raise ValueError(f"{name} must be positive and finite, got {getattr(self, name)}")
        if not math.isfinite(self.scaling_lin):
            raise ValueError(f"scaling_lin must be finite, got {self.scaling_lin}")


class FilterPoseCommand:
    """The effector target of a disabled contact, from the operator command (§6.2).

    Each ``update`` takes the operator inputs and the *center* pose (the current effector pose
    of the SEIKO model) and returns the filtered target::

        relative mode (use_raw_vr_pose):
            on clutch release: anchor ← target, projected into the spheres around the center
            (pos_c, rot_c) = PoseCommandProcessing(clutch, raw)
            anchor_p ← clamp_position_update_into_sphere(center_p, r_lin, anchor_p, dt·v_lin)
            anchor_R ← clamp_orientation_update_into_sphere(center_R, r_ang, anchor_R, dt·ω)
            world frame: target = (anchor_p + pos_c,           rot_c · anchor_R)
            local frame: target = (anchor_p + center_R · pos_c, anchor_R · rot_c)
                         (and v_lin, ω are rotated by center_R first)
        absolute mode:
            anchor = target = raw pose projected into the spheres around the center
        output = bang-bang(lowpass(target))        (per axis v/a limits, position and rotation)

    with ``PoseCommandProcessing``, the clamps of ``seiko.filters.clamp``, ``LowPass`` /
    ``LowPassRotation`` and ``FilterBangBangAcc`` / ``FilterBangBangAccRotation`` as defined
    there. The cycle itself is one compiled call (``seiko/_pose_command.cpp``, the same
    operations in the same order; 12–18 µs of Python floats before, 2.9 µs now), on a state
    vector whose named slots the properties read.

    The sphere clamps are what keep commands bounded: neither the integrated velocity command
    (which includes the admittance velocity, §10.1) nor an absolute target can get further than
    ``r_lin`` / ``r_ang`` from where the robot actually is, so nothing winds up while SEIKO is
    saturated (a target 1 m outside the workspace keeps the target 3 cm ahead of the effector,
    which stops at the reachable boundary), and releasing the clutch drops the unreachable part
    of a relative command.

    In absolute mode the clutch flag and the velocity command are ignored: the raw pose fully
    defines the target. ``params`` may be replaced between updates (e.g. to change mode); on a
    switch to relative mode the anchor continues from the last target.
    """

    def __init__(
        self,
        params: PoseFilterParams = PoseFilterParams(),
        position: np.ndarray = ZERO,
        rotation: np.ndarray = IDENTITY,
    ) -> None:
        self._state = np.zeros(_pose_command.STATE_SIZE)
        self.params = params
        self.reset(position, rotation)

    @property
    def params(self) -> PoseFilterParams:
        return self._params

    @params.setter
    def params(self, params: PoseFilterParams) -> None:
        self._params = params
        self._params_vector = np.array([float(getattr(params, name)) for name in _pose_command.PARAMS])

    def _slot(self, name: str) -> np.ndarray:
        start, size = _STATE[name]
        return self._state[start : start + size]

    def _pose(self, position: str, rotation: str) -> tuple[np.ndarray, np.ndarray]:
        return self._slot(position).copy(), quaternion.to_matrix(tuple(self._slot(rotation).tolist()))

    @property
    def anchor(self) -> tuple[np.ndarray, np.ndarray]:
        """The anchor pose (the target without the clutch displacement)."""
        return self._pose("anchor_p", "anchor_q")

    @property
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """The unfiltered target pose (before lowpass and bang-bang)."""
        return self._pose("target_p", "target_q")

    @property
    def value(self) -> tuple[np.ndarray, np.ndarray]:
        """The filtered output pose, as last returned by ``update``."""
        return self._pose("output_p", "output_q")

    @property
    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """The output's world linear and angular velocity (bang-bang states)."""
        return self._slot("output_v").copy(), self._slot("output_w").copy()

    def reset(self, position: np.ndarray, rotation: np.ndarray) -> None:
        """Hold the given pose: anchor, target and all filter states := pose, at rest.

        The wrapper calls this every cycle while the contact is enabled, so that the filter
        starts from the effector pose when the contact is released. The tracker offset is
        re-taken from the next raw pose.
        """
        position = np.array(position, dtype=float).reshape(3)
        q = quaternion.from_array(np.asarray(rotation, dtype=float).reshape(3, 3))
        self._state[:] = 0.0
        for name in ("anchor_p", "target_p", "lowpass_p", "output_p"):
            self._slot(name)[:] = position
        for name in ("anchor_q", "target_q", "lowpass_q", "output_q"):
            self._slot(name)[:] = q

    def update(
        self,
        dt: float,
        is_clutch: bool,
        raw_p: np.ndarray,
        raw_R: np.ndarray,
        v_lin: np.ndarray,
        v_ang: np.ndarray,
        center_p: np.ndarray,
        center_R: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One cycle; returns the filtered target ``(position, rotation)`` as new arrays.

        ``dt`` is the cycle period (s). ``v_lin`` (m/s) and ``v_ang`` (rad/s) are the velocity
        command (world frame, or center frame if ``is_local_frame``). ``center_p, center_R``
        is the current effector pose of the SEIKO model. An argument of the wrong shape raises
        ValueError and leaves the filter as it was.
        """
        return _pose_command.update(
            self._state, self._params_vector, dt, is_clutch, raw_p, raw_R, v_lin, v_ang, center_p, center_R
        )
