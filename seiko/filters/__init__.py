"""Pure command filters: clamps, lowpass, bang-bang limits, pose and velocity command processing.

No threads, no IO; every filter is a small stateful object updated once per control cycle.
"""

from seiko.filters.bang_bang import FilterBangBangAcc, FilterBangBangAccRotation, TrajectoryBangBangAcc
from seiko.filters.clamp import (
    clamp_each,
    clamp_norm,
    clamp_orientation_into_sphere,
    clamp_orientation_update_into_sphere,
    clamp_position_into_sphere,
    clamp_position_update_into_sphere,
    deadband_norm,
)
from seiko.filters.differentiator import FilterDifferentiator
from seiko.filters.interpolation import FilterInterpolation
from seiko.filters.lowpass import LowPass, LowPassRotation, lowpass_alpha
from seiko.filters.pose_command import FilterPoseCommand, PoseCommandProcessing, PoseFilterParams, yaw_split
from seiko.filters.velocity_command import FilterVelCommand, VelCommandParams

__all__ = [
    "FilterBangBangAcc",
    "FilterBangBangAccRotation",
    "FilterDifferentiator",
    "FilterInterpolation",
    "FilterPoseCommand",
    "FilterVelCommand",
    "LowPass",
    "LowPassRotation",
    "PoseCommandProcessing",
    "PoseFilterParams",
    "TrajectoryBangBangAcc",
    "VelCommandParams",
    "clamp_each",
    "clamp_norm",
    "clamp_orientation_into_sphere",
    "clamp_orientation_update_into_sphere",
    "clamp_position_into_sphere",
    "clamp_position_update_into_sphere",
    "deadband_norm",
    "lowpass_alpha",
    "yaw_split",
]
