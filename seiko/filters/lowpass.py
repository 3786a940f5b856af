"""First-order lowpass filters for vectors and rotations (seiko_algorithm.md §6.3).

Both use the Tustin (bilinear) smoothing coefficient, recomputed from each call's ``dt``::

    α = (1 − ω dt/2) / (1 + ω dt/2),   ω = 2π f_c,   α clamped to [0, 1]

so that α = 1 keeps the state and α = 0 copies the input.

The states are plain floats (a tuple of components, a quaternion tuple): on the few components
of a command, float arithmetic is several times cheaper than numpy's per-call overhead. Besides
the numpy interface (``update``), each filter has a float one (``update_floats``,
``update_quaternion``) for callers that keep their values as floats, like FilterPoseCommand.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin

from seiko.filters import quaternion
from seiko.filters.quaternion import Quaternion


def lowpass_alpha(cutoff_hz: float, dt: float) -> float:
    """Smoothing coefficient α of the Tustin first-order lowpass, clamped to [0, 1]."""
    half_omega_dt = math.pi * cutoff_hz * dt
    return min(max((1.0 - half_omega_dt) / (1.0 + half_omega_dt), 0.0), 1.0)


class _Cutoff:
    """The ``cutoff_hz`` attribute (validated, it may change at run time) and the gain ``1 − α``."""

    def __init__(self, cutoff_hz: float) -> None:
        self.cutoff_hz = cutoff_hz

    @property
    def cutoff_hz(self) -> float:
        return self._cutoff_hz

    @cutoff_hz.setter
    def cutoff_hz(self, value: float) -> None:
        if not value > 0.0:
            raise ValueError(f"cutoff frequency must be positive, got {value}")
        self._cutoff_hz = float(value)
        self._gain_dt = None  # the cached gain was for the old cutoff

    def _gain(self, dt: float) -> float:
        """Compute and cache ``1 − α`` for ``dt`` (callers reuse ``_gain_value`` while dt repeats:
        the period is the same from one cycle to the next)."""
        self._gain_value = 1.0 - lowpass_alpha(self._cutoff_hz, dt)
        self._gain_dt = dt
        return self._gain_value


class LowPass(_Cutoff):
    """``y ← α y + (1 − α) u`` on a float or a numpy array (a new array is returned each time).

    Until the first ``update`` (or a ``reset(value)``) the filter is uninitialized and the first
    input is taken as the state, so that no step from an arbitrary initial value is filtered.
    Later inputs have the shape of the state.
    """

    def __init__(self, cutoff_hz: float, value=None) -> None:
        super().__init__(cutoff_hz)
        self._values: tuple[float, ...] | None = None
        self._shape: tuple[int, ...] = ()
        self.reset(value)

    def _out(self, values: tuple[float, ...]):
        if not self._shape:
            return values[0]
        out = np.array(values)
        out.shape = self._shape
        return out

    @property
    def value(self):
        """The filtered value, or None before the first input."""
        return None if self._values is None else self._out(self._values)

    def reset(self, value=None) -> None:
        """Set the state to ``value``; with None, the next input becomes the state."""
        if value is None:
            self._values = None
            return
        value = np.asarray(value, dtype=float)
        self._shape = value.shape
        self._values = tuple(value.ravel().tolist())

    def update(self, u, dt: float):
        """Filter one sample taken ``dt`` seconds after the previous one; return the new state."""
        if self._values is None:
            self.reset(u)
            return self.value
        components = np.asarray(u, dtype=float).ravel().tolist() if self._shape else (float(u),)
        return self._out(self.update_floats(components, dt))

    def update_floats(self, u: Sequence[float], dt: float) -> tuple[float, ...]:
        """``update`` on the components of ``u`` as floats (flattened); returns the new state."""
        if self._values is None:
            self._values = tuple(u)
            self._shape = (len(self._values),)
            return self._values
        values = self._values
        gain = self._gain_value if dt == self._gain_dt else self._gain(dt)
        # Same as α y + (1 − α) u, but a state equal to its input stays bit-exact.
        if len(values) == 3:
            # Unrolled for the positions of pose commands: a comprehension costs 5x the arithmetic.
            # (Unpacking raises the ValueError for a number of inputs other than 3.)
            (y0, y1, y2), (u0, u1, u2) = values, u
            self._values = (y0 + gain * (u0 - y0), y1 + gain * (u1 - y1), y2 + gain * (u2 - y2))
            return self._values
        if len(u) != len(values):
            raise ValueError(f"{len(u)} inputs for a state of {len(values)} components")
        self._values = tuple([y + gain * (x - y) for y, x in zip(values, u)])
        return self._values


class LowPassRotation(_Cutoff):
    """Rotation lowpass: ``q ← slerp(q, q_u, 1 − α)`` on unit quaternions, renormalized.

    Slerp follows the shortest geodesic (it is invariant to the sign of either quaternion), so
    the state moves by a fraction ``1 − α`` of the angle ``|log3(R_u Rᵀ)|`` towards the input.
    Inputs and outputs of ``update`` are 3x3 rotation matrices.
    """

    def __init__(self, cutoff_hz: float, rotation: np.ndarray | None = None) -> None:
        super().__init__(cutoff_hz)
        self._quat: Quaternion | None = None
        self.reset(rotation)

    @property
    def quaternion(self) -> pin.Quaternion | None:
        """The state as a unit quaternion (a copy), or None before the first input."""
        if self._quat is None:
            return None
        x, y, z, w = self._quat
        return pin.Quaternion(w, x, y, z)

    @property
    def value(self) -> np.ndarray | None:
        """The state as a rotation matrix, or None before the first input."""
        return None if self._quat is None else quaternion.to_matrix(self._quat)

    def reset(self, rotation: np.ndarray | None = None) -> None:
        """Set the state to ``rotation``; with None, the next input becomes the state."""
        self._quat = None if rotation is None else quaternion.from_array(rotation)

    def update(self, rotation: np.ndarray, dt: float) -> np.ndarray:
        """Filter one rotation matrix; return the new state as a rotation matrix."""
        target = quaternion.from_array(rotation)
        return quaternion.to_matrix(self.update_quaternion(target, dt))

    def update_quaternion(self, target: Quaternion, dt: float) -> Quaternion:
        """``update`` on a quaternion tuple (``seiko.filters.quaternion``); returns the new state."""
        if self._quat is None:
            self._quat = target
        else:
            gain = self._gain_value if dt == self._gain_dt else self._gain(dt)
            self._quat = quaternion.slerp(self._quat, target, gain)
        return self._quat
