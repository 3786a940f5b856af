"""Norm clamps, sphere clamps and the norm deadband (seiko_algorithm.md §6.2, §6.6, §10.1).

Rotations are 3x3 matrices (and the points of the sphere clamps 3-vectors). The distance
between two orientations ``R`` and ``C`` is the norm of the WORLD-frame rotation vector
``log3(R Cᵀ)`` (the rotation that carries ``C`` onto ``R``, expressed in the world frame), and
an orientation update by a world rotation vector ``δ`` is ``exp3(δ) R``.

All functions on arrays are pure: they return new arrays and never modify their arguments.
The sphere clamps also come in a float form with the same rules, for the 2 ms path of
``FilterPoseCommand`` (``*_into_sphere``: 3-vectors as float sequences, orientations as
quaternion tuples, with ``quaternion.offset`` and ``quaternion.moved`` as the offset and the
update above); the array forms convert and call them. A float form returns ``point`` itself
when it does not move, so that the array form returns an exact copy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from seiko.filters import quaternion
from seiko.filters.quaternion import Quaternion

# Below this update norm the update direction is numerically meaningless: leave the point alone.
MIN_UPDATE_NORM = 1e-6


def _norm(v: np.ndarray) -> float:
    # math.sqrt of a dot product is ~3x cheaper than np.linalg.norm on 3-vectors.
    return math.sqrt(float(v.dot(v)))


def clamp_norm(e: np.ndarray, max_norm: float) -> np.ndarray:
    """Scale ``e`` down to ``max_norm`` if it is longer: ``e · min(1, m / |e|)``."""
    e = np.array(e, dtype=float)
    n = _norm(e)
    return e * (max_norm / n) if n > max_norm else e


def clamp_each(e: np.ndarray, max_abs: float) -> np.ndarray:
    """Clip every component of ``e`` into ``[-max_abs, max_abs]`` (direction not preserved)."""
    return np.clip(np.asarray(e, dtype=float), -max_abs, max_abs)


def deadband_norm(v: np.ndarray, width: float) -> np.ndarray:
    """Continuous norm deadband: ``unit(v) · (|v| − w)`` if ``|v| > w``, else 0.

    The output is continuous in ``v`` (no jump at ``|v| = w``). A negative width counts as 0.
    Used by the admittance (§10.1) to ignore force-sensor noise below ``w``.
    """
    v = np.array(v, dtype=float)
    width = max(width, 0.0)
    n = _norm(v)
    if n <= width or n == 0.0:
        return np.zeros_like(v)
    return v * ((n - width) / n)


def _floats(v) -> list[float]:
    return np.asarray(v, dtype=float).tolist()


def clamp_position_update_into_sphere(
    center: np.ndarray, radius: float, point: np.ndarray, delta: np.ndarray
) -> np.ndarray:
    """Move ``point`` by ``delta`` without leaving the sphere ``|x − center| ≤ radius``.

    With ``u = unit(δ)`` and ℓ the larger root of ``|point + ℓu − center| = radius``, the result
    is ``point + min(|δ|, ℓ)·u`` (exactly the C++ ``ClampPositionUpdateIntoSphere``):

    - inside: the point moves by ``δ`` but stops on the sphere;
    - outside, moving towards the sphere: the move is allowed (it may cross into the sphere);
    - outside, moving away along a line that meets the sphere: both roots are negative, so the
      point is pulled BACK along the line onto the nearest point of the sphere on that line;
    - the line misses the sphere, or ``|δ| < 1e-6``: the point is returned unchanged.
    """
    point = np.array(point, dtype=float)
    start = point.tolist()
    result = position_update_into_sphere(_floats(center), radius, start, _floats(delta))
    return point if result is start else np.array(result)


def clamp_orientation_update_into_sphere(
    center: np.ndarray, radius: float, point: np.ndarray, delta: np.ndarray
) -> np.ndarray:
    """Rotate ``point`` by the world rotation vector ``delta`` while staying near ``center``.

    Same rule as ``clamp_position_update_into_sphere``, applied to the world-frame offset
    ``w = log3(point · centerᵀ)``: ``result = exp3(min(|δ|, ℓ)·unit(δ)) · point`` with ℓ the
    larger root of ``|w + ℓ·unit(δ)| = radius``. Rotation vectors do not add exactly, but
    SO(3) is positively curved, so ``|log3(exp3(a) exp3(w))| ≤ |a + w|`` (Rauch comparison;
    equality when ``a ∥ w``): an update from inside still ends inside the sphere.
    """
    point = np.array(point, dtype=float)
    start = quaternion.from_matrix(point.tolist())
    center_q = quaternion.from_array(center)
    result = orientation_update_into_sphere(center_q, radius, start, _floats(delta))
    return point if result is start else quaternion.to_matrix(result)


def clamp_position_into_sphere(center: np.ndarray, radius: float, point: np.ndarray) -> np.ndarray:
    """Radial projection onto the ball: ``center + radius·unit(point − center)`` if outside."""
    point = np.array(point, dtype=float)
    start = point.tolist()
    result = position_into_sphere(_floats(center), radius, start)
    return point if result is start else np.array(result)


def clamp_orientation_into_sphere(center: np.ndarray, radius: float, point: np.ndarray) -> np.ndarray:
    """Geodesic projection onto the ball: ``exp3(radius·unit(w)) · center`` if ``|w| > radius``,
    with ``w = log3(point · centerᵀ)``."""
    point = np.array(point, dtype=float)
    start = quaternion.from_matrix(point.tolist())
    result = orientation_into_sphere(quaternion.from_array(center), radius, start)
    return point if result is start else quaternion.to_matrix(result)


# --- float forms (FilterPoseCommand's 2 ms path) ---------------------------------------------


def _sphere_update_length(
    ox: float, oy: float, oz: float, radius: float, ux: float, uy: float, uz: float, length: float
) -> float | None:
    """Signed step along ``u`` from ``center + o``, or None when the line misses the sphere.

    Solves ``|o + ℓ·u| = radius`` and keeps the larger root ℓ, capped at ``length``.
    """
    b = ux * ox + uy * oy + uz * oz
    discriminant = b * b - ((ox * ox + oy * oy + oz * oz) - radius * radius)
    if discriminant < 0.0:
        return None
    root = -b + math.sqrt(discriminant)
    return root if root < length else length


def position_update_into_sphere(
    center: Sequence[float], radius: float, point: Sequence[float], delta: Sequence[float]
) -> Sequence[float]:
    """``clamp_position_update_into_sphere`` on float 3-vectors; ``point`` itself if unchanged."""
    dx, dy, dz = delta
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n < MIN_UPDATE_NORM:
        return point
    ux, uy, uz = dx / n, dy / n, dz / n
    px, py, pz = point
    cx, cy, cz = center
    length = _sphere_update_length(px - cx, py - cy, pz - cz, radius, ux, uy, uz, n)
    if length is None:
        return point
    return (px + length * ux, py + length * uy, pz + length * uz)


def orientation_update_into_sphere(
    center: Quaternion, radius: float, point: Quaternion, delta: Sequence[float]
) -> Quaternion:
    """``clamp_orientation_update_into_sphere`` on quaternions; ``point`` itself if unchanged."""
    dx, dy, dz = delta
    n = math.sqrt(dx * dx + dy * dy + dz * dz)
    if n < MIN_UPDATE_NORM:
        return point
    ux, uy, uz = dx / n, dy / n, dz / n
    wx, wy, wz = quaternion.offset(point, center)
    length = _sphere_update_length(wx, wy, wz, radius, ux, uy, uz, n)
    if length is None:
        return point
    return quaternion.moved(point, (length * ux, length * uy, length * uz))


def position_into_sphere(center: Sequence[float], radius: float, point: Sequence[float]) -> Sequence[float]:
    """``clamp_position_into_sphere`` on float 3-vectors; ``point`` itself if inside."""
    px, py, pz = point
    cx, cy, cz = center
    ox, oy, oz = px - cx, py - cy, pz - cz
    n = math.sqrt(ox * ox + oy * oy + oz * oz)
    if n <= radius:
        return point
    scale = radius / n
    return (cx + ox * scale, cy + oy * scale, cz + oz * scale)


def orientation_into_sphere(center: Quaternion, radius: float, point: Quaternion) -> Quaternion:
    """``clamp_orientation_into_sphere`` on quaternions; ``point`` itself if inside."""
    wx, wy, wz = quaternion.offset(point, center)
    n = math.sqrt(wx * wx + wy * wy + wz * wz)
    if n <= radius:
        return point
    scale = radius / n
    return quaternion.moved(center, (wx * scale, wy * scale, wz * scale))
