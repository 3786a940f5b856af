"""SEIKO's objective terms, one per module (seiko_algorithm.md §3.2), each with its equation.

A QP step minimizes their weighted sum (``seiko.qp_layout`` stacks them): ``Task`` for dense
least-squares rows, ``DiagonalTask`` for terms on one slice of the variables.
"""

from seiko.tasks.centre_of_mass import CentreOfMassTask
from seiko.tasks.effector_pose import EffectorPoseTask
from seiko.tasks.joint_torque import JointTorqueTask
from seiko.tasks.joint_velocity import JointVelocityTask
from seiko.tasks.momentum import MomentumTask
from seiko.tasks.point_orientation import PointOrientationTask
from seiko.tasks.posture import PostureTask
from seiko.tasks.task import DiagonalTask, Task
from seiko.tasks.wrench_regularization import WrenchTask

__all__ = [
    "CentreOfMassTask",
    "DiagonalTask",
    "EffectorPoseTask",
    "JointTorqueTask",
    "JointVelocityTask",
    "MomentumTask",
    "PointOrientationTask",
    "PostureTask",
    "Task",
    "WrenchTask",
]
