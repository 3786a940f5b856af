"""Kinematic closure of a rigid two-hand grasp (bimanual, §9): the right hand keeps its pose in
the left hand's frame::

    J_rel v = [ (p_des − R_Lᵀ(p_R − p_L)) ; log3(R_des (R_Lᵀ R_R)ᵀ) ] / dt

with the relative Jacobian in the left hand's frame (Jamisola–Roberts; checked against finite
differences of the relative pose)::

    J_rel,lin = R_Lᵀ (J_R,lin − J_L,lin + [p_R − p_L]× J_L,ang),   J_rel,ang = R_Lᵀ (J_R,ang − J_L,ang)
"""

from __future__ import annotations

import pinocchio as pin

from seiko.contact import EffectorState
from seiko.equilibrium import skew
from seiko.limits.limit import Equality
from seiko.linearization import Linearization, Variables


class GraspClosure(Equality):
    name = "grasp_closure"

    def __init__(self, left: EffectorState, right: EffectorState, closure: pin.SE3) -> None:
        """``closure``: the right hand's pose in the left hand's frame, recorded at the grasp."""
        self.left, self.right, self.closure = left, right, closure

    def rows(self, variables: Variables) -> int:
        return 6

    def matrix(self, lin: Linearization, out) -> None:
        J_l, J_r = lin.jacobians[self.left.name], lin.jacobians[self.right.name]
        (p_l, R_l), (p_r, _) = lin.pose(self.left), lin.pose(self.right)
        nv = lin.variables.nv
        out[:3, :nv] = R_l.T @ (J_r[:3] - J_l[:3] + skew(p_r - p_l) @ J_l[3:])
        out[3:, :nv] = R_l.T @ (J_r[3:] - J_l[3:])

    def rhs(self, lin: Linearization, out) -> None:
        (p_l, R_l), (p_r, R_r) = lin.pose(self.left), lin.pose(self.right)
        inv_dt = 1.0 / lin.dt
        out[:3] = (self.closure.translation - R_l.T @ (p_r - p_l)) * inv_dt
        out[3:] = pin.log3(self.closure.rotation @ (R_l.T @ R_r).T) * inv_dt
