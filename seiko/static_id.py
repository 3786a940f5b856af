"""Static inverse dynamics: the contact wrenches that hold the current posture (§2.3).

At fixed ``q``, the static residual is affine in the stacked contact wrenches λ::

    r(q, λ) = G(q) − J_bᵀ w_ext − B λ,   B = [ J^L_cᵀ (planes) | J^W_c,linᵀ C_c (points) ]

Variables λ; cost ``Σ w_τ,i τ_i(λ)² + Σ_c ‖λ_c − λ_target,c‖²_{W_c}`` with τ(λ) = G_j − B_j λ;
equality: the base rows ``G_b − B_b λ = 0``; inequalities: ``|τ(λ)| <= τ_max`` and every
contact's stability cone on λ itself. Run once at reset to start SEIKO in equilibrium.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from seiko.equilibrium import ExternalForces
from seiko.qp_problem import QPProblem, QPSolution
from seiko.seiko_qp import SeikoQP

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def solve_static_id(seiko: SeikoQP) -> QPSolution:
    """Solve the static ID at ``seiko.q``; on success, set the state wrenches and torques.

    On failure the state is left untouched and the solver's answer is returned for reporting.
    """
    model, data, q = seiko.model, seiko.data, seiko.q
    nb = seiko.nb
    seiko.update_kinematics()
    # G(q) − J_bᵀ w_ext: gravity, less what the known external base wrench carries.
    fext = ExternalForces(model)
    if seiko.nb and np.any(seiko.base_wrench):
        fext.add_world_at_joint(1, data.oMi[1].rotation, seiko.base_wrench)
    gravity = pin.computeStaticTorque(model, data, q, fext.fext).copy()
    contacts = seiko.contacts
    n = sum(c.size for c in contacts)
    B = np.empty((seiko.nv, n))
    column = 0
    for contact in contacts:
        J = pin.getFrameJacobian(model, data, contact.frame_id, LWA)
        if contact.is_plane:
            R = data.oMf[contact.frame_id].rotation
            B[:, column : column + 3] = J[:3].T @ R
            B[:, column + 3 : column + 6] = J[3:].T @ R
        else:
            B[:, column : column + 3] = J[:3].T @ contact.contact_rotation
        column += contact.size
    B_joint = B[nb:]
    g_joint = gravity[nb:]
    # ½ Σ w_τ (g_j − B_j λ)² + ½ Σ W (λ − λ_t)²
    Bw = B_joint.T * seiko.w_torque
    P = Bw @ B_joint
    c = -(Bw @ g_joint)
    column = 0
    for contact in contacts:
        s = slice(column, column + contact.size)
        P[s, s] += np.diag(contact.wrench_weight)
        c[s] -= contact.wrench_weight * contact.wrench_target
        column += contact.size
    rows = seiko.nj + sum(c.stability_matrix.shape[0] for c in contacts)
    G = np.zeros((rows, n))
    lower = np.empty(rows)
    upper = np.empty(rows)
    G[: seiko.nj] = -B_joint
    lower[: seiko.nj] = -seiko.tau_max - g_joint
    upper[: seiko.nj] = seiko.tau_max - g_joint
    row, column = seiko.nj, 0
    for contact in contacts:
        M = contact.stability_matrix
        G[row : row + M.shape[0], column : column + contact.size] = M
        lower[row : row + M.shape[0]], upper[row : row + M.shape[0]] = contact.stability_bounds()
        row += M.shape[0]
        column += contact.size
    problem = QPProblem(
        P, c, B[:nb], gravity[:nb], G, lower, upper, np.full(n, -np.inf), np.full(n, np.inf)
    )
    seiko.solver.reset()
    solution = seiko.solver.solve(problem)
    seiko.solver.reset()
    if solution.ok:
        column = 0
        for contact in contacts:
            contact.wrench = solution.x[column : column + contact.size].copy()
            column += contact.size
        seiko.tau = g_joint - B_joint @ solution.x
    return solution
