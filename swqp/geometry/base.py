"""The obstacle interface every convex primitive implements.

An obstacle is an immutable value: a convex set in R^n (n = 2 or 3) with an optional
constant velocity and name. Its queries are vectorised over points or directions and
all run on the compiled kernels of :mod:`swqp.geometry` (a shape answers
them as a one-row :class:`~swqp.geometry.table.ShapeTable`, exactly as a row of a
whole scene's table does):

* :meth:`Obstacle.signed_distance` / :meth:`Obstacle.normal`: Euclidean signed
  distance (negative inside) and its gradient, the outward unit normal;
* :meth:`Obstacle.support` / :meth:`Obstacle.support_point`: the support function
  h(u) = max_{y in O} u.y and a point attaining it;
* :meth:`Obstacle.segment_distance`: the distance to segments, for link capsules;
* :meth:`Obstacle.radial` / :meth:`Obstacle.gamma`: the star-shaped view from the
  centre that the modulation uses;
* :meth:`Obstacle.ray_hits`: whether rays meet the set.

``inflated(margin)`` returns a shape of the same kind that contains the shape grown by
the ball of radius ``margin`` (exactly that for spheres and capsules, the smallest
box or cylinder around it for those, an enclosing ellipsoid for ellipsoids). Inside
swqp, growth is the exact Minkowski sum (a table row's margin).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from swqp._validation import (
    MAX_COORDINATE_M,
    MAX_SPEED_MPS,
    as_points,
    as_positive,
    as_rotation,
    as_vector,
)
from swqp.errors import InvalidInputError, InvalidObstacleError
from swqp.geometry.table import Row, ShapeTable, embed_point

_ONE = np.zeros(1, dtype=np.int64)


@dataclass(frozen=True)
class SegmentDistance:
    """Distances between ``m`` segments and one set.

    Attributes:
        distance: (m,) signed distance, m; negative when the segment penetrates.
        t: (m,) parameter in [0, 1] of the witness point p0 + t (p1 - p0).
        normal: (m, n) unit normal at the witness point, pointing away from the set.
    """

    distance: np.ndarray
    t: np.ndarray
    normal: np.ndarray


class Obstacle(abc.ABC):
    """A convex obstacle in 2-D or 3-D. Subclasses are immutable values.

    Attributes:
        center: (n,) centre, m; the reference point of the shape seen as a star.
        velocity: (n,) constant linear velocity, m/s (zeros when static).
        name: an optional name (e.g. the object id of a planning scene), or ``None``.
    """

    center: np.ndarray
    velocity: np.ndarray
    name: str | None

    # ------------------------------------------------------------------ basics
    @property
    def dim(self) -> int:
        """Dimension n of the space (2 or 3)."""
        return int(self.center.shape[0])

    @property
    def reference_point(self) -> np.ndarray:
        """(n,) point the set is star-shaped about (the centre)."""
        return self.center

    @property
    def is_moving(self) -> bool:
        """True when the velocity is non-zero."""
        return bool(self.velocity.any())

    @property
    @abc.abstractmethod
    def bounding_radius(self) -> float:
        """Radius of a ball about :attr:`center` that contains the set, m."""

    @abc.abstractmethod
    def inflated(self, margin: float) -> Obstacle:
        """The same kind of shape, containing this one grown by ``margin`` m."""

    @abc.abstractmethod
    def _make_row(self) -> Row:
        """The shape's row of a :class:`~swqp.geometry.table.ShapeTable`."""

    def moved_to(self, center: object, velocity: object = None) -> Obstacle:
        """A copy with another centre (and velocity, if given)."""
        return _moved(self, center, velocity)

    def translated(self, offset: np.ndarray) -> Obstacle:
        """A copy moved by ``offset`` (n,), m."""
        return self.moved_to(self.center + np.asarray(offset, dtype=float))

    def predicted(self, dt: float) -> Obstacle:
        """Where the obstacle is after ``dt`` seconds at constant velocity."""
        return self.moved_to(self.center + self.velocity * dt)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError(f"{type(self).__name__} is immutable; use moved_to() or inflated()")

    @property
    def _row(self) -> Row:
        row = self.__dict__.get("_row_cache")
        if row is None:
            row = self._make_row()
            object.__setattr__(self, "_row_cache", row)
        return row

    @property
    def _table(self) -> ShapeTable:
        table = self.__dict__.get("_table_cache")
        if table is None:
            table = ShapeTable([self])
            object.__setattr__(self, "_table_cache", table)
        return table

    def __getstate__(self) -> dict:
        # the fields; not the cached row and table (rebuilt on demand)
        return {name: getattr(self, name) for name in type(self).__slots__}

    def __setstate__(self, state: dict) -> None:
        for key, value in state.items():
            object.__setattr__(self, key, value)

    # ----------------------------------------------------------------- queries
    def _points(self, points: object, name: str = "points") -> np.ndarray:
        return embed_point(as_points(points, name, self.dim))

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed Euclidean distance, m, of (m, n) points; negative inside."""
        return self._table.point_distance(_ONE, self._points(points))[0][0]

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Alias of :meth:`signed_distance` (the star-shaped protocol's name)."""
        return self.signed_distance(points)

    def normal(self, points: np.ndarray) -> np.ndarray:
        """(m, n) outward unit normal: the gradient of the signed distance."""
        return self._table.point_distance(_ONE, self._points(points))[1][0][:, : self.dim]

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points in the closed set."""
        return self.signed_distance(points) <= 0.0

    def support(self, directions: np.ndarray) -> np.ndarray:
        """Support function h(u) = max_{y in O} u.y of (m, n) directions ``u``."""
        return self._table.support(_ONE, self._points(directions, "directions"))[0]

    def support_point(self, directions: np.ndarray) -> np.ndarray:
        """(m, n) a point of the set attaining :meth:`support`."""
        u = self._points(directions, "directions")
        from swqp.geometry._support import support_point  # noqa: PLC0415

        shape = self._row.shape()
        return np.array([support_point(shape, d) for d in u]).reshape(-1, 3)[:, : self.dim]

    def segment_distance(self, p0: np.ndarray, p1: np.ndarray) -> SegmentDistance:
        """Signed distance from each of m segments [p0, p1] (m, n) to the set."""
        a = self._points(p0, "p0")
        b = self._points(p1, "p1")
        if a.shape != b.shape:
            raise InvalidInputError(f"p0 and p1 must have the same shape, got {a.shape}, {b.shape}")
        d, t, n = self._table.segment_distance(np.zeros(a.shape[0], dtype=np.int64), a, b)
        return SegmentDistance(d, t, n[:, : self.dim])

    def ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(m,) whether the rays from ``origin`` (n,) along (m, n) ``directions`` meet the set
        (closed): the segment from the origin as far as the set reaches is within 0 of it."""
        o = embed_point(as_vector(origin, "origin", self.dim))
        u = self._points(directions, "directions")
        norm = np.linalg.norm(u, axis=1)
        length = float(np.linalg.norm(o - embed_point(self.center))) + self.bounding_radius
        unit = u / np.where(norm > 0.0, norm, 1.0)[:, None]
        starts = np.broadcast_to(o, u.shape).copy()
        d, _, _ = self._table.segment_distance(
            np.zeros(u.shape[0], dtype=np.int64), starts, starts + (length + 1.0) * unit
        )
        return d <= 1e-12

    def radial(self, directions: np.ndarray) -> np.ndarray:
        """(m,) distance from the centre to the boundary along (m, n) directions."""
        u = self._points(directions, "directions")
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        origins = np.broadcast_to(embed_point(self.center), u.shape).copy()
        return self._table.ray_exit(np.zeros(u.shape[0], dtype=np.int64), origins, u)

    def gamma(self, points: np.ndarray) -> np.ndarray:
        r"""Huber's distance function :math:`\Gamma(x) = \|x - c\| / \rho(u)`.

        Γ = 1 on the boundary, < 1 inside, > 1 outside; ρ is the radial function from
        the centre. A point at the centre gives Γ = 0.
        """
        p = self._points(points)
        rel = p - embed_point(self.center)
        norm = np.linalg.norm(rel, axis=1)
        safe = np.where(norm > 0.0, norm, 1.0)
        u = rel / safe[:, None]
        u[norm <= 0.0] = (1.0, 0.0, 0.0)
        origins = np.broadcast_to(embed_point(self.center), u.shape).copy()
        rho = self._table.ray_exit(np.zeros(u.shape[0], dtype=np.int64), origins, u)
        return np.where(norm > 0.0, norm / rho, 0.0)


# ----------------------------------------------------------------- helpers
def _pose(
    kind: str, center: object, velocity: object, dims: tuple[int, ...] = (2, 3)
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a shape's centre and velocity; bad input raises :class:`InvalidObstacleError`.

    Returns read-only copies (centre, velocity): the caller's arrays stay writable.
    """
    try:
        c = np.array(as_vector(center, f"{kind} center", bound=MAX_COORDINATE_M))
        if c.shape[0] not in dims:
            allowed = " or ".join(str(d) for d in dims)
            raise InvalidObstacleError(
                f"{kind} center must have {allowed} coordinates, got {c.shape[0]}"
            )
        v = (
            np.zeros_like(c)
            if velocity is None
            else np.array(as_vector(velocity, f"{kind} velocity", c.shape[0], bound=MAX_SPEED_MPS))
        )
    except InvalidObstacleError:
        raise
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc
    c.setflags(write=False)
    v.setflags(write=False)
    return c, v


def _obstacle_frame(
    kind: str,
    center: object,
    rotation: object,
    velocity: object,
    dims: tuple[int, ...] = (2, 3),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate centre, rotation and velocity; read-only (centre, rotation, velocity)."""
    c, v = _pose(kind, center, velocity, dims)
    try:
        rot = as_rotation(rotation, c.shape[0], f"{kind} rotation")
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc
    rot = np.array(rot, dtype=float)
    rot.setflags(write=False)
    return c, rot, v


def _name(kind: str, name: object) -> str | None:
    if name is None or isinstance(name, str):
        return name
    raise InvalidObstacleError(f"{kind} name must be a string or None, got {name!r}")


def _moved(obstacle: Obstacle, center: object, velocity: object) -> Obstacle:
    """``obstacle`` at another centre, with ``velocity`` (its own if ``None``).

    Only the new centre and velocity are validated; the shape's other fields are
    shared (already validated), so that a moving obstacle re-made every tick does not
    check its rotation again.
    """
    kind = type(obstacle).__name__
    vel = obstacle.velocity if velocity is None else velocity
    c, v = _pose(kind, center, vel, (obstacle.dim,))
    fields = {name: getattr(obstacle, name) for name in type(obstacle).__slots__}
    fields["center"], fields["velocity"] = c, v
    out = _rebuilt(type(obstacle), **fields)
    row = obstacle._row  # the same body, another centre: the body's arrays are shared
    moved = Row(row.kind, embed_point(c), row.rotation, row.size, row.verts, row.faces)
    moved._body = row._body
    object.__setattr__(out, "_row_cache", moved)
    return out  # type: ignore[return-value]


def _rebuilt(cls: type, **fields: object) -> object:
    """An instance of ``cls`` with the given, already validated, read-only fields."""
    out = object.__new__(cls)
    for name, value in fields.items():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
        object.__setattr__(out, name, value)
    return out


def _positive_sizes(kind: str, name: str, value: object, size: int) -> np.ndarray:
    """Validate a (size,) array of lengths, m, all finite and > 0; read-only copy."""
    try:
        arr = np.array(as_vector(value, f"{kind} {name}", size, MAX_COORDINATE_M), dtype=float)
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc
    if np.any(arr <= 0.0):
        raise InvalidObstacleError(f"{kind} {name} must all be > 0, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _positive_scalar(kind: str, name: str, value: object, allow_zero: bool = False) -> float:
    """Validate a finite length, m, > 0 (or >= 0 with ``allow_zero``)."""
    try:
        return as_positive(value, f"{kind} {name}", allow_zero, MAX_COORDINATE_M)
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc


def _margin(kind: str, margin: object) -> float:
    """Validate an inflation margin, m, finite and >= 0."""
    return _positive_scalar(kind, "inflation margin", margin, allow_zero=True)
