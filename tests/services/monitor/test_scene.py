"""The dashboard's scene geometry (``seiko.services.monitor.scene``), without Rerun: contact
drawings and their ratios, arrows, friction pyramids, the support polygon and the CoM over it,
and the kinematics that places them."""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from seiko.contact import ContactPhase
from seiko.preset import load_preset
from seiko.protocol import EffectorReference
from seiko.services.monitor.scene import (
    FORCE_SCALE,
    TORQUE_SCALE,
    Kinematics,
    balance,
    contact_arrows,
    contact_drawing,
    contact_ratios,
    convex_hull_2d,
    friction_pyramid,
    friction_pyramids,
    loaded_contacts,
    local_wrench,
    measured_wrench_arrows,
    support_polygon,
)

TALOS = load_preset("talos")


def two_feet() -> list:
    left, right = TALOS.effector("left_foot"), TALOS.effector("right_foot")
    return [
        contact_drawing(left, np.array([0, 0, 450.0, 0, 0, 0]), np.array([0.0, 0.085, 0.0]), np.eye(3), np.eye(3)),
        contact_drawing(right, np.array([0, 0, 450.0, 0, 0, 0]), np.array([0.0, -0.085, 0.0]), np.eye(3), np.eye(3)),
    ]


def test_the_scene_geometry_needs_no_rerun():
    """The geometry imports and computes with Rerun made unimportable."""
    code = (
        "import sys; sys.modules['rerun'] = None\n"  # None in sys.modules: `import rerun` raises ImportError
        "import numpy as np\n"
        "from seiko.services.monitor.scene import convex_hull_2d\n"
        "print(len(convex_hull_2d(np.array([[0, 0], [1, 0], [0, 1]]))))\n"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "3"


def test_convex_hull_drops_interior_and_collinear_points():
    points = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5], [0.5, 0.0], [0.2, 0.7]])
    hull = convex_hull_2d(points)
    assert hull.tolist() == [[0, 0], [1, 0], [1, 1], [0, 1]]  # counter-clockwise from the lowest
    assert convex_hull_2d(np.array([[0, 0], [1, 1], [2, 2]])).tolist() == [[0, 0], [2, 2]]


def test_support_polygon_of_two_feet_and_the_com_inside_it():
    left, right = TALOS.effector("left_foot"), TALOS.effector("right_foot")
    feet = [
        contact_drawing(left, np.array([0, 0, 450.0, 0, 0, 0]), np.array([0.0, 0.085, 0.0]), np.eye(3), np.eye(3)),
        contact_drawing(right, np.array([0, 0, 450.0, 0, 0, 0]), np.array([0.0, -0.085, 0.0]), np.eye(3), np.eye(3)),
    ]
    outline, ground = support_polygon(feet)
    half_x, half_y = left.cop_half_size
    assert ground == 0.0 and np.allclose(outline[0], outline[-1]) and len(outline) == 5
    assert np.allclose(outline[:, :2].min(axis=0), [-half_x, -0.085 - half_y])
    assert np.allclose(outline[:, :2].max(axis=0), [half_x, 0.085 + half_y])
    assert support_polygon([]) is None


def test_plane_wrenches_are_rotated_to_the_world_and_points_to_their_contact_frame():
    foot = TALOS.effector("left_foot")
    tilted = np.array([[1, 0, 0], [0, 0, -1], [0, 1, 0]], float)  # local z along world -y
    wrench = np.array([10.0, 0.0, 400.0, 1.0, -2.0, 0.5])
    plane = contact_drawing(foot, wrench, np.zeros(3), tilted, np.eye(3))
    assert np.allclose(plane.force, tilted @ wrench[:3]) and np.allclose(plane.torque, tilted @ wrench[3:])
    assert plane.local[2] == 400.0 and plane.vertices.shape == (4, 3)
    friction, cop = contact_ratios(foot, wrench)
    half_x, half_y = foot.cop_half_size
    # Against the usable Coulomb cone (the safety factor times μ), on the tangential norm.
    assert friction == pytest.approx(10.0 / (foot.friction_safety * foot.friction * 400.0))
    assert cop == pytest.approx(max(2.0 / (half_x * 400.0), 1.0 / (half_y * 400.0)))
    hand = TALOS.effector("left_hand")
    wall = np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float)  # C: z = -x (the wall's normal)
    point = contact_drawing(hand, np.array([-50.0, 3.0, 0.0]), np.array([0.45, 0.3, 1.0]), np.eye(3), wall)
    assert point.local[2] == pytest.approx(50.0) and not np.any(point.torque)
    assert all(math.isnan(r) for r in contact_ratios(hand, np.zeros(3)))


def test_friction_pyramid_edges_lie_on_the_cone_behind_the_surface():
    frame = np.eye(3)
    strips = friction_pyramid(np.array([0.0, 0.0, 0.0]), frame, mu=0.5, height=0.1)
    assert len(strips) == 5 and strips[-1].shape == (5, 3)
    for edge in strips[:4]:
        direction = edge[1] - edge[0]
        assert direction[2] == pytest.approx(-0.1)  # drawn below the contact, away from the robot
        assert abs(direction[0]) == pytest.approx(0.5 * 0.1) and abs(direction[1]) == pytest.approx(0.5 * 0.1)


def test_contact_arrows_end_at_the_contacts_and_only_planes_have_torque_arrows():
    foot = contact_drawing(TALOS.effector("left_foot"), np.array([5.0, 0, 400.0, 1.0, -2.0, 0]),
                           np.array([0.0, 0.085, 0.0]), np.eye(3), np.eye(3))
    hand = contact_drawing(TALOS.effector("left_hand"), np.array([-50.0, 0.0, 0.0]), np.array([0.45, 0.3, 1.0]),
                           np.eye(3), np.array([[0, 0, -1], [0, 1, 0], [1, 0, 0]], float))
    forces, torques = contact_arrows([foot, hand])
    for contact, origin, vector in zip((foot, hand), forces.origins, forces.vectors):
        assert np.allclose(origin + vector, contact.position)  # arriving at the contact: pushed on by the world
        assert np.allclose(vector, contact.force * FORCE_SCALE)
    assert len(torques.vectors) == 1  # a point contact has no torque
    assert np.allclose(torques.origins[0] + torques.vectors[0], foot.position)
    assert np.allclose(torques.vectors[0], foot.torque * TORQUE_SCALE)
    assert len(friction_pyramids([foot, hand])) == 2 * 5


def test_balance_projects_the_com_on_the_lowest_support_point():
    feet = two_feet()
    raised = contact_drawing(TALOS.effector("left_hand"), np.array([0, 0, 10.0]), np.array([0.3, 0.0, 0.9]),
                             np.eye(3), np.eye(3))
    drawn = balance(np.array([0.01, 0.02, 0.9]), [*feet, raised])
    assert np.allclose(drawn.projection, [0.01, 0.02, 0.0])
    assert drawn.support is not None and np.allclose(drawn.support[0], drawn.support[-1])
    assert drawn.support[:, 0].max() == pytest.approx(0.3)  # the hand's point, projected, widens the polygon
    floating = balance(np.array([0.1, 0.2, 0.9]), [])
    assert floating.support is None and np.allclose(floating.projection, [0.1, 0.2, 0.0])


def test_local_wrench_turns_a_point_force_into_its_contact_frame():
    foot, hand = TALOS.effector("left_foot"), TALOS.effector("left_hand")
    wall = np.array([0.0, -np.sqrt(0.5), 0.0, np.sqrt(0.5)])  # xyzw, -90 degrees about y: C's z along world -x
    plane = EffectorReference("left_foot", ContactPhase.ENABLED, np.array([1.0, 2, 300, 0, 0, 0]), np.zeros(3),
                              np.array([0, 0, 0, 1.0]))
    assert np.allclose(local_wrench(foot, plane), plane.wrench)
    point = EffectorReference("left_hand", ContactPhase.ENABLED, np.array([-50.0, 3.0, 0.0]), np.zeros(3),
                              np.array([0, 0, 0, 1.0]), wall)
    assert local_wrench(hand, point)[2] == pytest.approx(50.0)  # the wall pushes along its normal
    free = EffectorReference("left_hand", ContactPhase.DISABLED, np.zeros(3), np.zeros(3), np.array([0, 0, 0, 1.0]))
    assert not np.any(local_wrench(hand, free))


def test_loaded_contacts_and_measured_arrows_at_the_effector_frames():
    robot = TALOS.robot(with_visuals=True)
    kinematics = Kinematics(robot, TALOS.effectors)
    kinematics.update(robot.q_default)
    translations, rotations = kinematics.geometry_poses()
    assert len(translations) == len(rotations) == len(robot.visual_model.geometryObjects)
    identity = np.array([0, 0, 0, 1.0])
    weight = robot.mass * 9.81 / 2
    references = [
        EffectorReference("left_foot", ContactPhase.ENABLED, np.array([0, 0, weight, 0, 0, 0]), np.zeros(3), identity),
        EffectorReference("right_foot", ContactPhase.ENABLED, np.array([0, 0, weight, 0, 0, 0]), np.zeros(3), identity),
        EffectorReference("left_hand", ContactPhase.DISABLED, np.zeros(3), np.zeros(3), identity),
    ]
    contacts = loaded_contacts(kinematics, TALOS, references)
    assert [c.name for c in contacts] == ["left_foot", "right_foot"]  # the free hand is not drawn
    for contact in contacts:
        position, rotation = kinematics.frame(contact.name)
        assert np.allclose(contact.position, position) and np.allclose(contact.frame, rotation)
    # Standing in the default posture: the CoM over the support polygon of the two soles.
    drawn = balance(kinematics.com, contacts)
    edges, to_com = np.diff(drawn.support[:, :2], axis=0), drawn.projection[:2] - drawn.support[:-1, :2]
    assert np.all(edges[:, 0] * to_com[:, 1] - edges[:, 1] * to_com[:, 0] > 0)

    force = np.array([10.0, 0.0, 0.0, 0.0, 0.0, 0.0])
    arrows = measured_wrench_arrows(kinematics, {"left_hand": (True, force), "right_hand": (False, force)})
    for name, local, origin, vector in zip(("left_hand", "right_hand"), (True, False), arrows.origins, arrows.vectors):
        position, rotation = kinematics.frame(name)
        assert np.allclose(origin + vector, position)
        assert np.allclose(vector, (rotation @ force[:3] if local else force[:3]) * FORCE_SCALE)
