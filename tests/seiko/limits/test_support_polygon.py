"""SupportPolygonLimit: the CoM slows down into its margin inside the support polygon."""

import numpy as np
import pytest

from seiko.limits import SupportPolygonLimit
from seiko.support import support_points, support_polygon


def test_a_step_covers_at_most_a_tenth_of_the_room_left(moving):
    seiko, lin = moving.seiko, moving.seiko.linearization
    polygon = support_polygon(support_points([c.support_pose() for c in seiko.contacts]))
    limit = SupportPolygonLimit(polygon, margin=0.01, gain=0.1)
    rows = limit.rows(lin.variables)
    G, lower, upper = np.zeros((rows, lin.variables.n)), np.zeros(rows), np.zeros(rows)
    limit.matrix(lin, G)
    limit.bounds(lin, lower, upper)
    room = polygon.b - 0.01 - polygon.A @ lin.com[:2]
    assert np.allclose(upper * lin.dt, 0.1 * np.maximum(room, 0.0)) and np.all(np.isinf(lower))
    # The rows are the CoM velocity along each edge's outward normal.
    v = np.random.default_rng(3).normal(size=seiko.nv)
    x = np.concatenate((v, np.zeros(lin.variables.n - seiko.nv)))
    assert G @ x == pytest.approx(polygon.A @ (lin.com_jacobian[:2] @ v))


def test_while_a_foot_unloads_both_polygons_are_kept(moving):
    names = [entry.block.name for entry in moving.seiko.layout.inequalities]
    assert "support" in names and "remaining_support" in names
