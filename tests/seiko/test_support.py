"""Support polygons, the CoM margin in them, and the supports a robot cannot stand on."""

from __future__ import annotations

import math

import numpy as np
import pytest

from seiko.preset import EffectorSpec
from seiko.support import (
    is_flat,
    spans_a_plane,
    support_points,
    support_polygon,
    support_problem,
)

UP = np.eye(3)
FOOT = EffectorSpec("foot", "frame", "point")
SOLE = EffectorSpec("sole", "frame", "plane", cop_half_size=(0.04, 0.03))


def points(*xy) -> np.ndarray:
    return np.array([[x, y, 0.0] for x, y in xy])


def test_the_polygon_is_the_convex_hull_and_margins_are_distances_to_its_edges():
    square = support_polygon(points((0, 0), (1, 0), (1, 1), (0, 1), (0.5, 0.5), (0.5, 0)))
    assert len(square.vertices) == 4  # the inner and the collinear points are dropped
    assert square.margin(np.array([0.5, 0.5])) == pytest.approx(0.5)
    assert square.margin(np.array([0.9, 0.5])) == pytest.approx(0.1)
    assert square.margin(np.array([1.2, 0.5])) == pytest.approx(-0.2)  # outside: negative
    assert square.inradius() == pytest.approx(0.5)
    triangle = support_polygon(points((0, 0), (3, 0), (0, 4)))
    assert triangle.inradius() == pytest.approx(1.0)  # 2 · area / perimeter = 12 / 12


def test_the_rooms_are_the_distances_left_to_each_edge_less_the_margin():
    square = support_polygon(points((0, 0), (1, 0), (1, 1), (0, 1)))
    rooms = square.rooms(np.array([0.9, 0.25]), margin=0.05)
    assert sorted(rooms) == pytest.approx(sorted([0.1 - 0.05, 0.9 - 0.05, 0.25 - 0.05, 0.75 - 0.05]))
    assert min(rooms) == pytest.approx(square.margin(np.array([0.9, 0.25])) - 0.05)
    assert all(math.isnan(room) for room in square.rooms(np.array([math.nan, 0.5])))


def test_nearest_inside_projects_onto_the_shrunk_polygon():
    square = support_polygon(points((0, 0), (1, 0), (1, 1), (0, 1)))
    assert np.allclose(square.nearest_inside(np.array([0.5, 0.5]), 0.1), [0.5, 0.5])  # already inside
    assert np.allclose(square.nearest_inside(np.array([2.0, 0.5]), 0.1), [0.9, 0.5])  # one edge
    assert np.allclose(square.nearest_inside(np.array([2.0, 2.0]), 0.1), [0.9, 0.9])  # a corner
    assert square.margin(square.nearest_inside(np.array([-3.0, 0.2]), 0.25)) == pytest.approx(0.25)


def test_a_line_or_a_point_has_no_interior():
    line = support_polygon(points((0, 0), (1, 1)))
    assert line.margin(np.array([0.5, 0.5])) <= 0.0 and line.inradius() == 0.0
    assert support_polygon(points((0.3, 0.3))).margin(np.array([0.3, 0.3])) == -math.inf
    assert not spans_a_plane(points((0, 0), (1, 1), (2, 2.0001)))
    assert spans_a_plane(points((0, 0), (1, 1), (2, 1)))


def test_plane_contacts_support_by_the_corners_of_their_cop_rectangle():
    corners = support_points([(SOLE, np.array([1.0, 2.0, 0.0]), UP)])
    assert corners.shape == (4, 3)
    assert np.allclose(np.sort(corners[:, 0]), [0.96, 0.96, 1.04, 1.04])
    assert support_polygon(corners).inradius() == pytest.approx(0.03)


def test_flat_ground_means_every_normal_points_up():
    tilted = np.array([0.0, math.sin(0.1), math.cos(0.1)])
    assert is_flat([UP[:, 2], UP[:, 2]]) and not is_flat([UP[:, 2], tilted]) and not is_flat([])


def test_two_feet_are_refused_three_accepted_and_one_sole_is_enough():
    def problem(*contacts, margin=0.02):
        return support_problem(list(contacts), [rotation[:, 2] for _, _, rotation in contacts], margin)

    left_side = [(FOOT, np.array([0.2, 0.15, 0.0]), UP), (FOOT, np.array([-0.2, 0.15, 0.0]), UP)]
    diagonal = [(FOOT, np.array([0.2, 0.15, 0.0]), UP), (FOOT, np.array([-0.2, -0.15, 0.0]), UP)]
    assert "line" in problem(*left_side) and "line" in problem(*diagonal)
    assert problem(*left_side, (FOOT, np.array([0.2, -0.15, 0.0]), UP)) is None
    assert problem((SOLE, np.zeros(3), UP), margin=0.01) is None
    # A sole too small for the margin: no room for the CoM.
    assert "room" in problem((SOLE, np.zeros(3), UP), margin=0.05)
    # Off flat ground only the three points count: two feet and a hand on a wall.
    wall = np.array([[0.0, 0.0, -1.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
    assert problem(*left_side, (FOOT, np.array([0.4, 0.0, 1.0]), wall), margin=0.5) is None
