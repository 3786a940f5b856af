"""Unit quaternions as float tuples: the rotation arithmetic of the 2 ms filter paths.

A quaternion is a tuple ``(x, y, z, w)`` (Eigen's coefficient order) of Python floats, composed
with the Hamilton product. On 3x3 numpy arrays every operation costs a microsecond or more of
call overhead; on floats a product is ~0.3 µs, so the filters keep their rotations this way
and convert only at their numpy interfaces (``from_matrix``, ``from_array``, ``to_matrix``).

Rotation vectors follow the convention of the filters: ``offset(a, b) = log(a ⊗ b⁻¹)`` is the
WORLD-frame rotation vector carrying ``b`` onto ``a`` (``log3(R_a R_bᵀ)``), and
``moved(q, δ) = exp(δ) ⊗ q`` is the update of ``q`` by the world rotation vector ``δ``
(``exp3(δ) R``). Each is one function, product included: a Python call costs as much as the
arithmetic of a product.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

Quaternion = tuple[float, float, float, float]
Vector3 = tuple[float, float, float]

IDENTITY: Quaternion = (0.0, 0.0, 0.0, 1.0)

# Eigen's slerp threshold, 1 − machine epsilon.
_SLERP_LINEAR = 1.0 - np.finfo(float).eps


def from_matrix(rows: Sequence[Sequence[float]]) -> Quaternion:
    """The quaternion of a rotation matrix given as rows of floats (e.g. ``R.tolist()``).

    Eigen's conversion (so ``pin.Quaternion(R)`` to the last bit): from the trace when it is
    positive, else from the largest diagonal element, which keeps the square root away from 0.
    """
    (m00, m01, m02), (m10, m11, m12), (m20, m21, m22) = rows
    trace = m00 + (m11 + m22)  # Eigen's order: bit-identical to pin.Quaternion(R)
    if trace > 0.0:
        t = math.sqrt(trace + 1.0)
        w = 0.5 * t
        t = 0.5 / t
        return ((m21 - m12) * t, (m02 - m20) * t, (m10 - m01) * t, w)
    # Else from the largest diagonal element, chosen by Eigen's comparisons.
    if m22 > (m11 if m11 > m00 else m00):
        t = math.sqrt(m22 - m00 - m11 + 1.0)
        z = 0.5 * t
        t = 0.5 / t
        return ((m02 + m20) * t, (m12 + m21) * t, z, (m10 - m01) * t)
    if m11 > m00:
        t = math.sqrt(m11 - m22 - m00 + 1.0)
        y = 0.5 * t
        t = 0.5 / t
        return ((m01 + m10) * t, y, (m21 + m12) * t, (m02 - m20) * t)
    t = math.sqrt(m00 - m11 - m22 + 1.0)
    x = 0.5 * t
    t = 0.5 / t
    return (x, (m10 + m01) * t, (m20 + m02) * t, (m21 - m12) * t)


def from_array(rotation: np.ndarray) -> Quaternion:
    """``from_matrix`` of a 3x3 array-like."""
    return from_matrix(np.asarray(rotation, dtype=float).tolist())


def normalized(q: Sequence[float]) -> Quaternion:
    """``q / |q|`` for a quaternion ``(x, y, z, w)`` of any norm but zero (e.g. a received one)."""
    x, y, z, w = q
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / norm, y / norm, z / norm, w / norm)


def to_matrix(q: Quaternion) -> np.ndarray:
    """The rotation matrix of a unit quaternion, as a new (3, 3) array (Eigen's formula)."""
    x, y, z, w = q
    tx, ty, tz = 2.0 * x, 2.0 * y, 2.0 * z
    twx, twy, twz = tx * w, ty * w, tz * w
    txx, txy, txz = tx * x, ty * x, tz * x
    tyy, tyz, tzz = ty * y, tz * y, tz * z
    matrix = np.array(
        [
            1.0 - (tyy + tzz), txy - twz, txz + twy,
            txy + twz, 1.0 - (txx + tzz), tyz - twx,
            txz - twy, tyz + twx, 1.0 - (txx + tyy),
        ]
    )
    # Setting the shape in place is cheaper than reshape() or building from nested lists.
    matrix.shape = (3, 3)
    return matrix


def multiply(a: Quaternion, b: Quaternion) -> Quaternion:
    """The Hamilton product ``a ⊗ b`` (the rotation ``R_a R_b``)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return (
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by + ay * bw + az * bx - ax * bz,
        aw * bz + az * bw + ax * by - ay * bx,
        aw * bw - ax * bx - ay * by - az * bz,
    )


def offset(a: Quaternion, b: Quaternion) -> Vector3:
    """The world rotation vector carrying ``b`` onto ``a``: ``log(a ⊗ b⁻¹)`` (``log3(R_a R_bᵀ)``).

    With ``a ⊗ b⁻¹ = (v, w)``, the result is ``θ·v/|v|`` with ``θ = 2 atan2(|v|, |w|) ∈ [0, π]``
    (the sign of ``w`` picks the shortest rotation, so either sign of ``a`` or ``b`` gives the
    same result); atan2 keeps ``θ`` accurate near 0 and π alike.
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    # a ⊗ (−bx, −by, −bz, bw)
    x = ax * bw - aw * bx - ay * bz + az * by
    y = ay * bw - aw * by - az * bx + ax * bz
    z = az * bw - aw * bz - ax * by + ay * bx
    w = aw * bw + ax * bx + ay * by + az * bz
    n = math.sqrt(x * x + y * y + z * z)
    if n == 0.0:
        return (0.0, 0.0, 0.0)
    scale = 2.0 * math.atan2(n, w if w >= 0.0 else -w) / n
    if w < 0.0:
        scale = -scale
    return (scale * x, scale * y, scale * z)


def moved(q: Quaternion, delta: Sequence[float]) -> Quaternion:
    """``q`` updated by the world rotation vector ``δ``: ``exp(δ) ⊗ q`` (``exp3(δ) R``), renormalized
    (``q`` itself when ``δ = 0``).

    ``exp(δ) = (sin(θ/2)·δ/θ, cos(θ/2))`` with ``θ = |δ|``; normalizing keeps rounding from
    accumulating in the integrators that apply it every cycle.
    """
    dx, dy, dz = delta
    theta = math.sqrt(dx * dx + dy * dy + dz * dz)
    if theta == 0.0:
        return q
    half = 0.5 * theta
    s = math.sin(half) / theta
    ex, ey, ez, ew = s * dx, s * dy, s * dz, math.cos(half)
    qx, qy, qz, qw = q
    x = ew * qx + ex * qw + ey * qz - ez * qy
    y = ew * qy + ey * qw + ez * qx - ex * qz
    z = ew * qz + ez * qw + ex * qy - ey * qx
    w = ew * qw - ex * qx - ey * qy - ez * qz
    n = math.sqrt(x * x + y * y + z * z + w * w)
    return (x / n, y / n, z / n, w / n)


def slerp(a: Quaternion, b: Quaternion, t: float) -> Quaternion:
    """Spherical interpolation from ``a`` (t = 0) to ``b`` (t = 1) along the shortest geodesic, normalized.

    ``slerp = (sin((1 − t)θ) a ± sin(tθ) b) / sin θ`` with ``cos θ = |a·b|`` and the sign of
    ``a·b`` (so ``b`` and ``−b`` give the same rotation), linear when ``|a·b| ≥ 1 − ε``. This is
    Eigen's ``Quaternion::slerp`` followed by ``normalize()``, operation for operation; the
    normalization keeps rounding from accumulating in a filter that interpolates every cycle.
    """
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    # Eigen sums a 4-vector in two SIMD lanes, (x + z) + (y + w): the same order here.
    d = (ax * bx + az * bz) + (ay * by + aw * bw)
    abs_d = abs(d)
    if abs_d >= _SLERP_LINEAR:
        scale_a = 1.0 - t
        scale_b = t
    else:
        theta = math.acos(abs_d)
        sin_theta = math.sin(theta)
        scale_a = math.sin((1.0 - t) * theta) / sin_theta
        scale_b = math.sin(t * theta) / sin_theta
    if d < 0.0:
        scale_b = -scale_b
    x = scale_a * ax + scale_b * bx
    y = scale_a * ay + scale_b * by
    z = scale_a * az + scale_b * bz
    w = scale_a * aw + scale_b * bw
    n = math.sqrt((x * x + z * z) + (y * y + w * w))
    return (x / n, y / n, z / n, w / n)
