"""The MuJoCo model of a preset's robot and its environment, compiled from the preset's URDF.

The URDF is the one the SEIKO (Pinocchio) model is built from; MuJoCo's own URDF importer
compiles it, so masses, inertias and kinematics are an independent reading of the same file
(``tests/adapters/sim/test_mjcf.py`` checks they agree). On top of it:

- **base**: a free joint on the root link for a floating base; a fixed base stays welded to
  the world. MuJoCo's free joint ``qpos = [p (3), quat wxyz (4)]`` is the root link frame,
  like Pinocchio's free flyer (which stores the quaternion xyzw).
- **joints**: matched by name to the Pinocchio joint order; the locked joints (the preset's, and
  the continuous joints SEIKO locks) become fixed joints at their posture value. Each actuated
  joint gets a position servo
  (``kp·(q* − q) − kd·q̇``) and a motor for the feed-forward torque; MuJoCo clamps their sum to
  the URDF effort limit (``actuatorfrcrange``). Gains and rotor inertia (armature) scale with
  the effort limit (``ServoGains``).
- **collision**: only where contacts are made. A box under each plane-contact effector, its
  footprint the sole's (the collision geometry of the foot, at its lowest centimetre), its
  bottom face on the effector frame's z = 0 plane; a small sphere centred on each point-contact
  frame. The rest of the body does not collide (nor with itself): a fallen robot passes through
  the floor. The world has a ground plane at z = 0 and the preset's and scenario's props.
- **friction**: MuJoCo uses the larger of the two geoms' coefficients; robot geoms carry their
  effector's (SEIKO's) coefficient, the world its own (``SimOptions.ground_friction``, each
  prop's ``friction``). The URDF's joint ``<dynamics>`` stay (MuJoCo damping and
  frictionloss): Talos's arm joints have 1 Nm of dry friction, which no feed-forward cancels.

Frames: world z up, gravity −9.81 m/s² along z. Lengths in m, angles in rad.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pinocchio as pin

from seiko.environment import Prop
from seiko.preset import EffectorSpec, Preset
from seiko.robot import Robot

ROBOT_GROUP = 1  # contype of robot geoms: they collide with the world, not with each other
WORLD_GROUP = 2


@dataclass(frozen=True)
class ServoGains:
    """Joint servo parameters, per unit of each joint's effort limit ``τ_max`` (Nm).

    ``kp = stiffness·τ_max`` (Nm/rad): the full effort at ``1/stiffness`` rad of error;
    ``kd = damping_time·kp`` (Nm·s/rad); ``armature = armature·τ_max`` (kg·m², the reflected
    rotor inertia: geared joints with larger efforts have larger ones).
    """

    stiffness: float = 20.0  # 1/rad
    damping_time: float = 0.02  # s
    armature: float = 1e-3  # kg·m² per Nm


@dataclass(frozen=True)
class SimOptions:
    """Physics parameters of the simulated world.

    ``solref``/``solimp``: MuJoCo contact softness — a 5 ms time constant (≥ 2 timesteps, stiffer
    than MuJoCo's 20 ms default: the 90 kg Talos sinks < 0.1 mm), critically damped; impedance
    0.95 → 0.99 over 1 mm. ``noslip_iterations``: MuJoCo's post-solver that removes the slow
    creep soft friction otherwise allows under a steady tangential load (~2 mm per 20 s).
    """

    timestep: float = 0.0005  # s
    gains: ServoGains = field(default_factory=ServoGains)
    ground_friction: float = 0.8
    point_radius: float = 0.002  # m, the sphere at each point-contact frame (nearly a point)
    sole_thickness: float = 0.02  # m, height of the box under each plane contact
    solref: tuple[float, float] = (0.005, 1.0)
    solimp: tuple[float, float, float] = (0.95, 0.99, 0.001)
    noslip_iterations: int = 5


@dataclass(frozen=True)
class EffectorGeometry:
    """Where an effector is in the MuJoCo model: its frame (a site on its own body) and its geom."""

    name: str
    site: int
    body: int
    geom: int


@dataclass
class SimModel:
    """A compiled model and the maps between it and the Pinocchio robot.

    ``qpos``/``dof``: addresses of the actuated joints in robot joint order (length nj);
    ``servo``/``feedforward``: their actuator ids; ``kp``/``kd``: the servo gains (nj).
    ``base_qpos``: address of the free joint (floating base) or ``None``.
    """

    model: mujoco.MjModel
    joint_names: list[str]
    qpos: np.ndarray
    dof: np.ndarray
    servo: np.ndarray
    feedforward: np.ndarray
    kp: np.ndarray
    kd: np.ndarray
    base_qpos: int | None
    effectors: dict[str, EffectorGeometry]

    def qpos_of(self, q: np.ndarray) -> np.ndarray:
        """The MuJoCo ``qpos`` of a Pinocchio configuration ``q`` (base quaternion xyzw → wxyz)."""
        qpos = self.model.qpos0.copy()
        nq_base = 0
        if self.base_qpos is not None:
            a = self.base_qpos
            qpos[a : a + 3] = q[:3]
            qpos[a + 3] = q[6]
            qpos[a + 4 : a + 7] = q[3:6]
            nq_base = 7
        qpos[self.qpos] = q[nq_base:]
        return qpos


def build_model(
    preset: Preset,
    robot: Robot | None = None,
    props: tuple[Prop, ...] = (),
    options: SimOptions = SimOptions(),
) -> SimModel:
    """Compile the MuJoCo model of ``preset``'s robot with the preset's props plus ``props``."""
    robot = robot or preset.robot()
    spec = mujoco.MjSpec.from_string(_mujoco_urdf(robot))
    spec.option.timestep = options.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST  # servo damping, implicitly
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # the exact Coulomb cone
    spec.option.noslip_iterations = options.noslip_iterations
    root = spec.worldbody.first_body()
    if robot.floating_base:
        root.add_freejoint(name="base")
    _add_joint_servos(spec, robot, options.gains)
    _add_effector_geometry(spec, preset, robot, options)
    _add_world(spec, tuple(preset.props) + tuple(props), options)
    model = spec.compile()
    joint_ids = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) for n in robot.joint_names]
    actuator = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)  # noqa: E731
    servo = np.array([actuator(f"{n}/servo") for n in robot.joint_names], dtype=int)
    return SimModel(
        model=model,
        joint_names=list(robot.joint_names),
        qpos=model.jnt_qposadr[joint_ids].copy(),
        dof=model.jnt_dofadr[joint_ids].copy(),
        servo=servo,
        feedforward=np.array([actuator(f"{n}/feedforward") for n in robot.joint_names], dtype=int),
        kp=model.actuator_gainprm[servo, 0].copy(),
        kd=-model.actuator_biasprm[servo, 2].copy(),
        base_qpos=int(model.jnt_qposadr[model.joint("base").id]) if robot.floating_base else None,
        effectors={
            e.name: EffectorGeometry(
                e.name,
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, e.name),
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, effector_body(e.name)),
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, e.name),
            )
            for e in preset.effectors
        },
    )


# --- the URDF, as MuJoCo reads it --------------------------------------------------------------


def _mujoco_urdf(robot: Robot) -> str:
    """The URDF the robot was built from without meshes, locked joints fixed, plus MuJoCo's
    compiler options.

    Visual and collision meshes are dropped (MuJoCo cannot resolve ``package://`` URIs, and
    collision is added where it matters); inertias stay. ``fusestatic="false"`` keeps every
    link as a body so that frames can be looked up by link name.
    """
    urdf = ET.fromstring(robot.urdf_xml)  # as Pinocchio read it: continuous joints given a range are revolute
    for link in urdf.findall("link"):
        for element in link.findall("visual") + link.findall("collision"):
            link.remove(element)
        _valid_inertia(link)
    for element in urdf.findall("transmission") + urdf.findall("gazebo"):
        urdf.remove(element)
    locked = robot.locked_positions
    for joint in urdf.findall("joint"):
        name = joint.get("name")
        if name in locked:
            _fix_joint(joint, locked[name])
    extension = ET.SubElement(urdf, "mujoco")
    ET.SubElement(extension, "compiler", fusestatic="false", discardvisual="true", autolimits="true")
    return ET.tostring(urdf, encoding="unicode")


def _valid_inertia(link: ET.Element) -> None:
    """Replace an inertia tensor with a negative eigenvalue, which MuJoCo refuses to compile, by
    the isotropic one of the same mean principal moment (in place).

    Such tensors are data errors of negligible links (Tiago's antennas: 1 mg, 1e-8 kg·m²);
    Pinocchio takes them as they are, so the two models differ there only.
    """
    inertia = link.find("inertial/inertia")
    if inertia is None:
        return
    get = lambda key: float(inertia.get(key, "0"))  # noqa: E731
    tensor = np.array([
        [get("ixx"), get("ixy"), get("ixz")], [get("ixy"), get("iyy"), get("iyz")], [get("ixz"), get("iyz"), get("izz")],
    ])
    moments = np.linalg.eigvalsh(tensor)
    if moments.min() >= 0.0:
        return
    moment = float(np.mean(np.abs(moments)))
    for key in ("ixy", "ixz", "iyz"):
        inertia.set(key, "0")
    for key in ("ixx", "iyy", "izz"):
        inertia.set(key, repr(moment))


def _fix_joint(joint: ET.Element, position: float) -> None:
    """Turn a 1-DoF URDF joint into a fixed one at ``position`` (rad or m).

    The child link keeps its pose: the joint motion is folded into the joint's origin,
    ``origin ← origin · motion(axis, position)``.
    """
    kind = joint.get("type")
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = np.array([float(v) for v in origin.get("rpy", "0 0 0").split()])
    axis_element = joint.find("axis")
    axis = np.array([float(v) for v in axis_element.get("xyz").split()]) if axis_element is not None else np.array([1.0, 0, 0])
    rotation = pin.rpy.rpyToMatrix(rpy)
    if kind in ("revolute", "continuous"):
        rotation = rotation @ pin.exp3(axis / np.linalg.norm(axis) * position)
    elif kind == "prismatic":
        xyz = xyz + rotation @ (axis / np.linalg.norm(axis) * position)
    else:
        raise ValueError(f"locked joint {joint.get('name')!r} of type {kind!r} cannot be fixed")
    origin.set("xyz", " ".join(f"{v:.9g}" for v in xyz))
    origin.set("rpy", " ".join(f"{v:.9g}" for v in pin.rpy.matrixToRpy(rotation)))
    joint.set("type", "fixed")
    for tag in ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration"):
        for element in joint.findall(tag):
            joint.remove(element)


# --- actuation ---------------------------------------------------------------------------------


def _add_joint_servos(spec: mujoco.MjSpec, robot: Robot, gains: ServoGains) -> None:
    """A position servo and a feed-forward motor per actuated joint; limits from Pinocchio."""
    model = robot.model
    for name in robot.joint_names:
        joint = spec.joint(name)
        if joint is None:
            raise ValueError(f"joint {name!r} of the Pinocchio model is not in the MuJoCo model")
        pin_joint = model.joints[model.getJointId(name)]
        effort = float(model.effortLimit[pin_joint.idx_v])
        joint.range = [model.lowerPositionLimit[pin_joint.idx_q], model.upperPositionLimit[pin_joint.idx_q]]
        joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [-effort, effort]
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.armature = gains.armature * effort
        kp = gains.stiffness * effort
        kd = gains.damping_time * kp
        servo = spec.add_actuator(name=f"{name}/servo", target=name)
        servo.trntype = mujoco.mjtTrn.mjTRN_JOINT
        servo.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        servo.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        servo.gainprm[0] = kp
        servo.biasprm[:3] = [0.0, -kp, -kd]
        feedforward = spec.add_actuator(name=f"{name}/feedforward", target=name)
        feedforward.trntype = mujoco.mjtTrn.mjTRN_JOINT
        feedforward.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        feedforward.biastype = mujoco.mjtBias.mjBIAS_NONE
        feedforward.gainprm[0] = 1.0


# --- collision ---------------------------------------------------------------------------------


def _add_effector_geometry(spec: mujoco.MjSpec, preset: Preset, robot: Robot, options: SimOptions) -> None:
    """Per effector, a massless body welded at its frame, with a site and its contact geom.

    Its own body makes the effector's contact wrench MuJoCo's external force on that body
    (``cfrc_ext``), whatever other effectors share the link.
    """
    collision = None
    for effector in preset.effectors:
        link, placement = _attachment(spec, robot, effector.frame)
        body = spec.body(link).add_body(name=effector_body(effector.name))
        body.pos = placement.translation
        body.quat = pin.Quaternion(placement.rotation).coeffs()[[3, 0, 1, 2]]  # wxyz
        body.add_site(name=effector.name)
        geom = body.add_geom(name=effector.name)
        if effector.is_plane:
            if collision is None:
                collision = pin.buildGeomFromUrdf(
                    robot.model, str(robot.urdf_path), pin.GeometryType.COLLISION, package_dirs=[str(d) for d in robot.search_dirs]
                )
            lower, upper = _sole_footprint(robot, collision, effector)
            geom.type = mujoco.mjtGeom.mjGEOM_BOX
            geom.size = [(upper[0] - lower[0]) / 2, (upper[1] - lower[1]) / 2, options.sole_thickness / 2]
            geom.pos = [(upper[0] + lower[0]) / 2, (upper[1] + lower[1]) / 2, options.sole_thickness / 2]
        else:
            geom.type = mujoco.mjtGeom.mjGEOM_SPHERE
            geom.size = [options.point_radius, 0.0, 0.0]
        _robot_contact(geom, effector, options)


def effector_body(name: str) -> str:
    """The name of the MuJoCo body carrying effector ``name``'s frame and contact geom."""
    return f"effector/{name}"


def _attachment(spec: mujoco.MjSpec, robot: Robot, frame: str) -> tuple[str, pin.SE3]:
    """The MuJoCo body (a URDF link) carrying Pinocchio frame ``frame``, and the frame's pose in it.

    The nearest frame up the frame tree that is a MuJoCo body and moves with the same joint (else
    any such frame: a joint frame's link is its child); their relative placement is constant.
    """
    frames = robot.model.frames
    frame_id = robot.frame_id(frame)
    joint = frames[frame_id].parentJoint
    candidates = []
    ancestor = frame_id
    while frames[ancestor].parentJoint == joint:
        candidates.append(frames[ancestor])
        if ancestor == 0:
            break
        ancestor = frames[ancestor].parentFrame
    candidates += [f for f in frames if f.parentJoint == joint]
    for link in candidates:
        if spec.body(link.name) is not None:
            return link.name, link.placement.actInv(frames[frame_id].placement)
    raise ValueError(f"frame {frame!r} is on no URDF link of the MuJoCo model")


def _sole_footprint(robot: Robot, collision: pin.GeometryModel, effector: EffectorSpec) -> tuple[np.ndarray, np.ndarray]:
    """The x-y extent (in the effector frame) of the foot's collision geometry at its bottom.

    The foot is every collision geometry on the effector frame's joint; its sole is the part
    within 1 cm of its lowest point (along the frame's z).
    """
    frame = robot.model.frames[robot.frame_id(effector.frame)]
    points = []
    for geometry in collision.geometryObjects:
        if geometry.parentJoint != frame.parentJoint:
            continue
        shape = geometry.geometry
        if hasattr(shape, "vertices"):
            local = np.asarray(shape.vertices())
        else:  # a primitive: the corners of its bounding box
            shape.computeLocalAABB()
            low, high = np.asarray(shape.aabb_local.min_), np.asarray(shape.aabb_local.max_)
            local = np.array([[x, y, z] for x in (low[0], high[0]) for y in (low[1], high[1]) for z in (low[2], high[2])])
        placement = frame.placement.actInv(geometry.placement)
        points.append(local @ placement.rotation.T + placement.translation)
    if not points:
        raise ValueError(f"effector {effector.name!r}: no collision geometry on frame {effector.frame!r} to size its sole")
    cloud = np.concatenate(points)
    sole = cloud[cloud[:, 2] < cloud[:, 2].min() + 0.01]
    return sole[:, :2].min(axis=0), sole[:, :2].max(axis=0)


def _robot_contact(geom, effector: EffectorSpec, options: SimOptions) -> None:
    geom.density = 0.0  # collision only: the URDF's inertias are the robot's mass
    geom.contype, geom.conaffinity = ROBOT_GROUP, WORLD_GROUP
    geom.condim = 3
    geom.friction[0] = effector.friction
    geom.solref = list(options.solref)
    geom.solimp[:3] = options.solimp


def _add_world(spec: mujoco.MjSpec, props: tuple[Prop, ...], options: SimOptions) -> None:
    """The ground plane (z = 0, normal +z) and the props (boxes, world frame)."""
    ground = spec.worldbody.add_geom(name="ground", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 1.0])
    _world_contact(ground, options.ground_friction, options)
    for prop in props:
        box = spec.worldbody.add_geom(name=f"prop/{prop.name}", type=mujoco.mjtGeom.mjGEOM_BOX)
        box.size = np.asarray(prop.size) / 2
        box.pos = prop.position
        box.quat = prop.orientation_wxyz
        _world_contact(box, prop.friction, options)


def _world_contact(geom, friction: float, options: SimOptions) -> None:
    geom.contype, geom.conaffinity = WORLD_GROUP, ROBOT_GROUP
    geom.friction[0] = friction
    geom.solref = list(options.solref)
    geom.solimp[:3] = options.solimp
