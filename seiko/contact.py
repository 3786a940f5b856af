"""Contact models: the state of one effector and its stability constraints.

Plane contact (6D), wrench ``λ = [fx, fy, fz, τx, τy, τz]`` applied by the environment on the
robot, expressed in the contact frame (normal = local +z, centre of pressure measured from the
frame origin). Point contact (3D), force ``λ = [fx, fy, fz]`` expressed in a world-fixed
contact frame ``C`` (columns in world coordinates, ``C[:, 2]`` the surface normal); the world
force is ``C λ``.

Stability (no pulling, no slipping, no tilting; seiko_algorithm.md §4) is a polyhedral cone,
written here as ``lower <= M λ <= upper``. The friction cone the robot may use is Coulomb's,
``‖(fx, fy)‖ <= μ_c fz`` with ``μ_c = friction_safety · μ``; the QP keeps the force in the
pyramid *inscribed* in it, ``|fx|, |fy| <= μ_p fz`` with ``μ_p = μ_c / √2`` (its corners touch
the cone). The reference uses the circumscribed one (``μ_p = μ``), whose corners reach
``√2 μ fz``: a real slip. Four faces rather than more: the closed-form yaw rows below are those
of a four-sided pyramid, and a point contact keeps five rows.

plane, pyramid friction μ_p, CoP half sizes X, Y (17 rows)::

    f_min <= fz <= f_max
    |fx| <= μ_p fz,  |fy| <= μ_p fz                   (the inscribed pyramid)
    |τy| <= X fz,  |τx| <= Y fz                       (CoP_x = -τy/fz, CoP_y = τx/fz)
    τz >= -μ_p(X+Y) fz + s1 (Y fx - μ_p τx) + s2 (X fy - μ_p τy)     s1, s2 in {-1, +1}
    τz <= +μ_p(X+Y) fz - s1 (Y fx + μ_p τx) - s2 (X fy + μ_p τy)

point, pyramid friction μ_p (5 rows)::

    f_min <= fz <= f_max,  |fx| <= μ_p fz,  |fy| <= μ_p fz

The yaw rows are the closed-form contact wrench cone of a rectangle whose corners each push
inside the pyramid (Caron et al., 2015): with μ_p, every corner force is inside Coulomb's cone.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from seiko.preset import EffectorSpec

# Normalization of the wrench regularization: 100x less weight on the normal force, so that
# tangential forces and CoP offsets go to zero while the torque term shares the normal load.
PLANE_WRENCH_NORMALIZATION = np.array([1.0, 1.0, 0.01, 1.0, 1.0, 1.0])
POINT_FORCE_NORMALIZATION = np.array([1.0, 1.0, 0.01])

PLANE_ROWS = 17
POINT_ROWS = 5

PLANE_ROW_NAMES = (
    ["normal_force", "friction_x_neg", "friction_x_pos", "friction_y_neg", "friction_y_pos",
     "cop_x_pos", "cop_x_neg", "cop_y_pos", "cop_y_neg"]
    + [f"yaw_min_{i}" for i in range(4)]
    + [f"yaw_max_{i}" for i in range(4)]
)
POINT_ROW_NAMES = ["normal_force", "friction_x_neg", "friction_x_pos", "friction_y_neg", "friction_y_pos"]


def pyramid_friction(spec: EffectorSpec) -> float:
    """``μ_p = friction_safety · μ / √2``: the pyramid inscribed in the usable Coulomb cone."""
    return spec.coulomb_friction / math.sqrt(2.0)


def stability_matrix(spec: EffectorSpec) -> np.ndarray:
    """The matrix ``M`` of an effector's contact cone (plane or point), with the inscribed pyramid."""
    mu = pyramid_friction(spec)
    return plane_stability_matrix(mu, *spec.cop_half_size) if spec.is_plane else point_stability_matrix(mu)


def plane_stability_matrix(mu: float, half_x: float, half_y: float) -> np.ndarray:
    """The 17x6 matrix ``M`` of the plane cone for pyramid friction ``mu``; see
    ``stability_bounds`` for the bounds."""
    m = np.zeros((PLANE_ROWS, 6))
    fx, fy, fz, tx, ty, tz = range(6)
    m[0, fz] = 1.0
    # -fx + μ fz >= 0, fx + μ fz >= 0, and the same for y.
    m[1, [fx, fz]] = [-1.0, mu]
    m[2, [fx, fz]] = [1.0, mu]
    m[3, [fy, fz]] = [-1.0, mu]
    m[4, [fy, fz]] = [1.0, mu]
    # X fz - τy >= 0, X fz + τy >= 0, Y fz - τx >= 0, Y fz + τx >= 0.
    m[5, [ty, fz]] = [-1.0, half_x]
    m[6, [ty, fz]] = [1.0, half_x]
    m[7, [tx, fz]] = [-1.0, half_y]
    m[8, [tx, fz]] = [1.0, half_y]
    row = 9
    signs = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
    for s1, s2 in signs:
        # τz + μ(X+Y) fz - s1 (Y fx - μ τx) - s2 (X fy - μ τy) >= 0
        m[row, tz] = 1.0
        m[row, fz] = mu * (half_x + half_y)
        m[row, fx] = -s1 * half_y
        m[row, tx] = s1 * mu
        m[row, fy] = -s2 * half_x
        m[row, ty] = s2 * mu
        row += 1
    for s1, s2 in signs:
        # -τz + μ(X+Y) fz - s1 (Y fx + μ τx) - s2 (X fy + μ τy) >= 0
        m[row, tz] = -1.0
        m[row, fz] = mu * (half_x + half_y)
        m[row, fx] = -s1 * half_y
        m[row, tx] = -s1 * mu
        m[row, fy] = -s2 * half_x
        m[row, ty] = -s2 * mu
        row += 1
    return m


def point_stability_matrix(mu: float) -> np.ndarray:
    """The 5x3 matrix ``M`` of the point friction pyramid ``|fx|, |fy| <= mu fz``."""
    return np.array(
        [
            [0.0, 0.0, 1.0],
            [-1.0, 0.0, mu],
            [1.0, 0.0, mu],
            [0.0, -1.0, mu],
            [0.0, 1.0, mu],
        ]
    )


def stability_bounds(rows: int, f_min: float, f_max: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds ``(lower, upper)`` of ``M λ``: the normal-force row is two-sided, the rest >= 0."""
    lower = np.zeros(rows)
    upper = np.full(rows, np.inf)
    lower[0], upper[0] = f_min, f_max
    return lower, upper


class CodedEnum(str, Enum):
    """A str enum whose members also carry ``code``, their number on the wire (``seiko.protocol``
    sends it as a u8): the value names the member in logs, scenarios and dashboards, the code is
    fixed by the protocol. Members are declared as ``NAME = "value", code``."""

    code: int

    def __new__(cls, value: str, code: int) -> CodedEnum:
        member = str.__new__(cls, value)
        member._value_ = value
        member.code = code
        return member


class ContactPhase(CodedEnum):
    """Where an effector is in the contact-switching state machine (§7.3)."""

    DISABLED = "disabled", 0  # free effector, pose-tracked
    ENABLING = "enabling", 1  # in contact, force floor still ramping up to its desired minimum
    ENABLED = "enabled", 2
    DISABLING = "disabling", 3  # in contact, load being ramped off before release


class ContactAction(CodedEnum):
    """What an operator asks of a contact: make it, break it, or switch push mode on or off."""

    ENABLE = "enable", 0
    DISABLE = "disable", 1
    PUSH_ON = "push_on", 2
    PUSH_OFF = "push_off", 3


@dataclass
class EffectorState:
    """Mutable per-effector state shared by the QP and the contact-switching logic.

    Attributes:
        spec: the preset parameters.
        frame_id: Pinocchio frame id.
        enabled: whether the effector is a contact (has force variables) in the QP.
        target_position, target_rotation: pose target (world). For an enabled contact it is the
            pose stored when the contact was made; for a free effector, the filtered command.
        wrench: state wrench (plane, local [f; τ]) or force (point, in the contact frame).
        wrench_target: target of the wrench regularization (zero unless in push mode).
        wrench_weight: per-component weight of the wrench regularization.
        normal_force_min, normal_force_max: current bounds (the floor ramps while enabling).
        contact_rotation: the point-contact frame C (world), z = surface normal.
        releasing: the contact is being unloaded to be released: it still holds the robot, but
            the balance margins are kept on the support that will remain without it.
    """

    spec: EffectorSpec
    frame_id: int
    enabled: bool = False
    target_position: np.ndarray = field(default_factory=lambda: np.zeros(3))
    target_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    wrench: np.ndarray = field(default_factory=lambda: np.zeros(6))
    wrench_target: np.ndarray = field(default_factory=lambda: np.zeros(6))
    wrench_weight: np.ndarray = field(default_factory=lambda: np.zeros(6))
    normal_force_min: float = 0.0
    normal_force_max: float = 0.0
    contact_rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    releasing: bool = False

    def __post_init__(self) -> None:
        size = self.spec.wrench_size
        self.wrench = np.zeros(size)
        self.wrench_target = np.zeros(size)
        self.wrench_weight = self.spec.weight_wrench * self.normalization
        self.normal_force_max = self.spec.normal_force[1]
        self._matrix = stability_matrix(self.spec)
        spec = self.spec
        rates = [spec.force_rate] * 3 + [spec.torque_rate] * 3 if spec.is_plane else [spec.force_rate] * 3
        self._rate_limits = np.array(rates)
        self._rate_limits.flags.writeable = False

    @property
    def name(self) -> str:
        return self.spec.name

    @property
    def is_plane(self) -> bool:
        return self.spec.is_plane

    @property
    def size(self) -> int:
        return self.spec.wrench_size

    @property
    def normalization(self) -> np.ndarray:
        return PLANE_WRENCH_NORMALIZATION if self.spec.is_plane else POINT_FORCE_NORMALIZATION

    @property
    def normal_force(self) -> float:
        return float(self.wrench[2])

    @property
    def stability_matrix(self) -> np.ndarray:
        return self._matrix

    @property
    def row_names(self) -> list[str]:
        return PLANE_ROW_NAMES if self.is_plane else POINT_ROW_NAMES

    def stability_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return stability_bounds(self._matrix.shape[0], self.normal_force_min, self.normal_force_max)

    def rate_limits(self) -> np.ndarray:
        """Per-component bound on the wrench rate (N/s, Nm/s; read-only)."""
        return self._rate_limits

    def support_pose(self) -> tuple[EffectorSpec, np.ndarray, np.ndarray]:
        """``(spec, position, rotation)`` of the contact as made, for ``seiko.support``: a
        plane's frame, or a point's contact frame C."""
        rotation = self.target_rotation if self.is_plane else self.contact_rotation
        return self.spec, self.target_position, rotation

    def world_force(self) -> np.ndarray:
        """The contact force in world coordinates (points: ``C λ``)."""
        return self.contact_rotation @ self.wrench
