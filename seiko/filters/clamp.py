"""Norm clamps, sphere clamps and the norm deadband (seiko_algorithm.md §6.2, §6.6, §10.1).

Rotations are 3x3 matrices. The distance between two orientations ``R`` and ``C`` is the norm of
the WORLD-frame rotation vector ``log3(R Cᵀ)`` (the rotation that carries ``C`` onto ``R``,
expressed in the world frame), and an orientation update by a world rotation vector ``δ`` is
``exp3(δ) R``.

All functions are pure: they return new arrays and never modify their arguments.
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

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


def _sphere_update_length(offset: np.ndarray, radius: float, unit: np.ndarray, length: float) -> float | None:
    """Signed step along ``unit`` from ``center + offset``, or None when the line misses the sphere.

    Solves ``|offset + ℓ·unit| = radius`` and keeps the larger root ℓ, capped at ``length``.
    """
    b = float(unit.dot(offset))
    discriminant = b * b - (float(offset.dot(offset)) - radius * radius)
    if discriminant < 0.0:
        return None
    return min(length, -b + math.sqrt(discriminant))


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
    center = np.asarray(center, dtype=float)
    point = np.array(point, dtype=float)
    delta = np.asarray(delta, dtype=float)
    n = _norm(delta)
    if n < MIN_UPDATE_NORM:
        return point
    unit = delta / n
    length = _sphere_update_length(point - center, radius, unit, n)
    if length is None:
        return point
    return point + length * unit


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
    center = np.asarray(center, dtype=float)
    point = np.array(point, dtype=float)
    delta = np.asarray(delta, dtype=float)
    n = _norm(delta)
    if n < MIN_UPDATE_NORM:
        return point
    unit = delta / n
    length = _sphere_update_length(pin.log3(point @ center.T), radius, unit, n)
    if length is None:
        return point
    return pin.exp3(length * unit) @ point


def clamp_position_into_sphere(center: np.ndarray, radius: float, point: np.ndarray) -> np.ndarray:
    """Radial projection onto the ball: ``center + radius·unit(point − center)`` if outside."""
    center = np.asarray(center, dtype=float)
    point = np.array(point, dtype=float)
    offset = point - center
    n = _norm(offset)
    if n <= radius:
        return point
    return center + offset * (radius / n)


def clamp_orientation_into_sphere(center: np.ndarray, radius: float, point: np.ndarray) -> np.ndarray:
    """Geodesic projection onto the ball: ``exp3(radius·unit(w)) · center`` if ``|w| > radius``,
    with ``w = log3(point · centerᵀ)``."""
    center = np.asarray(center, dtype=float)
    point = np.array(point, dtype=float)
    w = pin.log3(point @ center.T)
    n = _norm(w)
    if n <= radius:
        return point
    return pin.exp3(w * (radius / n)) @ center
