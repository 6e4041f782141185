"""Compiled batches of the shape queries over rows of a shape table (the loops the
:class:`swqp.geometry.table.ShapeTable` methods run): supports, point and segment
distances, ray exits, capsule pairs and inside tests.

Every kernel takes the table as one value, ``table`` = :attr:`ShapeTable.arrays
<swqp.geometry.table.ShapeTable.arrays>`: the plain tuple of the :class:`TableArrays`
fields. :func:`row` makes the shape tuple of one row that the per-shape queries take.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from swqp.geometry._distance import point_distance, segment_distance
from swqp.geometry._kinds import norm3
from swqp.geometry._ray import gamma_normal, ray_exit
from swqp.geometry._support import support_value


class TableArrays(NamedTuple):
    """The arrays of a :class:`~swqp.geometry.table.ShapeTable` (its attributes of the
    same names), in the order of ``ShapeTable.arrays``.

    The kernels are handed the plain tuple (numba checks its type in C, a named tuple's
    in Python) and name its fields with ``TableArrays(*table)``.
    """

    kind: np.ndarray
    center: np.ndarray
    rotation: np.ndarray
    size: np.ndarray
    vert_start: np.ndarray
    verts: np.ndarray
    face_start: np.ndarray
    faces: np.ndarray
    margin: np.ndarray
    bound: np.ndarray
    box: np.ndarray


@njit(cache=True, nogil=True, inline="always")
def row(table: tuple, i: int) -> tuple:
    """Row ``i`` of the table as a shape ``(kind, c, R, s, verts, faces, margin)``
    (:mod:`swqp.geometry._kinds`)."""
    t = TableArrays(*table)
    verts = t.verts[t.vert_start[i] : t.vert_start[i + 1]]
    faces = t.faces[t.face_start[i] : t.face_start[i + 1]]
    return t.kind[i], t.center[i], t.rotation[i], t.size[i], verts, faces, t.margin[i]


@njit(cache=True, nogil=True)
def table_support(table: tuple, rows: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(len(rows), m) support values of the table's ``rows`` on (m, 3) ``directions``, m."""
    out = np.empty((rows.shape[0], directions.shape[0]))
    for r in range(rows.shape[0]):
        shape = row(table, rows[r])
        for j in range(directions.shape[0]):
            out[r, j] = support_value(shape, directions[j])
    return out


@njit(cache=True, nogil=True)
def table_support_each(table: tuple, rows: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """(len(rows), m) support values of each row on its own (m, 3) ``directions[r]``, m."""
    out = np.empty((rows.shape[0], directions.shape[1]))
    for r in range(rows.shape[0]):
        shape = row(table, rows[r])
        for j in range(directions.shape[1]):
            out[r, j] = support_value(shape, directions[r, j])
    return out


@njit(cache=True, nogil=True)
def table_point_distance(
    table: tuple, rows: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(len(rows), p) signed distances, m, and (len(rows), p, 3) normals at (p, 3)
    ``points``."""
    d = np.empty((rows.shape[0], points.shape[0]))
    nrm = np.empty((rows.shape[0], points.shape[0], 3))
    for r in range(rows.shape[0]):
        shape = row(table, rows[r])
        for k in range(points.shape[0]):
            d[r, k], nrm[r, k] = point_distance(shape, points[k])
    return d, nrm


@njit(cache=True, nogil=True)
def table_segment_distance(
    table: tuple, rows: np.ndarray, p0: np.ndarray, p1: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances (k,), m, witness t (k,) and normals (k, 3) of segment [p0[j], p1[j]]
    to shape ``rows[j]``."""
    k = rows.shape[0]
    dist = np.empty(k)
    t = np.empty(k)
    nrm = np.empty((k, 3))
    for j in range(k):
        dist[j], t[j], nrm[j] = segment_distance(row(table, rows[j]), p0[j], p1[j] - p0[j])
    return dist, t, nrm


@njit(cache=True, nogil=True)
def table_ray_exit(
    table: tuple, rows: np.ndarray, origins: np.ndarray, directions: np.ndarray
) -> np.ndarray:
    """(k,) exits, m, of the rays from ``origins[j]`` (inside shape rows[j]) along unit
    ``directions[j]``."""
    t = TableArrays(*table)
    out = np.empty(rows.shape[0])
    for j in range(rows.shape[0]):
        i = rows[j]
        far = t.bound[i] + norm3(origins[j] - t.center[i])
        out[j] = ray_exit(row(table, i), far, origins[j], directions[j])
    return out


@njit(cache=True, nogil=True)
def table_gamma_normal(
    table: tuple, rows: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(len(rows), p) Huber's Γ of each (grown) shape seen from its centre at the (p, 3)
    ``points`` and (len(rows), p, 3) the outward normals there
    (:func:`swqp.geometry._ray.gamma_normal`)."""
    bound = TableArrays(*table).bound
    gamma = np.empty((rows.shape[0], points.shape[0]))
    nrm = np.empty((rows.shape[0], points.shape[0], 3))
    for r in range(rows.shape[0]):
        shape = row(table, rows[r])
        for k in range(points.shape[0]):
            gamma[r, k], nrm[r, k] = gamma_normal(shape, bound[rows[r]], points[k])
    return gamma, nrm


@njit(cache=True, nogil=True)
def table_capsule_pairs(
    table: tuple,
    p0: np.ndarray,
    p1: np.ndarray,
    radii: np.ndarray,
    reach_m: float,
    ends: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every (capsule, shape) pair whose surface distance is below ``reach_m``.

    Capsule c is the segment [p0[c], p1[c]] grown by ``radii[c]``. A shape is skipped for
    a capsule when the gap between their axis-aligned boxes (the table's ``box``) is
    already that far (a lower bound); the others get the exact segment distance. With
    ``ends``, an end of the capsule's axis within reach whose witness is not that end
    gives a pair too (t = 0 or 1). Returns (k,) capsule and shape rows, (k,) distances
    (surface to surface, m), (k,) witness t on the capsule axis and (k, 3) normals.
    """
    box = TableArrays(*table).box
    n, c = box.shape[0], p0.shape[0]
    size_k = 3 * n * c
    rows_c = np.empty(size_k, dtype=np.int64)
    rows_s = np.empty(size_k, dtype=np.int64)
    dist = np.empty(size_k)
    t_out = np.empty(size_k)
    normal = np.empty((size_k, 3))
    k = 0
    e = np.empty(3)
    for i in range(n):
        shape = row(table, i)
        for j in range(c):
            gap2 = 0.0
            for ax in range(3):
                low = min(p0[j, ax], p1[j, ax]) - radii[j]
                high = max(p0[j, ax], p1[j, ax]) + radii[j]
                gap = max(box[i, 0, ax] - high, low - box[i, 1, ax], 0.0)
                gap2 += gap * gap
            if gap2 >= reach_m * reach_m:
                continue
            for ax in range(3):
                e[ax] = p1[j, ax] - p0[j, ax]
            d, tt, nn = segment_distance(shape, p0[j], e)
            if d - radii[j] >= reach_m:
                continue
            rows_c[k], rows_s[k] = j, i
            dist[k] = d - radii[j]
            t_out[k] = tt
            normal[k] = nn
            k += 1
            if not ends:
                continue
            for at in (0.0, 1.0):
                if abs(tt - at) <= 1e-3:
                    continue
                de, ne = point_distance(shape, p0[j] if at == 0.0 else p1[j])
                if de - radii[j] < reach_m:
                    rows_c[k], rows_s[k] = j, i
                    dist[k] = de - radii[j]
                    t_out[k] = at
                    normal[k] = ne
                    k += 1
    return rows_c[:k], rows_s[:k], dist[:k], t_out[:k], normal[:k]


@njit(cache=True, nogil=True)
def table_inside(table: tuple, rows: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(len(rows), p) whether each of the (p, 3) points is in each (grown) shape (signed
    distance <= 0); a point outside a shape's axis-aligned ``box`` is outside without a
    distance."""
    box = TableArrays(*table).box
    out = np.zeros((rows.shape[0], points.shape[0]), dtype=np.bool_)
    for r in range(rows.shape[0]):
        i = rows[r]
        shape = row(table, i)
        for k in range(points.shape[0]):
            if not (
                box[i, 0, 0] <= points[k, 0] <= box[i, 1, 0]
                and box[i, 0, 1] <= points[k, 1] <= box[i, 1, 1]
                and box[i, 0, 2] <= points[k, 2] <= box[i, 1, 2]
            ):
                continue
            d, _ = point_distance(shape, points[k])
            out[r, k] = d <= 0.0
    return out
