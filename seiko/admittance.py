"""Velocity admittance: a person pushing an effector moves its target (§10.1).

A measured external wrench ``[f; τ]`` (world axes, at the effector, applied on the robot) on a
*free* effector becomes a velocity command::

    v = clampNorm(k_f · DB(f, f_0), v_max)        ω = clampNorm(k_τ · DB(τ, τ_0), ω_max)

with ``DB(u, w) = unit(u)·(|u| − w)`` for ``|u| >= w``, else 0 (a continuous norm deadband, so
sensor noise and the effector's own weight error do not drift it). The velocity is added to the
operator's and integrated by the command filter, whose spheres around the current pose bound
how far the target can run ahead; SEIKO then moves the effector only as far as feasibility
allows — the robot *resists* a push toward an infeasible posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from seiko.filters import clamp_norm, deadband_norm


@dataclass(frozen=True)
class AdmittanceParams:
    gain_linear: float = 0.003  # (m/s)/N
    deadband_force: float = 10.0  # N
    max_linear_velocity: float = 0.1  # m/s
    gain_angular: float = 0.0  # (rad/s)/Nm
    deadband_torque: float = 3.0  # Nm
    max_angular_velocity: float = 0.1  # rad/s

    @staticmethod
    def for_contact(kind: str) -> AdmittanceParams:
        """The Talos values: hands (points) yield to forces; feet (planes) to forces and torques."""
        if kind == "plane":
            return AdmittanceParams(0.0005, 50.0, 0.01, 0.05, 3.0, 0.1)
        return AdmittanceParams()


def admittance_velocity(wrench: np.ndarray, params: AdmittanceParams) -> tuple[np.ndarray, np.ndarray]:
    """``(v, ω)`` (m/s, rad/s, world) that yield to ``wrench`` = ``[f; τ]`` (N, Nm, world)."""
    wrench = np.asarray(wrench, dtype=float)
    linear = clamp_norm(params.gain_linear * deadband_norm(wrench[:3], params.deadband_force), params.max_linear_velocity)
    angular = clamp_norm(
        params.gain_angular * deadband_norm(wrench[3:], params.deadband_torque), params.max_angular_velocity
    )
    return np.asarray(linear, dtype=float), np.asarray(angular, dtype=float)
