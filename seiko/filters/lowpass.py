"""First-order lowpass filters for vectors and rotations (seiko_algorithm.md §6.3).

Both use the Tustin (bilinear) smoothing coefficient, recomputed from each call's ``dt``::

    α = (1 − ω dt/2) / (1 + ω dt/2),   ω = 2π f_c,   α clamped to [0, 1]

so that α = 1 keeps the state and α = 0 copies the input.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin


def lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Smoothing coefficient α of the Tustin first-order lowpass, clamped to [0, 1]."""
    half_omega_dt = math.pi * cutoff_hz * dt
    return min(max((1.0 - half_omega_dt) / (1.0 + half_omega_dt), 0.0), 1.0)


def _read_only(value):
    # The state is replaced, never modified, on update; read-only so callers cannot corrupt it.
    if isinstance(value, np.ndarray):
        value.flags.writeable = False
    return value


def _copy(value):
    return _read_only(np.array(value, dtype=float)) if np.ndim(value) else float(value)


class LowPass:
    """``y ← α y + (1 − α) u`` on a float or a numpy array (returned read-only).

    Until the first ``update`` (or a ``reset(value)``) the filter is uninitialized and the first
    input is taken as the state, so that no step from an arbitrary initial value is filtered.
    """

    def __init__(self, cutoff_hz: float, value=None) -> None:
        if not cutoff_hz > 0.0:
            raise ValueError(f"cutoff frequency must be positive, got {cutoff_hz}")
        self.cutoff_hz = float(cutoff_hz)
        self._value = None
        self.reset(value)

    @property
    def value(self):
        """The filtered value, or None before the first input."""
        return self._value

    def reset(self, value=None) -> None:
        """Set the state to ``value``; with None, the next input becomes the state."""
        self._value = None if value is None else _copy(value)

    def update(self, u, dt: float):
        """Filter one sample taken ``dt`` seconds after the previous one; return the new state."""
        if self._value is None:
            self._value = _copy(u)
        else:
            # Same as α y + (1 − α) u, but a state equal to its input stays bit-exact.
            gain = 1.0 - lowpass_alpha(self.cutoff_hz, dt)
            self._value = _read_only(self._value + gain * (u - self._value))
        return self._value


class LowPassRotation:
    """Rotation lowpass: ``q ← slerp(q, q_u, 1 − α)`` on unit quaternions.

    Slerp follows the shortest geodesic (it is invariant to the sign of either quaternion), so
    the state moves by a fraction ``1 − α`` of the angle ``|log3(R_u Rᵀ)|`` towards the input.
    Inputs and outputs are 3x3 rotation matrices.
    """

    def __init__(self, cutoff_hz: float, rotation: np.ndarray | None = None) -> None:
        if not cutoff_hz > 0.0:
            raise ValueError(f"cutoff frequency must be positive, got {cutoff_hz}")
        self.cutoff_hz = float(cutoff_hz)
        self._quat: pin.Quaternion | None = None
        self.reset(rotation)

    @property
    def quaternion(self) -> pin.Quaternion | None:
        """The state as a unit quaternion (a copy), or None before the first input."""
        return None if self._quat is None else pin.Quaternion(self._quat)

    @property
    def value(self) -> np.ndarray | None:
        """The state as a rotation matrix, or None before the first input."""
        return None if self._quat is None else self._quat.matrix()

    def reset(self, rotation: np.ndarray | None = None) -> None:
        """Set the state to ``rotation``; with None, the next input becomes the state."""
        self._quat = None if rotation is None else pin.Quaternion(np.asarray(rotation, dtype=float))

    def update(self, rotation: np.ndarray, dt: float) -> np.ndarray:
        """Filter one rotation matrix; return the new state as a rotation matrix."""
        target = pin.Quaternion(np.asarray(rotation, dtype=float))
        if self._quat is None:
            self._quat = target
        else:
            self._quat = self._quat.slerp(1.0 - lowpass_alpha(self.cutoff_hz, dt), target)
            # Rounding in slerp would otherwise accumulate over millions of 2 ms cycles.
            self._quat.normalize()
        return self._quat.matrix()
