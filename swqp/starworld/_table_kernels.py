"""Compiled per-build steps of :class:`swqp.starworld.scene.ObstacleTable` (numba).

Two steps of every build are a dozen small numpy operations each, whose cost is
the per-call overhead, not the arithmetic:

* :func:`body_support` -- the support values of boxes and ellipsoids on the direction
  set (``ObstacleTable.__init__``) after the body coordinates' matrix product;
* :func:`separations` -- :meth:`ObstacleTable.separations`, the separation bounds
  of all close pairs (centre distance, direction-set bound, centre-line bound);
* :func:`classify` -- :meth:`ObstacleTable.bind_excluded`, the ball gaps of the
  excluded points and their inside / outside classification (spheres and boxes
  exactly, ellipsoids by their level sets, the band between them flagged for the
  exact distance that the caller evaluates);
* :func:`touching_pairs` -- the pairs of bounding balls that touch (the candidate
  pairs of a build, the proxy pairs worth an intersection test);
* :func:`close_pairs` -- the candidate pairs and their separations in one call
  (:meth:`ObstacleTable.close_pairs`).

Rows of spheres, boxes and ellipsoids only (:data:`SPHERE`, :data:`BOX`,
:data:`ELLIPSOID`); tables with other shapes take the numpy code, which stays the
reference (:data:`COMPILED` selects the path; the tests compare both bit for bit).
The results are *identical* to numpy's, not only close: the sums are taken in
numpy's order (:func:`_dot`: ``np.einsum`` sums a 3-vector's products as
``(p0 + p2) + p1``; the body-frame products of ``"rn,rnk->rk"`` and
``last_axis_sum`` go left to right), and numba does not contract ``a * b + c`` into
fused multiply-adds. As in :mod:`swqp._kernels`, ``cache=True`` keeps the machine
code next to this file and :func:`warm_up` loads or compiles every signature
production code uses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: False takes the numpy code of :class:`ObstacleTable` (the reference path)
COMPILED = True
#: the kinds of :mod:`swqp.starworld.scene`, repeated: numba freezes module globals at
#: compile time (a test keeps them equal)
SPHERE, BOX, ELLIPSOID = 0, 1, 2


@njit(cache=True, nogil=True, inline="always")
def _dot(u: np.ndarray, v: np.ndarray) -> float:
    """u.v of 2- or 3-vectors in ``np.einsum("rn,rn->r")``'s order."""
    if u.shape[0] == 3:
        return (u[0] * v[0] + u[2] * v[2]) + u[1] * v[1]
    return u[0] * v[0] + u[1] * v[1]


@njit(cache=True, nogil=True, inline="always")
def _support(
    kind: np.ndarray, centers: np.ndarray, sphere_radius: np.ndarray, frame: np.ndarray,
    size: np.ndarray, i: int, d: np.ndarray,
) -> float:  # fmt: skip
    """h_i(d) as ``ObstacleTable._support_kind``: sphere, box or ellipsoid row i."""
    lin = _dot(d, centers[i])
    if kind[i] == SPHERE:
        return lin + sphere_radius[i] * np.sqrt(_dot(d, d))
    dim = d.shape[0]
    body = np.empty(dim)
    for k in range(dim):
        b = d[0] * frame[i, 0, k]
        for n in range(1, dim):
            b += d[n] * frame[i, n, k]
        body[k] = b * size[i, k]
    if kind[i] == BOX:  # last_axis_sum(|body|), left to right
        total = abs(body[0])
        for k in range(1, dim):
            total += abs(body[k])
        return lin + total
    return lin + np.sqrt(_dot(body, body))


@njit(cache=True, nogil=True)
def body_support(kind: int, body: np.ndarray, size: np.ndarray, lin: np.ndarray) -> np.ndarray:
    """(I, D) support values from ``body = a @ frame`` (I, D, n) and ``lin = c @ a.T``.

    The elementwise steps of ``scene._body_support``: ``lin + sum_k |body_k s_k|``
    (box) or ``lin + sqrt(sum_k (body_k s_k)^2)`` (ellipsoid), summed left to right,
    written into ``lin`` (returned).
    """
    count, D, dim = body.shape
    out = lin
    for i in range(count):
        for m in range(D):
            b = body[i, m, 0] * size[i, 0]
            total = abs(b) if kind == BOX else b * b
            for k in range(1, dim):
                b = body[i, m, k] * size[i, k]
                total += abs(b) if kind == BOX else b * b
            out[i, m] += total if kind == BOX else np.sqrt(total)
    return out


@njit(cache=True, nogil=True)
def separations(
    kind: np.ndarray, centers: np.ndarray, sphere_radius: np.ndarray, frame: np.ndarray,
    size: np.ndarray, support: np.ndarray, opposite: np.ndarray, i: np.ndarray, j: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """(k,) lower bounds of the distance of the pairs (i[k], j[k]) (no shrink terms).

    Two spheres: ``|c_j - c_i| - r_i - r_j``. Otherwise the direction-set bound
    ``max_a -(h_i(a) + h_j(-a))``, raised to the centre-line bound
    ``-(h_i(e) + h_j(-e))``, ``e = (c_j - c_i)/|c_j - c_i|``, when the centres are
    more than 1e-12 apart (:meth:`ObstacleTable.separations`).
    """
    count = i.shape[0]
    dim = centers.shape[1]
    D = support.shape[1]
    out = np.empty(count)
    d = np.empty(dim)
    e = np.empty(dim)
    for p in range(count):
        a, b = i[p], j[p]
        for n in range(dim):
            d[n] = centers[b, n] - centers[a, n]
        norm = np.sqrt(_dot(d, d))
        if kind[a] == SPHERE and kind[b] == SPHERE:
            out[p] = norm - sphere_radius[a] - sphere_radius[b]
            continue
        sep = -(support[a, 0] + support[b, opposite[0]])
        for m in range(1, D):
            v = -(support[a, m] + support[b, opposite[m]])
            if v > sep:
                sep = v
        if norm > 1e-12:
            for n in range(dim):
                e[n] = d[n] / norm
            h_a = _support(kind, centers, sphere_radius, frame, size, a, e)
            for n in range(dim):
                e[n] = -e[n]
            h_b = _support(kind, centers, sphere_radius, frame, size, b, e)
            line = -(h_a + h_b)
            sep = sep if sep >= line else line  # np.maximum(sep, line)
        out[p] = sep
    return out


@njit(cache=True, nogil=True)
def classify(
    kind: np.ndarray, centers: np.ndarray, radii: np.ndarray, frame: np.ndarray,
    size: np.ndarray, excluded: np.ndarray, tol: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Ball gaps and classification of the (q, n) excluded points against N obstacles.

    Returns ``gap`` (N, q) ``|x - c| - R``, ``inside`` (N, q) sd <= 0, ``outside``
    (N, q) sd > tol, and ``band`` (N, q): the ellipsoid pairs whose level lies
    between the ellipsoid and the one grown by tol (``outside`` there is left False
    for the caller's exact distance). Points farther than tol from the bounding
    ball are outside unevaluated (:meth:`ObstacleTable.bind_excluded`, ``_classify``).
    """
    count, q = centers.shape[0], excluded.shape[0]
    dim = centers.shape[1]
    gap = np.empty((count, q))
    inside = np.zeros((count, q), dtype=np.bool_)
    outside = np.ones((count, q), dtype=np.bool_)
    band = np.zeros((count, q), dtype=np.bool_)
    diff = np.empty(dim)
    z = np.empty(dim)
    for r in range(count):
        k = kind[r]
        for c in range(q):
            for n in range(dim):
                diff[n] = excluded[c, n] - centers[r, n]
            g = np.sqrt(_dot(diff, diff)) - radii[r]
            gap[r, c] = g
            if not g <= tol:
                continue
            if k == SPHERE:  # exact for balls
                inside[r, c] = g <= 0.0
                outside[r, c] = g > tol
                continue
            for m in range(dim):  # body frame, "rn,rnk->rk"
                s = diff[0] * frame[r, 0, m]
                for n in range(1, dim):
                    s += diff[n] * frame[r, n, m]
                z[m] = s
            if k == BOX:  # _box_signed_distance
                top = abs(z[0]) - size[r, 0]
                for m in range(dim):
                    z[m] = abs(z[m]) - size[r, m]
                    if z[m] > top:
                        top = z[m]
                    diff[m] = z[m] if z[m] > 0.0 else 0.0
                sd = np.sqrt(_dot(diff, diff)) + (top if top < 0.0 else 0.0)
                inside[r, c] = sd <= 0.0
                outside[r, c] = sd > tol
                continue
            low = size[r, 0]
            for m in range(dim):
                z[m] = z[m] / size[r, m]
                if size[r, m] < low:
                    low = size[r, m]
            level = _dot(z, z)
            grown = 1.0 + tol / low
            far = level > grown * grown  # outside the grown ellipsoid
            inside[r, c] = level <= 1.0
            outside[r, c] = far
            band[r, c] = not far and level > 1.0
    return gap, inside, outside, band


@njit(cache=True, nogil=True)
def touching_pairs(
    centers: np.ndarray, radii: np.ndarray, slack: float
) -> tuple[np.ndarray, np.ndarray]:
    """The pairs i < j (row-major) of balls with ``|c_i - c_j| <= (r_i + r_j) + slack``.

    The numpy steps of ``_Builder._candidate_pairs`` and ``_Builder._proxy_edges``:
    ``d = sqrt(sum((c[a] - c[b]) ** 2, axis=1))`` over the pairs of
    ``np.triu_indices(N, 1)`` (the squares summed left to right, as numpy sums a
    short last axis), then ``d <= r[a] + r[b] + slack``. Returns the (k,) int64 rows
    i and j of the pairs that touch.
    """
    count, dim = centers.shape
    first = np.empty(count * (count - 1) // 2, dtype=np.int64)
    second = np.empty_like(first)
    k = 0
    for i in range(count):
        for j in range(i + 1, count):
            total = 0.0
            for n in range(dim):
                t = centers[i, n] - centers[j, n]
                total = t * t if n == 0 else total + t * t
            if np.sqrt(total) <= (radii[i] + radii[j]) + slack:
                first[k] = i
                second[k] = j
                k += 1
    return first[:k], second[:k]


@njit(cache=True, nogil=True)
def close_pairs(
    kind: np.ndarray, centers: np.ndarray, radii: np.ndarray, sphere_radius: np.ndarray,
    frame: np.ndarray, size: np.ndarray, support: np.ndarray, opposite: np.ndarray,
    slack: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`touching_pairs` of the bounding balls, then the :func:`separations` of
    those pairs: (k,) rows i, j and (k,) bounds, one call instead of two."""
    i, j = touching_pairs(centers, radii, slack)
    return i, j, separations(kind, centers, sphere_radius, frame, size, support, opposite, i, j)


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every signature of this module.

    The table's own arrays are writable; a table of balls has a read-only broadcast
    ``frame``; the pair indices are columns of an (k, 2) array (strided) or
    contiguous; the excluded points are writable or read-only.
    """
    for dim in (2, 3):
        kind = np.array([SPHERE, BOX, ELLIPSOID], dtype=np.int64)
        centers = np.zeros((3, dim))
        centers[:, 0] = [0.0, 1.0, 2.0]
        radius = np.array([0.5, 0.0, 0.0])
        frames = (
            np.array([np.eye(dim)] * 3),
            np.broadcast_to(np.eye(dim), (3, dim, dim)),
        )
        size = np.full((3, dim), 0.4)
        support = np.ones((3, 4))
        opposite = np.arange(4, dtype=np.int64)[::-1].copy()
        opposite.setflags(write=False)  # a direction set's opposite
        pairs = np.array([[0, 1], [1, 2]], dtype=np.int64)
        excluded = np.zeros((2, dim))
        frozen = excluded.copy()
        frozen.setflags(write=False)
        for frame in frames:
            for i, j in ((pairs[:, 0], pairs[:, 1]), (pairs[:, 0].copy(), pairs[:, 1].copy())):
                separations(kind, centers, radius, frame, size, support, opposite, i, j)
            for points in (excluded, frozen):
                classify(kind, centers, radius + 0.7, frame, size, points, 1e-9)
            close_pairs(kind, centers, radius + 0.7, radius, frame, size, support, opposite, 1e-9)
        body = np.ones((3, 4, dim))
        for shape in (BOX, ELLIPSOID):
            body_support(shape, body, size, np.zeros((3, 4)))
        touching_pairs(centers, radius, 1e-9)
