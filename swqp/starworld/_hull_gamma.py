r"""Compiled Γ of star hulls (unions of polytope pieces ``{y : A_p y <= b_p}``).

* :func:`hull_gamma_normal`: Huber's :math:`\Gamma` and the smoothed outward normal
  seen from the reference point, by one ray cast;
* :func:`pack_gamma_normal`: Γ and normals of every set of a :class:`swqp.sets.SetPack`
  (exact shapes and hulls) at one point.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp.geometry._ray import gamma_normal as row_gamma_normal
from swqp.geometry._table_kernels import TableArrays, row


@njit(cache=True, nogil=True, inline="always")
def _face_dot(A: np.ndarray, p: int, f: int, u: np.ndarray) -> float:
    """a_pf . u; spelled out in 3-D, where the loop over 3 entries costs twice as much."""
    if A.shape[2] == 3:
        return A[p, f, 0] * u[0] + A[p, f, 1] * u[1] + A[p, f, 2] * u[2]
    total = 0.0
    for d in range(A.shape[2]):
        total += A[p, f, d] * u[d]
    return total


@njit(cache=True, nogil=True)
def hull_gamma_normal(
    A: np.ndarray, slack: np.ndarray, rel: np.ndarray, smoothing: float
) -> tuple[float, np.ndarray, bool]:
    r"""Γ and the smoothed outward normal of a union of polytopes, seen from x_r.

    The ray from the reference point along :math:`u = rel / \|rel\|` (:math:`e_0` at
    the reference point) leaves piece i at :math:`\rho_i = \min_{j: a_{ij} u > 0}
    s_{ij} / a_{ij} u` and the union at :math:`\rho = \max_i \rho_i`; the piece is
    chosen on :math:`1/\rho_i = \max_j a_{ij} u / s_{ij}` (first on ties).
    :math:`\Gamma = \|rel\| / \rho`. The normal averages the faces of that piece
    whose exit distance t is within ``smoothing`` of :math:`\rho`, weighted
    :math:`1 - (t - \rho) / (\text{smoothing}\,\rho)`.

    Args:
        A: (P, F, n) unit face normals; slack: (P, F) ``b - A x_r``, all > 0.
        rel: (n,) x - x_r, m.
        smoothing: relative width of the normal's smoothing.

    Returns:
        Γ, the (n,) unit normal, and whether the ray exits at all (when it does not,
        Γ is NaN and the normal zero: the caller takes its general path).
    """
    n_p, n_f, dim = A.shape
    norm2 = 0.0
    for d in range(dim):
        norm2 += rel[d] * rel[d]
    norm = math.sqrt(norm2)
    u = np.zeros(dim)
    if norm > 0.0:
        for d in range(dim):
            u[d] = rel[d] / norm
    else:
        u[0] = 1.0
    normal = np.zeros(dim)
    # the piece with the smallest 1/rho_i = max_j a_ij.u / s_ij (first on ties); a scan
    # stops once it exceeds the best so far, and faces with a.u <= 0 (never exited) are
    # skipped: when a piece has none other, 1/rho_i = 0 and the ray does not exit
    piece = 0
    inv_rho = np.inf
    for p in range(n_p):
        top = 0.0
        for f in range(n_f):
            au = _face_dot(A, p, f, u)
            if au > top * slack[p, f]:
                top = au / slack[p, f]
                if top >= inv_rho:
                    break
        if top < inv_rho:
            inv_rho = top
            piece = p
    if not inv_rho > 1e-12:
        return np.nan, normal, False
    # faces exited within `smoothing` of the first exit, t < (1 + smoothing) rho, where
    # t = s / a.u; their weights fall linearly from 1 at the first exit to 0 there
    near = np.empty(n_f, dtype=np.int64)
    t = np.empty(n_f)
    count = 0
    rho = np.inf
    for f in range(n_f):
        au = _face_dot(A, piece, f, u)
        if au > 0.0 and au * (1.0 + smoothing) > inv_rho * slack[piece, f]:
            near[count] = f
            t[count] = slack[piece, f] / au
            rho = min(rho, t[count])
            count += 1
    for j in range(count):
        weight = 1.0 - (t[j] - rho) / (smoothing * rho)
        for d in range(dim):
            normal[d] += weight * A[piece, near[j], d]
    length2 = 0.0
    for d in range(dim):
        length2 += normal[d] * normal[d]
    length = math.sqrt(length2)
    for d in range(dim):
        normal[d] /= length
    return (norm / rho if norm > 0.0 else 0.0), normal, True


@njit(cache=True, nogil=True)
def hull_gamma_normals(
    A: np.ndarray, slack: np.ndarray, rel: np.ndarray, smoothing: float
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`hull_gamma_normal` of (m, n) points ``rel`` (Γ NaN where no ray exits)."""
    m = rel.shape[0]
    gamma = np.empty(m)
    normal = np.empty((m, A.shape[2]))
    for k in range(m):
        gamma[k], normal[k], _ = hull_gamma_normal(A, slack, rel[k], smoothing)
    return gamma, normal


@njit(cache=True, nogil=True)
def _hull_ray(
    faces: np.ndarray,
    slack: np.ndarray,
    starts: np.ndarray,
    first: int,
    last: int,
    rel: np.ndarray,
    smoothing: float,
) -> tuple[float, np.ndarray]:
    """Γ and the smoothed outward normal of the hull of pieces ``first .. last - 1`` (flat
    faces, piece p = faces ``starts[p] .. starts[p+1]``, slack = b - a.x_r) at x, given
    ``rel = x - x_r``: as :func:`hull_gamma_normal` (NaN when the ray does not exit)."""
    norm = math.sqrt(rel[0] * rel[0] + rel[1] * rel[1] + rel[2] * rel[2])
    u = np.zeros(3)
    if norm > 0.0:
        for d in range(3):
            u[d] = rel[d] / norm
    else:
        u[0] = 1.0
    normal = np.zeros(3)
    piece = first
    inv_rho = np.inf
    for p in range(first, last):
        top = 0.0
        for f in range(starts[p], starts[p + 1]):
            au = faces[f, 0] * u[0] + faces[f, 1] * u[1] + faces[f, 2] * u[2]
            if au > top * slack[f]:
                top = au / slack[f]
                if top >= inv_rho:
                    break
        if top < inv_rho:
            inv_rho = top
            piece = p
    if not inv_rho > 1e-12:
        return np.nan, normal
    rho = np.inf
    for f in range(starts[piece], starts[piece + 1]):
        au = faces[f, 0] * u[0] + faces[f, 1] * u[1] + faces[f, 2] * u[2]
        if au > 0.0 and au * (1.0 + smoothing) > inv_rho * slack[f]:
            rho = min(rho, slack[f] / au)
    for f in range(starts[piece], starts[piece + 1]):
        au = faces[f, 0] * u[0] + faces[f, 1] * u[1] + faces[f, 2] * u[2]
        if au > 0.0 and au * (1.0 + smoothing) > inv_rho * slack[f]:
            weight = 1.0 - (slack[f] / au - rho) / (smoothing * rho)
            for d in range(3):
                normal[d] += weight * faces[f, d]
    length = math.sqrt(normal[0] ** 2 + normal[1] ** 2 + normal[2] ** 2)
    for d in range(3):
        normal[d] /= length
    return (norm / rho if norm > 0.0 else 0.0), normal


@njit(cache=True, nogil=True)
def pack_gamma_normal(
    x: np.ndarray,
    cutoff: float,
    ref: np.ndarray,
    bound: np.ndarray,
    exact: np.ndarray,
    table: tuple,
    hulls: np.ndarray,
    faces: np.ndarray,
    slack: np.ndarray,
    starts: np.ndarray,
    pieces: np.ndarray,
    smoothing: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Γ (S,) and outward normals (S, 3) at x of the sets of a :class:`swqp.sets.SetPack`:
    exact sets (set ``exact[e]`` is row e of ``table``, :func:`swqp.geometry._ray.gamma_normal`)
    and hulls (:func:`_hull_ray`). A set whose ball (``ref``, ``bound``) is farther than
    ``cutoff`` times its radius gets Γ = inf (it is beyond its cut-off)."""
    shape_bound = TableArrays(*table).bound
    S = ref.shape[0]
    gamma = np.full(S, np.inf)
    normal = np.zeros((S, 3))
    for e in range(exact.shape[0]):
        j = exact[e]
        d = x - ref[j]
        if math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) >= cutoff * bound[j]:
            continue
        gamma[j], normal[j] = row_gamma_normal(row(table, e), shape_bound[e], x)
    for h in range(hulls.shape[0]):
        j = hulls[h]
        d = x - ref[j]
        if math.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2]) >= cutoff * bound[j]:
            continue
        first, last = pieces[h], pieces[h + 1]
        gamma[j], normal[j] = _hull_ray(faces, slack, starts, first, last, d, smoothing)
    return gamma, normal
