"""What one SEIKO step linearizes around: the decision variables and the state's model terms.

Decision variables (velocity form, §1.2)::

    x = [ v ∈ R^nv,  λ̇_c for each enabled contact (6 per plane, 3 per point), in effector order ]

Linearized static equilibrium (``seiko.equilibrium``), with q⁺ = q ⊕ dt·v and λ⁺ = λ + dt·λ̇::

    r(q⁺, λ⁺) ≈ r0 + dt·E x,   E = [ D | −J^L_c1ᵀ | … | −J^W_ck,linᵀ C_ck | … ]

whose base rows (the first ``nb``) must vanish and whose joint rows are the predicted torques
``τ⁺ = r0_j + dt·E_j x``. ``Linearization`` holds these terms and the kinematics every task and
limit of the step reads (``seiko.tasks``, ``seiko.limits``): a ``Linearizer`` computes them once
per step, in one call of the compiled kernel ``seiko._linearization``. Jacobians are
LOCAL_WORLD_ALIGNED, rows ``[linear; angular]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

# After pinocchio: the kernel links the libraries its import loaded (see setup.py).
from seiko._linearization import Kernel
from seiko.contact import EffectorState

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
    - ``poses[frame_id]``: every effector frame's world position and rotation (read-only).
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
    poses: dict[int, tuple[np.ndarray, np.ndarray]]

    @property
    def r0_joint(self) -> np.ndarray:
        return self.r0[self.variables.nb :]

    @property
    def E_joint(self) -> np.ndarray:
        return self.E[self.variables.nb :]

    def pose(self, effector: EffectorState) -> tuple[np.ndarray, np.ndarray]:
        """World position and rotation of ``effector``'s frame at this state (read-only arrays)."""
        return self.poses[effector.frame_id]


class Linearizer:
    """Computes the ``Linearization`` of one contact set (one ``Variables``) at any state.

    The work is one call of the compiled kernel ``seiko._linearization`` (its source states the
    same equations): kinematics, every effector's Jacobian and placement, the residual and its
    derivative at the contacts' state wrenches (plane wrenches fixed in their frame, point forces
    and the base wrench fixed in the world: §15), ``E`` and the centroidal map.

    Its outputs live in two sets of buffers used in turn: a ``Linearization`` stays valid until
    the call after the next. A step builds its QP from one while the next step's is prepared
    into the other; keep a copy of what must outlive that.
    """

    def __init__(
        self, model: pin.Model, effectors: dict[str, EffectorState], variables: Variables, mass: float,
        momentum: bool = True,
    ) -> None:
        """``effectors``: every effector of the robot (their Jacobians and poses are computed);
        ``momentum``: the centroidal map and CoM too (a floating base)."""
        self.variables = variables
        self.mass = mass
        self.momentum = momentum
        self._names = list(effectors)
        self._frame_ids = [e.frame_id for e in effectors.values()]
        self._kernel = Kernel(model, self._frame_ids)
        for contact, columns in zip(variables.contacts, variables.slices):
            self._kernel.add_contact(self._names.index(contact.name), contact.is_plane, columns.start, contact.contact_rotation)
        self._outputs = [self._allocate(), self._allocate()]
        self._turn = 0

    def _allocate(self) -> tuple[Linearization, tuple[np.ndarray, ...]]:
        """One set of output buffers: the ``Linearization`` that reads them, and the kernel's
        arguments that write them (the poses through read-only views of what the kernel writes)."""
        variables, k = self.variables, len(self._names)
        nv = variables.nv
        jacobians, positions, rotations = np.empty((k, 6, nv)), np.empty((k, 3)), np.empty((k, 3, 3))
        r0, E = np.empty(nv), np.empty((nv, variables.n))
        momentum_map, com = np.empty((6, nv)), np.zeros(3)
        position_view, rotation_view = positions.view(), rotations.view()
        position_view.flags.writeable = rotation_view.flags.writeable = False
        poses = {frame: (p, R) for frame, p, R in zip(self._frame_ids, position_view, rotation_view)}
        lin = Linearization(
            0.0, _NONE, None, variables, dict(zip(self._names, jacobians)), r0, E,
            momentum_map if self.momentum else None, com, np.empty((3, nv)) if self.momentum else None, poses,
        )
        return lin, (jacobians.reshape(6 * k, nv), positions, rotations.reshape(3 * k, 3), r0, E, momentum_map, com)

    def __call__(self, data: pin.Data, q: np.ndarray, dt: float, base_wrench: np.ndarray | None = None) -> Linearization:
        """The terms at ``q`` and the contacts' current state wrenches; ``base_wrench`` (world
        ``[f; τ]``, torque about the base origin) a known external wrench on a floating base."""
        lin, outputs = self._outputs[self._turn]
        self._turn ^= 1
        variables = self.variables
        contacts = variables.contacts
        wrenches = np.concatenate([c.wrench for c in contacts]) if contacts else _NONE
        external = base_wrench if variables.nb and base_wrench is not None else _NONE
        self._kernel.compute(data, q, wrenches, external, self.momentum, *outputs)
        if self.momentum:
            np.multiply(lin.momentum_map[:3], 1.0 / self.mass, out=lin.com_jacobian)
        lin.dt, lin.q, lin.data = dt, q, data
        return lin


_NONE = np.zeros(0)
