"""The support of a robot standing on its contacts, and how far its centre of mass is from tipping.

The *support points* of a set of contacts are the corners of each plane contact's CoP rectangle
and each point contact's position (world). On *flat ground* — every contact normal within
``FLAT_TOLERANCE`` of the world's +z — static equilibrium puts the vertical projection of the
centre of mass at the normal-force-weighted mean of the centres of pressure, so it lies in the
*support polygon*, the convex hull of the support points' (x, y). Its *margin* is the signed
distance from the CoM projection to the nearest edge of the polygon (m, positive inside)::

    polygon = { c : A c <= b },  A's rows unit outward edge normals;  margin(c) = min(b − A c)

A margin near zero is a robot on the edge of tipping; a support whose polygon holds no disc of
radius ``margin`` (its *inradius* is smaller: two feet, a line, a point) cannot hold the CoM with
any margin at all, and the slightest push tips it over. Off flat ground (a hand on a wall) the
polygon says nothing about balance; a support then only needs three non-collinear points.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from seiko.preset import EffectorSpec

FLAT_TOLERANCE = math.radians(3.0)  # rad between a contact normal and the vertical
COLLINEAR_TOLERANCE = 0.01  # m: points within this of a line are on that line


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon ``{c : A c <= b}`` in the horizontal plane, vertices counter-clockwise."""

    vertices: np.ndarray  # k x 2
    A: np.ndarray  # k x 2, unit outward normals of the edges (vertex i to i + 1)
    b: np.ndarray  # k
    _edges: tuple = field(init=False, repr=False, compare=False)  # (b_i, a_ix, a_iy) as floats

    def __post_init__(self) -> None:
        object.__setattr__(self, "_edges", tuple((b, ax, ay) for b, (ax, ay) in zip(self.b.tolist(), self.A.tolist())))

    def rooms(self, point: np.ndarray, margin: float = 0.0) -> list[float]:
        """``b_i − margin − a_iᵀ point`` for every edge (m): how far ``point`` may still move
        toward each edge before it is ``margin`` from it (floats, like ``margin``)."""
        x, y = float(point[0]), float(point[1])
        return [b - margin - (ax * x + ay * y) for b, ax, ay in self._edges]

    def margin(self, point: np.ndarray) -> float:
        """Signed distance (m) from ``point`` (x, y) to the nearest edge; positive inside."""
        if not self._edges:
            return -math.inf
        # In floats: the feasibility check asks it every tick, of a polygon of a few edges.
        return min(self.rooms(point))

    def inradius(self) -> float:
        """The largest margin any point can have (m): the radius of the largest inscribed disc.

        The optimum of ``max r s.t. A c + r <= b`` sits where three edges are active; the
        polygons here have few edges, so every triple is tried.
        """
        k = len(self.b)
        if k < 3:
            return 0.0
        best = 0.0
        rows = np.hstack((self.A, np.ones((k, 1))))
        for triple in itertools.combinations(range(k), 3):
            system = rows[list(triple)]
            if abs(np.linalg.det(system)) < 1e-12:
                continue
            solution = np.linalg.solve(system, self.b[list(triple)])
            if solution[2] > best and np.all(rows @ solution <= self.b + 1e-9):
                best = float(solution[2])
        return best

    def nearest_inside(self, point: np.ndarray, margin: float) -> np.ndarray:
        """The point of the polygon shrunk by ``margin`` closest to ``point`` (x, y), found by
        projecting onto the violated edges in turn (exact for the one- and two-edge cases that
        a convex polygon gives); ``point`` itself when it is already inside."""
        target = np.array(point[:2], dtype=float)
        for _ in range(len(self.b) + 1):
            excess = self.A @ target - (self.b - margin)
            worst = int(np.argmax(excess))
            if excess[worst] <= 1e-12:
                break
            target = target - excess[worst] * self.A[worst]
        return target


def support_points(contacts: list[tuple[EffectorSpec, np.ndarray, np.ndarray]]) -> np.ndarray:
    """World support points (n x 3) of contacts given as ``(spec, position, rotation)``:
    the CoP rectangle's corners of a plane (``rotation`` its frame), a point's position."""
    points = []
    for spec, position, rotation in contacts:
        if spec.is_plane:
            half_x, half_y = spec.cop_half_size
            for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1)):
                points.append(position + rotation @ np.array([sx * half_x, sy * half_y, 0.0]))
        else:
            points.append(np.asarray(position, dtype=float))
    return np.array(points).reshape(-1, 3)


def is_flat(normals: list[np.ndarray]) -> bool:
    """Whether every contact normal (world, unit) points up within ``FLAT_TOLERANCE``."""
    return bool(normals) and all(float(n[2]) >= math.cos(FLAT_TOLERANCE) for n in normals)


def spans_a_plane(points: np.ndarray) -> bool:
    """Whether the points include three that are not on one line (3D, ``COLLINEAR_TOLERANCE``)."""
    if len(points) < 3:
        return False
    centred = points - points.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    return bool(singular[1] / math.sqrt(len(points)) > COLLINEAR_TOLERANCE / 2.0)


def support_polygon(points: np.ndarray) -> SupportPolygon:
    """The convex hull of the points' (x, y) (Andrew's monotone chain, collinear points dropped).
    Fewer than three hull vertices give a polygon with no interior (every margin negative)."""
    xy = sorted({(round(float(p[0]), 9), round(float(p[1]), 9)) for p in points})
    if len(xy) < 3:
        return _polygon(np.array(xy, dtype=float).reshape(-1, 2))

    def cross(o, a, b) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list = []
    for p in xy:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-12:
            lower.pop()
        lower.append(p)
    upper: list = []
    for p in reversed(xy):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-12:
            upper.pop()
        upper.append(p)
    return _polygon(np.array(lower[:-1] + upper[:-1], dtype=float))


def _polygon(vertices: np.ndarray) -> SupportPolygon:
    k = len(vertices)
    if k < 3:
        # A segment or a point: no interior. Its two sides as opposite half-planes make every
        # margin <= 0, so a CoM "on the line" is never counted as supported.
        if k == 2:
            direction = vertices[1] - vertices[0]
            normal = np.array([direction[1], -direction[0]]) / max(np.linalg.norm(direction), 1e-12)
            A = np.vstack((normal, -normal))
            b = A @ vertices[0]
            return SupportPolygon(vertices, A, b)
        return SupportPolygon(vertices, np.zeros((0, 2)), np.zeros(0))
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.column_stack((edges[:, 1], -edges[:, 0]))  # outward for counter-clockwise
    normals /= np.linalg.norm(normals, axis=1)[:, None]
    return SupportPolygon(vertices, normals, np.einsum("ij,ij->i", normals, vertices))


def support_problem(
    contacts: list[tuple[EffectorSpec, np.ndarray, np.ndarray]], normals: list[np.ndarray], margin: float
) -> str | None:
    """Why these contacts cannot hold a robot up (None if they can): no three non-collinear
    support points, or, on flat ground, no room for the CoM ``margin`` (m) in their polygon."""
    points = support_points(contacts)
    names = ", ".join(spec.name for spec, _, _ in contacts) or "nothing"
    if not spans_a_plane(points):
        return f"the robot would stand on a line or a point ({names})"
    if is_flat(normals):
        radius = support_polygon(points).inradius()
        if radius < margin:
            return (
                f"the support polygon of {names} leaves the centre of mass {radius * 1e3:.0f} mm of room, "
                f"less than the {margin * 1e3:.0f} mm margin"
            )
    return None
