"""Convex polytope (a convex polygon in 2-D), given by its vertices."""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError

from swqp._validation import MAX_COORDINATE_M, as_points
from swqp.errors import InvalidInputError, InvalidObstacleError
from swqp.geometry._kinds import POLYTOPE
from swqp.geometry.base import Obstacle, _margin, _name, _pose, _rebuilt
from swqp.geometry.table import Row, embed_point

_EYE = np.eye(3)


class Polytope(Obstacle):
    """The convex hull of a set of points: a convex polytope (a polygon in 2-D).

    Its support function is exact (the largest ``u . v`` over its vertices); its signed
    distance is exact inside (from the facets) and outside (GJK on the vertices).

    Args:
        vertices: (m, n) points, m, n in {2, 3}; their convex hull is the polytope
            (points inside it are dropped). It must have a non-empty interior.
        velocity: (n,) constant velocity, m/s; ``None`` for a static polytope.
        name: optional name.

    Attributes:
        vertices: (k, n) the hull's vertices, world frame, m.
        center: (n,) the mean of the vertices, m (inside the polytope).
    """

    __slots__ = ("center", "vertices", "velocity", "name", "_facets")

    vertices: np.ndarray

    def __init__(self, vertices: object, velocity: object = None, name: str | None = None) -> None:
        try:
            pts = as_points(vertices, "Polytope vertices", np.shape(vertices)[-1])
        except (InvalidInputError, IndexError) as exc:
            raise InvalidObstacleError(str(exc)) from exc
        dim = pts.shape[1]
        if dim not in (2, 3):
            raise InvalidObstacleError(f"Polytope vertices must be 2-D or 3-D, got {dim}-D")
        if np.abs(pts).max(initial=0.0) > MAX_COORDINATE_M:
            raise InvalidObstacleError(
                f"Polytope vertices must lie within +-{MAX_COORDINATE_M:g} m"
            )
        try:
            hull = ConvexHull(pts)
        except (QhullError, ValueError) as exc:
            raise InvalidObstacleError(
                f"Polytope vertices must span a {dim}-D volume ({len(pts)} points given): {exc}"
            ) from exc
        verts = np.array(pts[hull.vertices], dtype=float)
        c, v = _pose("Polytope", verts.mean(axis=0), velocity, (dim,))
        # unit outward facet normals a and offsets b, a . (y - c) <= b
        a = hull.equations[:, :dim]
        b = -hull.equations[:, dim] - a @ c
        facets = np.zeros((a.shape[0], 4))
        facets[:, :dim] = a
        facets[:, 3] = b
        verts.setflags(write=False)
        facets.setflags(write=False)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "vertices", verts)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "name", _name("Polytope", name))
        object.__setattr__(self, "_facets", facets)

    def __repr__(self) -> str:
        return (
            f"Polytope({self.vertices.shape[0]} vertices, center={self.center.round(4).tolist()})"
        )

    @property
    def facets(self) -> tuple[np.ndarray, np.ndarray]:
        """(F, n) unit outward facet normals and (F,) offsets: ``a . y <= b``, world frame."""
        a = self._facets[:, : self.dim]
        return a, self._facets[:, 3] + a @ self.center

    @property
    def bounding_radius(self) -> float:
        return float(np.linalg.norm(self.vertices - self.center, axis=1).max())

    def moved_to(self, center: object, velocity: object = None) -> Polytope:
        c, v = _pose(
            "Polytope", center, self.velocity if velocity is None else velocity, (self.dim,)
        )
        verts = self.vertices - self.center + c
        return _rebuilt(  # type: ignore[return-value]
            Polytope, center=c, vertices=verts, velocity=v, name=self.name, _facets=self._facets
        )

    def inflated(self, margin: float) -> Polytope:
        """The polytope of the facets pushed out by ``margin``: it contains this one grown
        by the ball of radius ``margin`` (whose edges and corners are rounded)."""
        m = _margin("Polytope", margin)
        if m == 0.0:
            return self
        a, b = self.facets
        halfspaces = np.hstack([a, -(b + m)[:, None]])
        try:
            grown = HalfspaceIntersection(halfspaces, self.center).intersections
        except QhullError as exc:  # pragma: no cover - the centre is strictly inside
            raise InvalidObstacleError(f"cannot inflate {self!r}: {exc}") from exc
        return Polytope(grown, self.velocity, self.name)

    def _make_row(self) -> Row:
        verts = np.zeros((self.vertices.shape[0], 3))
        verts[:, : self.dim] = self.vertices - self.center
        return Row(POLYTOPE, embed_point(self.center), _EYE, np.zeros(3), verts, self._facets)
