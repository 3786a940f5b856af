"""SEIKO's constraints, one per module (seiko_algorithm.md §3.3–§3.4, §4), each with its equation.

``Equality`` rows, two-sided ``Inequality`` rows and ``Bound`` s on slices of the variables;
``seiko.qp_layout`` stacks them.
"""

from seiko.limits.base_equilibrium import BaseEquilibrium
from seiko.limits.contact_hold import ContactHold
from seiko.limits.contact_stability import ContactStability
from seiko.limits.grasp_closure import GraspClosure
from seiko.limits.joint_position import JointPositionBarrier
from seiko.limits.joint_torque import JointTorqueLimit
from seiko.limits.joint_velocity import JointVelocityLimit
from seiko.limits.limit import Bound, Equality, Inequality
from seiko.limits.object_equilibrium import ObjectEquilibrium, wrench_to_object
from seiko.limits.support_polygon import SupportPolygonLimit
from seiko.limits.wrench_rate import WrenchRateLimit

__all__ = [
    "BaseEquilibrium",
    "Bound",
    "ContactHold",
    "ContactStability",
    "Equality",
    "GraspClosure",
    "Inequality",
    "JointPositionBarrier",
    "JointTorqueLimit",
    "JointVelocityLimit",
    "ObjectEquilibrium",
    "SupportPolygonLimit",
    "WrenchRateLimit",
    "wrench_to_object",
]
