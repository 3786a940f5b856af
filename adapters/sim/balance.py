"""Did the simulated robot keep its balance? Figures measured on the physics, not on SEIKO.

Each tick the monitor gets the simulated base pose and effector frames, the base pose the
reference asks for and which effectors the reference treats as contacts (any phase but
DISABLED: a contact being made, held or unloaded must not move). It keeps:

- the base height error ``|z_sim − z_ref|`` (m) and base tilt error (deg), worst over the run;
  the robot *fell* when the height error exceeds ``BalanceLimits.base_height``;
- per contact, its *slip*: the displacement of the simulated effector frame, tangent to the
  contact surface, from where it was when the contact began (m), worst over the run; a
  contact *slipped* when it exceeds ``BalanceLimits.slip``.

World frame, z up. The normal of a plane contact is its frame's z axis when the contact
began; that of a point contact its preset normal (else the frame's z axis).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BalanceLimits:
    base_height: float = 0.05  # m of base height error: beyond it, a fall
    slip: float = 0.01  # m of tangential contact displacement: beyond it, a slip


@dataclass
class _Anchor:
    position: np.ndarray
    normal: np.ndarray


@dataclass
class BalanceMonitor:
    """Worst balance figures of one simulated run (see the module docstring)."""

    normals: dict[str, np.ndarray | None]  # effector → preset world normal (points) or None
    limits: BalanceLimits = field(default_factory=BalanceLimits)
    time: float = 0.0
    base_height_error: float = 0.0
    base_tilt_error: float = 0.0  # deg
    fall_time: float | None = None
    slip: dict[str, float] = field(default_factory=dict)
    slip_time: dict[str, float] = field(default_factory=dict)  # s: when each worst slip was measured
    _anchors: dict[str, _Anchor] = field(default_factory=dict)

    def update(
        self,
        time: float,
        base_pose: np.ndarray,
        reference_base_pose: np.ndarray,
        frames: dict[str, tuple[np.ndarray, np.ndarray]],
        contacts: set[str],
    ) -> None:
        """One tick: poses ``[x y z qx qy qz qw]``; ``frames``: effector → (position, rotation)."""
        self.time = time
        if base_pose.size:
            height = abs(float(base_pose[2] - reference_base_pose[2]))
            self.base_height_error = max(self.base_height_error, height)
            tilt = _tilt_between(base_pose[3:], reference_base_pose[3:])
            self.base_tilt_error = max(self.base_tilt_error, tilt)
            if self.fall_time is None and height > self.limits.base_height:
                self.fall_time = time
        for name in list(self._anchors):
            if name not in contacts:
                del self._anchors[name]
        for name in contacts:
            position, rotation = frames[name]
            anchor = self._anchors.get(name)
            if anchor is None:
                normal = self.normals.get(name)
                normal = rotation[:, 2] if normal is None else np.asarray(normal, dtype=float)
                self._anchors[name] = _Anchor(position.copy(), normal / np.linalg.norm(normal))
                self.slip.setdefault(name, 0.0)
                continue
            moved = position - anchor.position
            tangential = moved - anchor.normal * float(moved @ anchor.normal)
            slip = float(np.linalg.norm(tangential))
            if slip > self.slip[name]:
                self.slip[name], self.slip_time[name] = slip, time

    @property
    def fell(self) -> bool:
        return self.fall_time is not None

    @property
    def slipped(self) -> bool:
        return any(value > self.limits.slip for value in self.slip.values())

    def summary(self) -> dict:
        """JSON-ready figures (m, deg, s)."""
        return {
            "sim_time": self.time,
            "fell": self.fell,
            "fall_time": self.fall_time,
            "slipped": self.slipped,
            "base_height_error_max": self.base_height_error,
            "base_tilt_error_max_deg": self.base_tilt_error,
            "slip_max": dict(self.slip),
            "slip_max_time": dict(self.slip_time),
            "limits": {"base_height": self.limits.base_height, "slip": self.limits.slip},
        }


def _tilt_between(a_xyzw: np.ndarray, b_xyzw: np.ndarray) -> float:
    """Angle (deg) between the z axes of two orientations (quaternions xyzw)."""
    (ax, ay, az), (bx, by, bz) = _z_axis(a_xyzw), _z_axis(b_xyzw)
    return math.degrees(math.acos(min(1.0, max(-1.0, ax * bx + ay * by + az * bz))))


def _z_axis(q: np.ndarray) -> tuple[float, float, float]:
    # In floats: numpy's per-call cost is most of this at every tick of a 500 Hz loop.
    x, y, z, w = q.tolist()
    n2 = x * x + y * y + z * z + w * w
    return 2 * (x * z + w * y) / n2, 2 * (y * z - w * x) / n2, 1 - 2 * (x * x + y * y) / n2


def balance_rows(summary: dict) -> list[tuple[str, str]]:
    """Printable rows of a ``BalanceMonitor.summary()``: (name, value)."""
    fell = f"YES, at {summary['fall_time']:.1f} s" if summary["fell"] else "no"
    slips = ", ".join(f"{name} {value * 1e3:.1f} mm" for name, value in summary["slip_max"].items())
    return [
        ("physics: fell", f"{fell}  (base height error max {summary['base_height_error_max'] * 1e3:.1f} mm, "
                          f"tilt error max {summary['base_tilt_error_max_deg']:.1f} deg)"),
        ("physics: contact slip max", slips + ("  SLIPPED" if summary["slipped"] else "")),
    ]
