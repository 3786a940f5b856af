"""What one SEIKO step linearizes around: the decision variables and the state's model terms.

Decision variables (velocity form, §1.2)::

    x = [ v ∈ R^nv,  λ̇_c for each enabled contact (6 per plane, 3 per point), in effector order ]

Linearized static equilibrium (``seiko.equilibrium``), with q⁺ = q ⊕ dt·v and λ⁺ = λ + dt·λ̇::

    r(q⁺, λ⁺) ≈ r0 + dt·E x,   E = [ D | −J^L_c1ᵀ | … | −J^W_ck,linᵀ C_ck | … ]

whose base rows (the first ``nb``) must vanish and whose joint rows are the predicted torques
``τ⁺ = r0_j + dt·E_j x``. ``Linearization`` holds these terms and the kinematics every task and
limit of the step reads (``seiko.tasks``, ``seiko.limits``): they are computed once per step.
Jacobians are LOCAL_WORLD_ALIGNED, rows ``[linear; angular]``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from seiko.contact import EffectorState
from seiko.equilibrium import ExternalForces, static_residual_derivative

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class Variables:
    """Where each part of ``x`` lives: ``v`` in ``[0, nv)``, the joints' part in ``[nb, nv)``,
    each enabled contact's wrench rate at ``slices[i]``."""

    nv: int
    nb: int
    contacts: tuple[EffectorState, ...]
    slices: tuple[slice, ...]
    n: int

    @staticmethod
    def of(nv: int, nb: int, contacts: list[EffectorState]) -> Variables:
        slices, column = [], nv
        for contact in contacts:
            slices.append(slice(column, column + contact.size))
            column += contact.size
        return Variables(nv, nb, tuple(contacts), tuple(slices), column)

    @property
    def joints(self) -> slice:
        return slice(self.nb, self.nv)

    def of_contact(self, name: str) -> slice:
        return self._columns[name]

    def __post_init__(self) -> None:
        # A frozen dataclass: the per-name lookup is built once, beside the fields.
        object.__setattr__(self, "_columns", {c.name: columns for c, columns in zip(self.contacts, self.slices)})


@dataclass
class Linearization:
    """The model terms of one state (q, λ): kinematics in ``data``, and

    - ``jacobians[name]``: every effector's frame Jacobian (6 × nv);
    - ``r0`` (nv), ``E`` (nv × n): the equilibrium residual and its linearization;
    - ``momentum_map`` (6 × nv): the centroidal momentum matrix, rows [linear; angular];
    - ``com`` (3) and ``com_jacobian`` (3 × nv) = linear rows of the momentum map / mass;
    - ``pose(effector)``: an effector frame's world position and rotation.
    """

    dt: float
    q: np.ndarray
    data: pin.Data
    variables: Variables
    jacobians: dict[str, np.ndarray]
    r0: np.ndarray
    E: np.ndarray
    momentum_map: np.ndarray | None
    com: np.ndarray
    com_jacobian: np.ndarray | None
    # Reading a placement out of ``data`` converts it anew each time (~1 µs per part): the
    # tasks and limits of a step share one copy per effector.
    _poses: dict[int, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict, repr=False)

    @property
    def r0_joint(self) -> np.ndarray:
        return self.r0[self.variables.nb :]

    @property
    def E_joint(self) -> np.ndarray:
        return self.E[self.variables.nb :]

    def pose(self, effector: EffectorState) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of ``effector``'s frame at this state (read-only arrays)."""
        pose = self._poses.get(effector.frame_id)
        if pose is None:
            placement = self.data.oMf[effector.frame_id]
            position, rotation = placement.translation.copy(), placement.rotation.copy()
            position.flags.writeable = rotation.flags.writeable = False
            pose = self._poses[effector.frame_id] = (position, rotation)
        return pose


def linearize(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    dt: float,
    variables: Variables,
    effectors: dict[str, EffectorState],
    fext: ExternalForces,
    mass: float,
    base_wrench: np.ndarray | None = None,
    momentum: bool = True,
) -> Linearization:
    """Kinematics, Jacobians, the equilibrium terms and (``momentum``) the centroidal map at ``q``."""
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    jacobians = {name: pin.getFrameJacobian(model, data, e.frame_id, LWA) for name, e in effectors.items()}
    contacts = variables.contacts
    fext.set_contacts(data, list(contacts))
    world_wrenches = []
    if variables.nb and base_wrench is not None and base_wrench.any():
        fext.add_world_at_joint(1, data.oMi[1].rotation, base_wrench)
        world_wrenches.append((pin.getJointJacobian(model, data, 1, LWA), base_wrench))
    points = [(jacobians[c.name], c.contact_rotation @ c.wrench) for c in contacts if not c.is_plane]
    derivative = static_residual_derivative(model, data, q, fext, points, world_wrenches)
    # The derivative's pass leaves the residual itself in data.tau: no second pass for r0.
    r0 = data.tau.copy()
    nv = variables.nv
    E = np.empty((nv, variables.n))
    E[:, :nv] = derivative
    momentum_map = com = com_jacobian = None
    if momentum:
        momentum_map = pin.computeCentroidalMap(model, data, q)
        com = data.com[0].copy()
        com_jacobian = momentum_map[:3] / mass
    else:
        com = np.zeros(3)
    lin = Linearization(dt, q, data, variables, jacobians, r0, E, momentum_map, com, com_jacobian)
    for contact, columns in zip(contacts, variables.slices):
        J = jacobians[contact.name]
        if contact.is_plane:
            R = lin.pose(contact)[1]
            np.matmul(J[:3].T, R, out=E[:, columns.start : columns.start + 3])
            np.matmul(J[3:].T, R, out=E[:, columns.start + 3 : columns.stop])
        else:
            np.matmul(J[:3].T, contact.contact_rotation, out=E[:, columns])
        np.negative(E[:, columns], out=E[:, columns])
    return lin
