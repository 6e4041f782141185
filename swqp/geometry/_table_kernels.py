"""Compiled batches of the shape queries over rows of a shape table (the loops the
:class:`swqp.geometry.table.ShapeTable` methods run): supports, point and segment
distances, ray exits, capsule pairs and inside tests."""

from __future__ import annotations

import numpy as np
from numba import njit

from swqp.geometry._distance import point_distance, segment_distance
from swqp.geometry._kinds import norm3
from swqp.geometry._ray import ray_exit
from swqp.geometry._support import support_value


@njit(cache=True, nogil=True)
def table_support(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    margin: np.ndarray,
    rows: np.ndarray,
    directions: np.ndarray,
) -> np.ndarray:
    """(len(rows), m) support values of the table's ``rows`` on (m, 3) ``directions``."""
    out = np.empty((rows.shape[0], directions.shape[0]))
    for r in range(rows.shape[0]):
        i = rows[r]
        v = verts[vert_start[i] : vert_start[i + 1]]
        for j in range(directions.shape[0]):
            out[r, j] = support_value(
                kind[i], center[i], rotation[i], size[i], v, margin[i], directions[j]
            )
    return out


@njit(cache=True, nogil=True)
def table_support_each(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    margin: np.ndarray,
    rows: np.ndarray,
    directions: np.ndarray,
) -> np.ndarray:
    """(len(rows), m) support values of each row on its own (m, 3) ``directions[r]``."""
    out = np.empty((rows.shape[0], directions.shape[1]))
    for r in range(rows.shape[0]):
        i = rows[r]
        v = verts[vert_start[i] : vert_start[i + 1]]
        for j in range(directions.shape[1]):
            out[r, j] = support_value(
                kind[i], center[i], rotation[i], size[i], v, margin[i], directions[r, j]
            )
    return out


@njit(cache=True, nogil=True)
def table_point_distance(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    face_start: np.ndarray,
    faces: np.ndarray,
    margin: np.ndarray,
    rows: np.ndarray,
    points: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """(len(rows), p) signed distances and (len(rows), p, 3) normals at ``points``."""
    d = np.empty((rows.shape[0], points.shape[0]))
    nrm = np.empty((rows.shape[0], points.shape[0], 3))
    for r in range(rows.shape[0]):
        i = rows[r]
        v = verts[vert_start[i] : vert_start[i + 1]]
        f = faces[face_start[i] : face_start[i + 1]]
        for k in range(points.shape[0]):
            d[r, k], nrm[r, k] = point_distance(
                kind[i], center[i], rotation[i], size[i], v, f, margin[i], points[k]
            )
    return d, nrm


@njit(cache=True, nogil=True)
def table_segment_distance(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    face_start: np.ndarray,
    faces: np.ndarray,
    margin: np.ndarray,
    rows: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances (k,), witness t (k,) and normals (k, 3) of segment k to shape rows[k]."""
    k = rows.shape[0]
    dist = np.empty(k)
    t = np.empty(k)
    nrm = np.empty((k, 3))
    for j in range(k):
        i = rows[j]
        v = verts[vert_start[i] : vert_start[i + 1]]
        f = faces[face_start[i] : face_start[i + 1]]
        dist[j], t[j], nrm[j] = segment_distance(
            kind[i], center[i], rotation[i], size[i], v, f, margin[i], p0[j], p1[j] - p0[j]
        )
    return dist, t, nrm


@njit(cache=True, nogil=True)
def table_ray_exit(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    face_start: np.ndarray,
    faces: np.ndarray,
    margin: np.ndarray,
    bound: np.ndarray,
    rows: np.ndarray,
    origins: np.ndarray,
    directions: np.ndarray,
) -> np.ndarray:
    """(k,) exits of the rays from ``origins[k]`` (inside shape rows[k]) along unit
    ``directions[k]``."""
    out = np.empty(rows.shape[0])
    for j in range(rows.shape[0]):
        i = rows[j]
        v = verts[vert_start[i] : vert_start[i + 1]]
        f = faces[face_start[i] : face_start[i + 1]]
        far = bound[i] + norm3(origins[j] - center[i])
        out[j] = ray_exit(
            kind[i], center[i], rotation[i], size[i], v, f, margin[i], far, origins[j],
            directions[j],
        )  # fmt: skip
    return out


@njit(cache=True, nogil=True)
def table_capsule_pairs(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    face_start: np.ndarray,
    faces: np.ndarray,
    margin: np.ndarray,
    box: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    radii: np.ndarray,
    reach_m: float,
    ends: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Every (capsule, shape) pair whose surface distance is below ``reach_m``.

    Capsule c is the segment [p0[c], p1[c]] grown by ``radii[c]``. A shape is skipped for
    a capsule when the gap between their axis-aligned boxes (``box``: (N, 2, 3) lowest
    and highest corners of the grown shapes) is already that far (a lower bound); the
    others get the exact segment distance. With ``ends``, an end of the capsule's axis within
    reach whose witness is not that end gives a pair too (t = 0 or 1). Returns (k,)
    capsule and shape rows, (k,) distances (surface to surface, m), (k,) witness t on
    the capsule axis and (k, 3) normals.
    """
    n, c = kind.shape[0], p0.shape[0]
    size_k = 3 * n * c
    rows_c = np.empty(size_k, dtype=np.int64)
    rows_s = np.empty(size_k, dtype=np.int64)
    dist = np.empty(size_k)
    t_out = np.empty(size_k)
    normal = np.empty((size_k, 3))
    k = 0
    e = np.empty(3)
    for i in range(n):
        v = verts[vert_start[i] : vert_start[i + 1]]
        f = faces[face_start[i] : face_start[i + 1]]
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
            d, tt, nn = segment_distance(
                kind[i], center[i], rotation[i], size[i], v, f, margin[i], p0[j], e
            )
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
                point = p0[j] if at == 0.0 else p1[j]
                de, ne = point_distance(
                    kind[i], center[i], rotation[i], size[i], v, f, margin[i], point
                )
                if de - radii[j] < reach_m:
                    rows_c[k], rows_s[k] = j, i
                    dist[k] = de - radii[j]
                    t_out[k] = at
                    normal[k] = ne
                    k += 1
    return rows_c[:k], rows_s[:k], dist[:k], t_out[:k], normal[:k]


@njit(cache=True, nogil=True)
def table_inside(
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    face_start: np.ndarray,
    faces: np.ndarray,
    margin: np.ndarray,
    box: np.ndarray,
    rows: np.ndarray,
    points: np.ndarray,
) -> np.ndarray:
    """(len(rows), p) whether each point is in each (grown) shape (signed distance <= 0);
    a point outside a shape's axis-aligned box (``box``: (N, 2, 3) corners) is outside
    without a distance."""
    out = np.zeros((rows.shape[0], points.shape[0]), dtype=np.bool_)
    for r in range(rows.shape[0]):
        i = rows[r]
        v = verts[vert_start[i] : vert_start[i + 1]]
        f = faces[face_start[i] : face_start[i + 1]]
        for k in range(points.shape[0]):
            if not (
                box[i, 0, 0] <= points[k, 0] <= box[i, 1, 0]
                and box[i, 0, 1] <= points[k, 1] <= box[i, 1, 1]
                and box[i, 0, 2] <= points[k, 2] <= box[i, 1, 2]
            ):
                continue
            d, _ = point_distance(
                kind[i], center[i], rotation[i], size[i], v, f, margin[i], points[k]
            )
            out[r, k] = d <= 0.0
    return out
