"""A table of shapes, one row per obstacle, in the layout the compiled queries take.

Every query of every shape goes through the compiled kernels
(:mod:`swqp.geometry._table_kernels`) on rows of a :class:`ShapeTable`: an obstacle's
own methods use a table of one row, the star world, the modulation and the QP rows a
table of the whole scene. A row holds the
shape (kind, centre, rotation, sizes, a polytope's vertices and facets) and a
``margin``: the row stands for the shape grown by the ball of that radius, exactly.

2-D shapes are rows of 3-D shapes queried in the plane z = 0: a circle is a sphere, a
rectangle a box and an ellipse an ellipsoid whose z extent is twice their largest
in-plane one (so that no point of the plane is nearer to their top or bottom than to
their in-plane boundary), a polygon a prism without top or bottom; the queries' z
components are then zero.
"""

from __future__ import annotations

from collections.abc import Sequence
from operator import attrgetter

import numpy as np

from swqp.geometry import _table_kernels as k

_NO_VERTS = np.zeros((0, 3))
_NO_ROWS = np.zeros(0, dtype=np.int64)
_NO_ROWS.setflags(write=False)
#: the axes and their opposites, the directions of a row's bounding box
_AXES = np.concatenate([-np.eye(3), np.eye(3)])
_NO_FACES = np.zeros((0, 4))
#: the tuple ``ShapeTable.arrays`` of a table's attributes
_ARRAYS = attrgetter(*k.TableArrays._fields)


class ShapeTable:
    """Rows of shapes grown by margins (module docstring).

    Attributes:
        kind: (N,) kind codes of :mod:`swqp.geometry._kinds`.
        center: (N, 3) centres, m.
        rotation: (N, 3, 3) rotations, body axes as columns.
        size: (N, 3) sizes of the kind (radius, half extents, ...), m.
        vert_start, verts: polytope vertices in the body frame, rows
            ``verts[vert_start[i]:vert_start[i + 1]]``, m.
        face_start, faces: polytope facets ``(a, b)``, ``a . z <= b`` in the body
            frame, rows ``faces[face_start[i]:face_start[i + 1]]``.
        margin: (N,) growth of each row, m.
        bound: (N,) radius of a ball about the centre holding the grown shape, m.
        box: (N, 2, 3) the grown shape's axis-aligned bounding box, lowest and highest
            corner, m (from the support on the axes).
        velocity: (N, 3) m/s.
        dim: 2 or 3, the dimension of the obstacles the table was made of.
        arrays: the table as the compiled queries take it, one tuple of the arrays
            above in the order of :class:`~swqp.geometry._table_kernels.TableArrays`.
    """

    __slots__ = (*k.TableArrays._fields, "velocity", "dim", "arrays")

    def __init__(self, obstacles: Sequence, margin: float | np.ndarray = 0.0) -> None:
        n = len(obstacles)
        self.dim = int(obstacles[0].dim) if n else 3
        rows = [o._row for o in obstacles]
        self.kind = np.array([r.kind for r in rows], dtype=np.int64)
        self.center = np.array([r.center for r in rows], dtype=float).reshape(n, 3)
        self.rotation = np.array([r.rotation for r in rows], dtype=float).reshape(n, 3, 3)
        self.size = np.array([r.size for r in rows], dtype=float).reshape(n, 3)
        self.velocity = np.zeros((n, 3))
        if n:
            self.velocity[:, : self.dim] = [o.velocity for o in obstacles]
        self.margin = np.broadcast_to(np.asarray(margin, dtype=float), (n,)).copy()
        self.bound = np.array([o.bounding_radius for o in obstacles], dtype=float) + self.margin
        counts = [r.verts.shape[0] for r in rows]
        if any(counts):
            self.vert_start = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
            self.verts = np.concatenate([r.verts for r in rows])
            self.face_start = np.concatenate(
                [[0], np.cumsum([r.faces.shape[0] for r in rows])]
            ).astype(np.int64)
            self.faces = np.concatenate([r.faces for r in rows])
        else:
            self.vert_start = self.face_start = np.zeros(n + 1, dtype=np.int64)
            self.verts, self.faces = _NO_VERTS, _NO_FACES
        self.box = np.zeros((n, 2, 3))
        self.arrays = _ARRAYS(self)
        if n:  # the box from the support on the axes, into the array the tuple holds
            h = self.support(np.arange(n), _AXES)
            self.box[:, 0], self.box[:, 1] = -h[:, :3], h[:, 3:]

    def __len__(self) -> int:
        return int(self.kind.shape[0])

    def with_margin(self, margin: float | np.ndarray) -> ShapeTable:
        """The same shapes grown by ``margin`` (scalar or (N,)) instead."""
        out = object.__new__(ShapeTable)
        for name in self.__slots__:
            setattr(out, name, getattr(self, name))
        out.margin = np.broadcast_to(np.asarray(margin, dtype=float), (len(self),)).copy()
        out.bound = self.bound - self.margin + out.margin
        grow = (out.margin - self.margin)[:, None]
        out.box = np.stack([self.box[:, 0] - grow, self.box[:, 1] + grow], axis=1)
        out.arrays = _ARRAYS(out)
        return out

    def moved(self, before: Sequence, after: Sequence) -> tuple[ShapeTable, np.ndarray] | None:
        """This table, made of ``before``, for ``after``: ``(table, changed rows)``.

        Each obstacle of ``after`` must be the one of ``before`` or the same body,
        perhaps at another centre or with another velocity (what
        :meth:`~swqp.geometry.base.Obstacle.moved_to` makes): only the rows whose
        centre, velocity or name changed are computed again, as a new table would
        compute them. ``None`` when some body differs (a new table is then needed). The
        table is returned itself when no row changed.
        """
        n = len(self)
        if len(before) != n or len(after) != n:
            return None
        renamed = []
        for i, (a, b) in enumerate(zip(before, after, strict=True)):
            if a is not b:
                if a._row.body() != b._row.body():
                    return None
                if a.name != b.name:
                    renamed.append(i)
        centers = np.array([o._row.center for o in after]).reshape(n, 3)
        velocities = np.array([o.velocity for o in after]).reshape(n, self.dim)
        changed = (centers != self.center).any(axis=1)
        changed |= (velocities != self.velocity[:, : self.dim]).any(axis=1)
        changed[renamed] = True
        if not changed.any():
            return self, _NO_ROWS
        out = object.__new__(ShapeTable)
        for name in self.__slots__:
            setattr(out, name, getattr(self, name))
        out.center = centers
        out.velocity = self.velocity.copy()
        out.velocity[:, : self.dim] = velocities
        out.box = self.box.copy()
        out.arrays = _ARRAYS(out)
        changed = np.flatnonzero(changed)
        h = out.support(changed, _AXES)
        out.box[changed, 0], out.box[changed, 1] = -h[:, :3], h[:, 3:]
        return out, changed

    # ----------------------------------------------------------------- queries
    def support(self, rows: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(len(rows), m) support values on (m, 3) directions, m."""
        return k.table_support(self.arrays, rows, directions)

    def support_each(self, rows: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(len(rows), m) support values of each row on its own (len(rows), m, 3)
        directions, m."""
        return k.table_support_each(self.arrays, rows, directions)

    def point_distance(self, rows: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(len(rows), p) signed distances and (len(rows), p, 3) normals at (p, 3) points."""
        return k.table_point_distance(self.arrays, rows, points)

    def inside(self, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(len(rows), p) whether each of the (p, 3) points is in each (grown) shape."""
        return k.table_inside(self.arrays, rows, points)

    def segment_distance(
        self, rows: np.ndarray, p0: np.ndarray, p1: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(k,) distances, witness t and (k, 3) normals of segment j to shape ``rows[j]``."""
        return k.table_segment_distance(self.arrays, rows, p0, p1)

    def gamma_normal(self, rows: np.ndarray, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(len(rows), p) Huber's Γ of each shape seen from its centre (0 there) at (p, 3)
        points, and (len(rows), p, 3) outward normals."""
        return k.table_gamma_normal(self.arrays, rows, points)

    def capsule_pairs(
        self,
        p0: np.ndarray,
        p1: np.ndarray,
        radii: np.ndarray,
        reach_m: float,
        ends: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Every (capsule, row) pair closer than ``reach_m``, capsule c the segment
        [p0[c], p1[c]] (c, 3) grown by radii[c] (with ``ends``, also the ends of the axes
        within reach that are not the witness): (k,) capsule and row indices, (k,)
        surface distances, m, (k,) witness t on the capsule axis, (k, 3) normals."""
        return k.table_capsule_pairs(self.arrays, p0, p1, radii, reach_m, ends)

    def ray_exit(self, rows: np.ndarray, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(k,) where the rays from ``origins[j]`` (inside shape ``rows[j]``) along unit
        ``directions[j]`` leave it, m."""
        return k.table_ray_exit(self.arrays, rows, origins, directions)


class Row:
    """What a shape contributes to a :class:`ShapeTable` (in 3-D, z = 0 for 2-D shapes)."""

    __slots__ = ("kind", "center", "rotation", "size", "verts", "faces", "_body")

    def __init__(
        self,
        kind: int,
        center: np.ndarray,
        rotation: np.ndarray,
        size: np.ndarray,
        verts: np.ndarray = _NO_VERTS,
        faces: np.ndarray = _NO_FACES,
    ) -> None:
        self.kind = kind
        self.center = center
        self.rotation = rotation
        self.size = size
        self.verts = verts
        self.faces = faces
        self._body: bytes | None = None

    def body(self) -> bytes:
        """The shape without its centre, as bytes (made once): two rows are the same
        body, perhaps at different centres, when these are equal."""
        if self._body is None:
            arrays = (self.rotation, self.size, self.verts, self.faces)
            parts = [np.ascontiguousarray(a, dtype=float).tobytes() for a in arrays]
            self._body = b"".join([bytes([self.kind]), *parts])
        return self._body

    def shape(self, margin_m: float = 0.0) -> tuple:
        """The row grown by ``margin_m`` as the per-shape kernels take it,
        ``(kind, c, R, s, verts, faces, margin)`` (:mod:`swqp.geometry._kinds`)."""
        return (self.kind, self.center, self.rotation, self.size, self.verts, self.faces, margin_m)


def embed_point(p: np.ndarray) -> np.ndarray:
    """(..., 3) points from (..., n) ones (z = 0 in 2-D)."""
    if p.shape[-1] == 3:
        return p
    out = np.zeros((*p.shape[:-1], 3))
    out[..., : p.shape[-1]] = p
    return out


def embed_rotation(rotation: np.ndarray, axis_last: bool = False) -> np.ndarray:
    """3 x 3 rotation from an n x n one: the 2-D one acts in the plane z = 0.

    ``axis_last``: the shape's axis is its last body axis (a capsule), which must
    become the 3-D body z axis: the 2-D body y axis goes to z, and world z to body y.
    """
    if rotation.shape == (3, 3):
        return rotation
    out = np.zeros((3, 3))
    if axis_last:
        out[:2, 0] = rotation[:, 0]
        out[2, 1] = -1.0
        out[:2, 2] = rotation[:, 1]
    else:
        out[:2, :2] = rotation
        out[2, 2] = 1.0
    return out
