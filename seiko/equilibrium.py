"""Static equilibrium ``G(q) = S τ + Σ Jᵀ λ`` and its analytical derivative (§2).

The static residual over all nv rows is::

    r(q, λ) = G(q) − Σ_plane J^L_c(q)ᵀ λ_c − Σ_point J^W_c,lin(q)ᵀ C_c λ_c − J^W_b(q)ᵀ w_ext

with plane wrenches local to the contact frame, point forces in their world-fixed contact
frame ``C_c``, and ``w_ext = [f; τ]`` a known external wrench on the base (a payload, a tether),
world axes, torque about the base frame origin (§0.3). Its 6 base rows vanish at equilibrium;
its joint rows are the joint torques.

``computeStaticTorqueDerivatives`` differentiates it with every wrench held fixed in its
*local* frame. That is right for planes; point forces are fixed in the *world*, which adds
``J^L_linᵀ [f_L]× J^L_ang`` to ``∂(J^W_linᵀ f_W)/∂q``. Since ``r`` contains ``−Jᵀ f``, that term
is *subtracted* (checked by finite differences: the other sign is off by ~165 on Talos). A
world-fixed torque adds ``J^L_angᵀ [τ_L]× J^L_ang`` the same way.
Derivatives are taken in the tangent space: ``∂/∂q`` means w.r.t. ``δ`` in ``q ⊕ δ``.

Each step computes the derivative in the compiled kernel of ``seiko.linearization``; this module
keeps the wrenches as Pinocchio takes them (``ExternalForces``) and the residual alone, for the
feasibility check and as the reference the derivative is tested against.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from seiko.contact import EffectorState


def skew(u: np.ndarray) -> np.ndarray:
    """The matrix ``[u]×`` with ``[u]× w = u × w``."""
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


class ExternalForces:
    """A reusable ``fext`` vector: one ``pin.Force`` per joint, in that joint's local frame.

    Contact wrenches act *on* the robot. A plane wrench ``[f; τ]`` is local to its frame; a
    point force ``C λ`` is in the world and is rotated into the frame. A wrench at a frame with
    placement ``(R, p)`` in its parent joint acts on the joint as ``[R f; R τ + p × R f]``, the
    dual action matrix of the placement applied to ``[f; τ]``.
    """

    def __init__(self, model: pin.Model) -> None:
        self.model = model
        self.fext = pin.StdVec_Force()
        for _ in range(model.njoints):
            self.fext.append(pin.Force.Zero())
        self._touched: list[int] = []
        # model.frames[i] returns a copy: cache what the per-step update needs.
        self._frames: dict[int, tuple[int, np.ndarray]] = {}

    def clear(self) -> None:
        for joint in self._touched:
            self.fext[joint].setZero()
        self._touched = []

    def _frame(self, frame_id: int) -> tuple[int, np.ndarray]:
        cached = self._frames.get(frame_id)
        if cached is None:
            frame = self.model.frames[frame_id]
            cached = (frame.parentJoint, frame.placement.toDualActionMatrix().copy())
            self._frames[frame_id] = cached
        return cached

    def add_local(self, frame_id: int, wrench: np.ndarray) -> None:
        """Add a wrench ``[f; τ]`` (6) or a force ``f`` (3), expressed in the frame ``frame_id``
        at its origin."""
        joint, dual_action = self._frame(frame_id)
        on_joint = dual_action @ wrench if wrench.shape[0] == 6 else dual_action[:, :3] @ wrench
        self._add(joint, on_joint)

    def _add(self, joint: int, wrench: np.ndarray) -> None:
        # In place: ``fext[joint]`` is a reference, and building a pin.Force from an array costs
        # ~10x more than writing its vector.
        force = self.fext[joint]
        if joint in self._touched:
            force.vector = force.vector + wrench
        else:
            force.vector = wrench
            self._touched.append(joint)

    def add_world_at_joint(self, joint: int, rotation: np.ndarray, wrench: np.ndarray) -> None:
        """Add a world-axes wrench ``[f; τ]`` (torque about the joint origin) on ``joint``, whose
        world orientation is ``rotation``."""
        self._add(joint, np.concatenate((rotation.T @ wrench[:3], rotation.T @ wrench[3:])))

    def set_contacts(self, data: pin.Data, contacts: list[EffectorState]) -> None:
        """Load the state wrenches of ``contacts``; frame placements in ``data`` must be current."""
        self.clear()
        for contact in contacts:
            if contact.is_plane:
                self.add_local(contact.frame_id, contact.wrench)
            else:
                rotation = data.oMf[contact.frame_id].rotation
                self.add_local(contact.frame_id, rotation.T @ (contact.contact_rotation @ contact.wrench))


def static_residual(
    model: pin.Model, data: pin.Data, q: np.ndarray, fext: ExternalForces
) -> np.ndarray:
    """``r(q, λ) = G(q) − Σ Jᵀ λ`` (nv) for the wrenches loaded in ``fext``."""
    return pin.computeStaticTorque(model, data, q, fext.fext).copy()
