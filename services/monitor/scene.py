"""The geometry of the dashboard's 3D scene, computed without Rerun: what is drawn where.

From the robot model and a reference (or a measured state), in the world frame (z up, SI
units): the effector frames and visual geometry placements (``Kinematics``), each loaded
contact's wrench, frame and support points (``ContactDrawing``), the wrench arrows, the friction
pyramids, the support polygon and the centre of mass over it. ``seiko.services.monitor.dashboard``
logs these to Rerun; nothing here imports it, so the geometry is testable on its own.

Wrench arrows are drawn *arriving* at the contact, as the environment pushes on the robot (an
arrow leaving the sole would be hidden inside the leg), and a friction pyramid opens from the
contact point away from the robot, so an arrow lies inside its pyramid exactly when the force is
inside the friction cone.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from seiko.contact import ContactPhase, pyramid_friction
from seiko.preset import EffectorSpec, Preset
from seiko.protocol import EffectorReference
from seiko.robot import Robot

FORCE_SCALE = 5e-4  # m of arrow per N: Talos (~900 N) on one foot draws a 0.45 m arrow
TORQUE_SCALE = 1e-2  # m of arrow per Nm
CONE_HEIGHT = 0.12  # m, drawn height of a friction pyramid


# --- contacts and balance -----------------------------------------------------------------------------


@dataclass(frozen=True)
class ContactDrawing:
    """One loaded contact in the world frame.

    ``frame``: columns are the contact axes, z the surface normal (planes: the effector frame;
    points: the contact frame C). ``force``, ``torque``: the wrench applied on the robot at
    ``position`` (N, Nm; points have no torque). ``local``: the wrench in the contact frame
    (``[f; tau]`` or ``f``). ``vertices``: the support points (a plane's CoP rectangle corners, or
    the point itself).
    """

    name: str
    position: np.ndarray
    frame: np.ndarray
    force: np.ndarray
    torque: np.ndarray
    local: np.ndarray
    friction: float
    vertices: np.ndarray


def contact_drawing(
    spec: EffectorSpec, wrench: np.ndarray, position: np.ndarray, rotation: np.ndarray, contact_rotation: np.ndarray
) -> ContactDrawing:
    """A contact from its wire wrench: planes ``[f; tau]`` local to the effector frame ``rotation``
    (world ``R f``, ``R tau``); points the world force, with ``contact_rotation`` the frame C."""
    wrench = np.asarray(wrench, dtype=float)
    if spec.is_plane:
        half_x, half_y = spec.cop_half_size
        corners = np.array([[half_x, half_y, 0.0], [-half_x, half_y, 0.0], [-half_x, -half_y, 0.0], [half_x, -half_y, 0.0]])
        return ContactDrawing(
            spec.name, position, rotation, rotation @ wrench[:3], rotation @ wrench[3:], wrench,
            pyramid_friction(spec), position + corners @ rotation.T,
        )
    return ContactDrawing(
        spec.name, position, contact_rotation, wrench, np.zeros(3), contact_rotation.T @ wrench,
        pyramid_friction(spec), position[None, :],
    )


def contact_ratios(spec: EffectorSpec, local: np.ndarray) -> tuple[float, float]:
    """``(friction, cop)`` ratios of a local wrench: ``‖f_t‖ / (mu_c f_z)`` against the usable
    Coulomb cone (``mu_c`` = friction safety factor x mu) and, for
    planes, ``max(|tau_y| / (X f_z), |tau_x| / (Y f_z))`` (NaN when unloaded; 0 CoP for points)."""
    fz = float(local[2])
    if fz <= 1e-9:
        return math.nan, math.nan
    friction = math.hypot(local[0], local[1]) / (spec.coulomb_friction * fz)
    if not spec.is_plane:
        return float(friction), 0.0
    half_x, half_y = spec.cop_half_size
    return float(friction), float(max(abs(local[4]) / (half_x * fz), abs(local[3]) / (half_y * fz)))


def friction_pyramid(position: np.ndarray, frame: np.ndarray, mu: float, height: float = CONE_HEIGHT) -> list[np.ndarray]:
    """Line strips of the pyramid ``|f_x|, |f_y| <= mu f_z`` drawn behind the contact surface:
    apex at ``position``, edges along ``-frame @ (+-mu, +-mu, 1)``, cut at ``height`` (m)."""
    base = np.array([[mu, mu, 1.0], [-mu, mu, 1.0], [-mu, -mu, 1.0], [mu, -mu, 1.0]]) * height
    corners = position - base @ frame.T
    strips = [np.stack([position, corner]) for corner in corners]
    strips.append(np.vstack([corners, corners[:1]]))
    return strips


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull of 2D points (Andrew's monotone chain); collinear points dropped."""
    unique = sorted({(round(float(x), 9), round(float(y), 9)) for x, y in np.asarray(points, dtype=float)})
    if len(unique) <= 2:
        return np.array(unique, dtype=float).reshape(-1, 2)

    def half(sequence: list[tuple[float, float]]) -> list[tuple[float, float]]:
        chain: list[tuple[float, float]] = []
        for p in sequence:
            # Pop while the last turn is clockwise or straight (cross product <= 0).
            while len(chain) >= 2 and (
                (chain[-1][0] - chain[-2][0]) * (p[1] - chain[-2][1]) - (chain[-1][1] - chain[-2][1]) * (p[0] - chain[-2][0])
            ) <= 1e-12:
                chain.pop()
            chain.append(p)
        return chain

    lower, upper = half(unique), half(unique[::-1])
    return np.array(lower[:-1] + upper[:-1])


def support_polygon(contacts: list[ContactDrawing]) -> tuple[np.ndarray, float] | None:
    """The closed outline (k+1 x 3) of the convex hull of the contacts' support points projected
    on the horizontal plane at the lowest one's height, and that height (m); ``None`` without
    contacts. For coplanar horizontal contacts it is the static support polygon."""
    if not contacts:
        return None
    vertices = np.vstack([c.vertices for c in contacts])
    ground = float(vertices[:, 2].min())
    hull = convex_hull_2d(vertices[:, :2])
    outline = np.column_stack([hull, np.full(len(hull), ground)])
    return np.vstack([outline, outline[:1]]), ground


@dataclass(frozen=True)
class Arrows:
    """Arrows from ``origins[i]`` along ``vectors[i]`` (world, m)."""

    origins: list[np.ndarray]
    vectors: list[np.ndarray]


def arriving_arrows(points: Iterable[np.ndarray], vectors: Iterable[np.ndarray]) -> Arrows:
    """Arrows that end at ``points``: ``origin = point - vector``."""
    vectors = list(vectors)
    return Arrows([point - vector for point, vector in zip(points, vectors)], vectors)


def contact_arrows(
    contacts: list[ContactDrawing], force_scale: float = FORCE_SCALE, torque_scale: float = TORQUE_SCALE
) -> tuple[Arrows, Arrows]:
    """The force arrows (``force_scale`` m/N) of every contact and the torque arrows
    (``torque_scale`` m/Nm) of those with a torque (planes), each ending at its contact point."""
    forces = arriving_arrows((c.position for c in contacts), (c.force * force_scale for c in contacts))
    planes = [c for c in contacts if np.any(c.torque)]
    torques = arriving_arrows((c.position for c in planes), (c.torque * torque_scale for c in planes))
    return forces, torques


def friction_pyramids(contacts: list[ContactDrawing]) -> list[np.ndarray]:
    """The line strips of every contact's friction pyramid (``friction_pyramid``)."""
    return [strip for c in contacts for strip in friction_pyramid(c.position, c.frame, c.friction)]


@dataclass(frozen=True)
class Balance:
    """The centre of mass, its vertical projection on the support plane (at the lowest support
    point; z = 0 without contacts) and the closed support outline (``None`` without contacts)."""

    com: np.ndarray
    projection: np.ndarray
    support: np.ndarray | None


def balance(com: np.ndarray, contacts: list[ContactDrawing]) -> Balance:
    """The balance drawing of a centre of mass ``com`` over ``contacts``."""
    support = support_polygon(contacts)
    ground = support[1] if support else 0.0
    return Balance(com, np.array([com[0], com[1], ground]), support[0] if support else None)


def local_wrench(spec: EffectorSpec, reference: EffectorReference) -> np.ndarray:
    """An effector's wire wrench in its contact frame: planes already are (``[f; tau]``, effector
    frame); a point's world force is turned into the frame C (``C^T f``); zero when disabled."""
    if reference.phase is ContactPhase.DISABLED:
        return np.zeros(3)
    if spec.is_plane:
        return reference.wrench
    return quaternion_matrix(reference.contact_orientation).T @ reference.wrench


# --- kinematics --------------------------------------------------------------------------------------------


class Kinematics:
    """Forward kinematics of the robot for drawing: geometry placements, effector frames, CoM.

    It keeps its own Pinocchio data; everything is in the world frame.
    """

    def __init__(self, robot: Robot, effectors: tuple[EffectorSpec, ...]) -> None:
        if robot.visual_model is None:
            raise ValueError("the dashboard needs the robot's visual model (Preset.robot(with_visuals=True))")
        self.model = robot.model
        self.data = robot.model.createData()
        self.visual = robot.visual_model
        self.geometry_data = pin.GeometryData(self.visual)
        self.frame_ids = {e.name: robot.frame_id(e.frame) for e in effectors}
        self.com = np.zeros(3)

    def update(self, q: np.ndarray) -> None:
        self.com = pin.centerOfMass(self.model, self.data, q, False).copy()  # also runs forward kinematics
        pin.updateFramePlacements(self.model, self.data)
        pin.updateGeometryPlacements(self.model, self.data, self.visual, self.geometry_data)

    def geometry_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Translations (G x 3) and rotations (G x 3 x 3) of every visual geometry."""
        placements = self.geometry_data.oMg
        return (np.array([m.translation for m in placements]), np.array([m.rotation for m in placements]))

    def frame(self, effector: str) -> tuple[np.ndarray, np.ndarray]:
        placement = self.data.oMf[self.frame_ids[effector]]
        return placement.translation.copy(), placement.rotation.copy()


def loaded_contacts(kinematics: Kinematics, preset: Preset, effectors: list[EffectorReference]) -> list[ContactDrawing]:
    """The contacts of ``effectors`` that are not disabled, at their effector frames of the
    configuration ``kinematics`` was last updated with."""
    contacts = []
    for e in effectors:
        if e.phase is not ContactPhase.DISABLED:
            position, rotation = kinematics.frame(e.name)
            spec = preset.effector(e.name)
            contacts.append(contact_drawing(spec, e.wrench, position, rotation, quaternion_matrix(e.contact_orientation)))
    return contacts


def measured_wrench_arrows(
    kinematics: Kinematics, wrenches: dict[str, tuple[bool, np.ndarray]], scale: float = FORCE_SCALE
) -> Arrows:
    """Arrows of measured external forces ``{effector: (local, [f; tau])}`` ending at the
    effector frames of the configuration ``kinematics`` was last updated with; ``local`` forces
    are in the effector frame, the others in world axes (``scale`` m/N)."""
    points, vectors = [], []
    for name, (local, wrench) in wrenches.items():
        position, rotation = kinematics.frame(name)
        points.append(position)
        vectors.append((rotation @ wrench[:3] if local else wrench[:3]) * scale)
    return arriving_arrows(points, vectors)


def quaternion_matrix(xyzw: np.ndarray) -> np.ndarray:
    """The rotation matrix of a quaternion (x, y, z, w), normalized first."""
    return pin.Quaternion(np.asarray(xyzw, dtype=float)).normalized().toRotationMatrix()
