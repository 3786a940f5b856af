"""Operator pose commands to bounded, smooth effector targets (seiko_algorithm.md §6.1, §6.2).

Poses are passed as a pair ``(position (3,), rotation (3, 3))`` of numpy arrays in the world
frame, not as ``pin.SE3``: every step works on the two parts separately (sphere clamps, lowpass,
bang-bang), so an SE3 object would only add construction cost on a 2 ms path.

Orientation offsets are WORLD-frame rotation vectors: ``log3(R_a R_bᵀ)`` carries ``R_b`` onto
``R_a`` and an update by ``δ`` is ``exp3(δ) R``.

Inside ``FilterPoseCommand.update`` the poses are floats: positions as float 3-vectors and
rotations as quaternion tuples (``seiko.filters.quaternion``), converted from the arguments on
entry and to new arrays on return. Each numpy operation on a 3-vector or a 3x3 matrix costs
about a microsecond of call overhead, the float arithmetic a fraction of that: an update takes
10–13 µs on the 2-core build machine, against 22–40 µs with numpy and pinocchio.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from seiko.filters import quaternion
from seiko.filters.bang_bang import FilterBangBangAcc, FilterBangBangAccRotation
from seiko.filters.clamp import (
    orientation_into_sphere,
    orientation_update_into_sphere,
    position_into_sphere,
    position_update_into_sphere,
)
from seiko.filters.lowpass import LowPass, LowPassRotation
from seiko.filters.quaternion import Quaternion, Vector3

# The zero vector and the identity rotation, read-only and shared: "no motion" on the 2 ms path
# (here and in ``seiko.retargeter``) allocates nothing.
ZERO = np.zeros(3)
ZERO.flags.writeable = False
IDENTITY = np.eye(3)
IDENTITY.flags.writeable = False
_FLOAT64 = np.dtype(np.float64)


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
    whatever way the operator faces). ``update_floats`` is ``update`` on floats (the rotation
    product on quaternions), for FilterPoseCommand.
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
        """Return the displacement ``(position, rotation)`` as new arrays."""
        self.update_floats(is_clutch, np.asarray(raw_p, dtype=float).tolist(), np.asarray(raw_R, dtype=float).tolist())
        return self.position, self.rotation

    def update_floats(
        self, is_clutch: bool, raw_p: Sequence[float], raw_rows: Sequence[Sequence[float]]
    ) -> tuple[Vector3, Quaternion]:
        """``update`` on floats, the raw rotation as rows (e.g. ``R.tolist()``); returns the
        displacement as ``(position, quaternion)``. While released the arguments become the
        offset (they are kept, not copied)."""
        if not is_clutch:
            self._release(raw_p, raw_rows)
            return self._position, self._rotation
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
        return self._position, self._rotation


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
        self._processing = PoseCommandProcessing(params.scaling_lin)
        self._lowpass_p = LowPass(params.cutoff_freq)
        self._lowpass_R = LowPassRotation(params.cutoff_freq)
        self._bang_bang_p = FilterBangBangAcc(params.max_vel_lin, params.max_acc_lin)
        self._bang_bang_R = FilterBangBangAccRotation(params.max_vel_ang, params.max_acc_ang)
        self.params = params
        self.reset(position, rotation)

    @property
    def params(self) -> PoseFilterParams:
        return self._params

    @params.setter
    def params(self, params: PoseFilterParams) -> None:
        self._params = params
        self._processing.scaling_lin = params.scaling_lin
        self._lowpass_p.cutoff_hz = params.cutoff_freq
        self._lowpass_R.cutoff_hz = params.cutoff_freq
        self._bang_bang_p.max_vel, self._bang_bang_p.max_acc = params.max_vel_lin, params.max_acc_lin
        self._bang_bang_R.max_vel, self._bang_bang_R.max_acc = params.max_vel_ang, params.max_acc_ang

    @property
    def anchor(self) -> tuple[np.ndarray, np.ndarray]:
        """The anchor pose (the target without the clutch displacement)."""
        return np.array(self._anchor_p), quaternion.to_matrix(self._anchor_q)

    @property
    def target(self) -> tuple[np.ndarray, np.ndarray]:
        """The unfiltered target pose (before lowpass and bang-bang)."""
        return np.array(self._target_p), quaternion.to_matrix(self._target_q)

    @property
    def value(self) -> tuple[np.ndarray, np.ndarray]:
        """The filtered output pose, as last returned by ``update``."""
        return self._bang_bang_p.value, self._bang_bang_R.value

    @property
    def velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """The output's world linear and angular velocity (bang-bang states)."""
        return self._bang_bang_p.velocity, self._bang_bang_R.velocity

    def reset(self, position: np.ndarray, rotation: np.ndarray) -> None:
        """Hold the given pose: anchor, target and all filter states := pose, at rest.

        The wrapper calls this every cycle while the contact is enabled, so that the filter
        starts from the effector pose when the contact is released. The tracker offset is
        re-taken from the next raw pose.
        """
        position = np.array(position, dtype=float)
        rotation = np.array(rotation, dtype=float)
        self._anchor_p = self._target_p = position.tolist()
        self._anchor_q = self._target_q = quaternion.from_matrix(rotation.tolist())
        self._processing_started = False
        self._processing.is_integrating = False
        self._lowpass_p.reset(position)
        self._lowpass_R.reset(rotation)
        self._bang_bang_p.reset(position)
        self._bang_bang_R.reset(rotation)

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
        is the current effector pose of the SEIKO model.
        """
        params = self._params
        center_p = _floats(center_p)
        center_rows = _floats(center_R)
        center_q = quaternion.from_matrix(center_rows)
        if params.use_raw_vr_pose:
            self._update_relative(
                dt, is_clutch, _floats(raw_p), _floats(raw_R), _floats(v_lin), _floats(v_ang),
                center_p, center_rows, center_q,
            )
        else:
            raw_q = quaternion.from_matrix(_floats(raw_R))
            self._anchor_p = position_into_sphere(center_p, params.clamp_radius_lin, _floats(raw_p))
            self._anchor_q = orientation_into_sphere(center_q, params.clamp_radius_ang, raw_q)
            self._target_p, self._target_q = self._anchor_p, self._anchor_q
            # A later switch to relative mode then starts from this target, clutch released.
            self._processing_started = False
            self._processing.is_integrating = False
        position = self._bang_bang_p.update_floats(self._lowpass_p.update_floats(self._target_p, dt), dt)
        rotation = self._bang_bang_R.update_quaternion(self._lowpass_R.update_quaternion(self._target_q, dt), dt)
        return np.array(position), quaternion.to_matrix(rotation)

    def _update_relative(
        self,
        dt: float,
        is_clutch: bool,
        raw_p: list[float],
        raw_rows: list[list[float]],
        v_lin: list[float],
        v_ang: list[float],
        center_p: list[float],
        center_rows: list[list[float]],
        center_q: Quaternion,
    ) -> None:
        params = self._params
        processing = self._processing
        if not self._processing_started:
            processing.reset(raw_p, raw_rows)
            self._processing_started = True
        if not is_clutch and processing.is_integrating:
            self._anchor_p = position_into_sphere(center_p, params.clamp_radius_lin, self._target_p)
            self._anchor_q = orientation_into_sphere(center_q, params.clamp_radius_ang, self._target_q)
        pos_c, rot_c = processing.update_floats(is_clutch, raw_p, raw_rows)
        (vx, vy, vz), (wx, wy, wz) = v_lin, v_ang
        delta_lin = (dt * vx, dt * vy, dt * vz)
        delta_ang = (dt * wx, dt * wy, dt * wz)
        if params.is_local_frame:
            delta_lin = _rotate(center_rows, delta_lin)
            delta_ang = _rotate(center_rows, delta_ang)
        self._anchor_p = position_update_into_sphere(center_p, params.clamp_radius_lin, self._anchor_p, delta_lin)
        self._anchor_q = orientation_update_into_sphere(center_q, params.clamp_radius_ang, self._anchor_q, delta_ang)
        if params.is_local_frame:
            pos_c = _rotate(center_rows, pos_c)
            self._target_q = quaternion.multiply(self._anchor_q, rot_c)
        else:
            self._target_q = quaternion.multiply(rot_c, self._anchor_q)
        (ax, ay, az), (px, py, pz) = self._anchor_p, pos_c
        self._target_p = (ax + px, ay + py, az + pz)


def _floats(x) -> list:
    """The components of an array-like as (nested) lists of floats, e.g. a matrix as its rows."""
    # tolist() alone on what is almost always a float64 array: asarray costs as much again.
    return x.tolist() if type(x) is np.ndarray and x.dtype is _FLOAT64 else np.asarray(x, dtype=float).tolist()


def _rotate(rows: Sequence[Sequence[float]], v: Sequence[float]) -> Vector3:
    """The matrix-vector product ``R v``, with ``R`` given by its rows."""
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = rows
    x, y, z = v
    return (r00 * x + r01 * y + r02 * z, r10 * x + r11 * y + r12 * z, r20 * x + r21 * y + r22 * z)
