"""The world-frame pose errors that the QP's pose rows ask to close in one step::

    position_error_into(p_t, p, c, s, out):   out = s · clampNorm(p_t − p, c)
    rotation_error_into(R_t, R, c, s, out):   out = s · clampNorm(log3(R_t Rᵀ), c)

``clampNorm(e, c) = e · min(1, c / |e|)`` (``c = inf``: no clamp); ``log3(R_t Rᵀ)`` is the
world-frame rotation vector that carries ``R`` onto ``R_t``. Positions are 3-vectors and
rotations 3 × 3 float64 arrays of any strides; ``out`` is any writable float64 3-vector (a
block's rows, usually). Wrong shapes or dtypes raise ``ValueError``.

Compiled (``seiko/_pose_error.cpp``, with Pinocchio's ``log3``): the effector pose task, the
point-orientation task, the contact hold and the grasp closure call these a few times per 2 ms
step on 3-vectors, where numpy's per-call overhead was most of the cost (a pose task's target:
~12 µs in numpy, ~1 µs here).
"""

from seiko._pose_error import position_error_into, rotation_error_into

__all__ = ["position_error_into", "rotation_error_into"]
