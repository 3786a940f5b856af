"""How close the current state is to each limit, as ratios nominally in [0, 1] (§11).

- ``pos_<joint>`` = |q − mid| / half-range of the enforced position limits;
- ``tau_<joint>`` = |τ| / τ_max;
- each enabled plane with fz > 1e-3 N: ``cop_x_<c>`` = |τy|/(fz X), ``cop_y_<c>`` = |τx|/(fz Y),
  ``friction_x_<c>`` = |fx|/(μ_p fz), ``friction_y_<c>`` = |fy|/(μ_p fz) against the QP's
  inscribed pyramid (``seiko.contact``: 1 on a face, where Coulomb's cone is at 1/√2);
- each enabled point with fz > 1e-3 N: ``friction_x_<c>``, ``friction_y_<c>``;
- every enabled contact: ``force_normal_<c>`` = fz / Σ fz (each contact counted once: the
  reference implementation adds point forces to the sum twice).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

from seiko.contact import pyramid_friction
from seiko.seiko_qp import SeikoQP


def constraint_ratios(seiko: SeikoQP) -> dict[str, float]:
    robot = seiko.robot
    joints = seiko.q[robot.nq_base :]
    middle = 0.5 * (seiko.q_upper + seiko.q_lower)
    half_range = 0.5 * (seiko.q_upper - seiko.q_lower)
    position = np.abs(joints - middle) / np.maximum(half_range, 1e-12)
    torque = np.abs(seiko.tau) / seiko.tau_max
    position_keys, torque_keys = _joint_keys(tuple(robot.joint_names))
    ratios = dict(zip(position_keys, position.tolist()))
    ratios.update(zip(torque_keys, torque.tolist()))
    contacts = seiko.contacts
    total = sum(max(c.normal_force, 0.0) for c in contacts)
    for contact in contacts:
        fx, fy, fz = contact.wrench[:3]
        mu = pyramid_friction(contact.spec)
        if fz > 1e-3:
            if contact.is_plane:
                half_x, half_y = contact.spec.cop_half_size
                ratios[f"cop_x_{contact.name}"] = float(abs(contact.wrench[4]) / (fz * half_x))
                ratios[f"cop_y_{contact.name}"] = float(abs(contact.wrench[3]) / (fz * half_y))
            ratios[f"friction_x_{contact.name}"] = float(abs(fx) / (mu * fz))
            ratios[f"friction_y_{contact.name}"] = float(abs(fy) / (mu * fz))
        ratios[f"force_normal_{contact.name}"] = float(fz / total) if total > 1e-9 else 0.0
    return ratios


@lru_cache(maxsize=8)
def _joint_keys(joint_names: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The ratios' names of the joints, made once per robot (the status asks at 20 Hz)."""
    return tuple(f"pos_{name}" for name in joint_names), tuple(f"tau_{name}" for name in joint_names)
