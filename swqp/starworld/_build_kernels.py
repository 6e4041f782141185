"""Compiled steps of the kernel search and the star hull for clusters of boxes and ellipsoids.

:meth:`StarWorld.build` spends most of its time in the per-call overhead of many small
numpy operations (a 7-obstacle build makes about 1,300 of them). The steps here are
those of :class:`swqp.starworld.world._Builder` for a cluster whose members are boxes
and ellipsoids (no ball, no other shape), each one compiled call with the arithmetic
of its numpy counterpart, which stays in ``world.py`` as the reference the tests
compare against (switch: ``world._COMPILED_SEARCH``):

- :func:`common_point`: the lens points between members and the deepest common point
  (``_lens_points``, ``_polytope_deepest_point``) and the common point's member depth;
- :func:`candidates`: the candidate kernel centres of the scored search and their
  member depths (``_select_kernel``, ``_ray_depth_exit``, ``_member_depth``);
- :func:`score`: the certified radii and the scores of the candidates, and the winner;
- :func:`polytope_depth`: ``_member_depth`` of points;
- :func:`hull_faces`: the faces and offsets of the star hull's pieces
  (``_convex_star_hull``, ``_piece_faces``).

Shape kinds are those of :mod:`swqp.starworld.scene` (``BOX = 1``, ``ELLIPSOID = 2``).
The small helpers (:func:`_dot`, :func:`_support`) repeat those of the other kernel
modules on purpose: numba's on-disk cache of a function does not notice a change in
a compiled function it calls from another file.
Compilation is cached next to this file; :func:`warm_up` loads or compiles every
signature that production code uses (called when a controller is made).
"""

from __future__ import annotations

import numpy as np
from numba import njit

_BOX = 1


@njit(cache=True, nogil=True)
def _dot(u: np.ndarray, v: np.ndarray) -> float:
    s = 0.0
    for k in range(u.shape[0]):
        s += u[k] * v[k]
    return s


@njit(cache=True, nogil=True)
def _support(
    kinds: np.ndarray,
    centers: np.ndarray,
    frames: np.ndarray,
    sizes: np.ndarray,
    i: int,
    d: np.ndarray,
    sign: float,
) -> float:
    """Support value of box or ellipsoid ``i`` in direction ``sign * d``.

    The arithmetic of ``ObstacleTable._support_kind``.
    """
    dim = d.shape[0]
    lin = 0.0
    for k in range(dim):
        lin += sign * d[k] * centers[i, k]
    acc = 0.0
    for k in range(dim):
        body = 0.0
        for m in range(dim):
            body += sign * d[m] * frames[i, m, k]
        body *= sizes[i, k]
        if kinds[i] == _BOX:
            acc += abs(body)
        else:
            acc += body * body
    if kinds[i] == _BOX:
        return lin + acc
    return lin + np.sqrt(acc)


@njit(cache=True, nogil=True)
def _excess_max(a: np.ndarray, support: np.ndarray, p: int, y: np.ndarray) -> tuple[float, int]:
    """``max_j (a_j . y - support[p, j])`` and its first maximiser."""
    best = -np.inf
    face = 0
    for j in range(a.shape[0]):
        v = _dot(a[j], y) - support[p, j]
        if v > best:
            best = v
            face = j
    return best, face


@njit(cache=True, nogil=True)
def common_point(
    a: np.ndarray,
    support: np.ndarray,
    shrink: np.ndarray,
    kinds: np.ndarray,
    centers: np.ndarray,
    frames: np.ndarray,
    sizes: np.ndarray,
    members: np.ndarray,
    centroid: np.ndarray,
    depth: float,
) -> tuple[np.ndarray, np.ndarray, float]:
    """Lens points, deepest common point and its member depth of one cluster.

    Args:
        a: (D, n) shared directions; support (N, D) and shrink (N,) of the table.
        kinds, centers, frames, sizes: the table's shape arrays (boxes, ellipsoids).
        members: (P,) the cluster's obstacles.
        centroid: (n,) mean of the members' centres (the start without lens points).
        depth: erosion of the deepest point's search (the kernel radius cap), m.

    Returns:
        (k, n) lens points (``_Builder._lens_points``), (n,) the deepest common point
        (``_polytope_deepest_point`` from their mean; the mean itself for one
        member) and its member depth ``max_p (max_j (a_j.y - h_p(a_j)) + shrink_p)``.
    """
    P = members.shape[0]
    dim = centroid.shape[0]
    pairs = P * (P - 1) // 2
    pts = np.empty((pairs, dim))
    coincide = np.zeros(pairs, dtype=np.bool_)
    keep = np.zeros(pairs, dtype=np.bool_)
    e = np.empty(dim)
    r = 0
    for ia in range(P):
        i = members[ia]
        for ib in range(ia + 1, P):
            j = members[ib]
            nd2 = 0.0
            for k in range(dim):
                e[k] = centers[j, k] - centers[i, k]
                nd2 += e[k] * e[k]
            nd = np.sqrt(nd2)
            scale = nd if nd > 1e-12 else 1.0
            for k in range(dim):
                e[k] = e[k] / scale
            far_i = _support(kinds, centers, frames, sizes, i, e, 1.0) - shrink[i]
            near_j = -_support(kinds, centers, frames, sizes, j, e, -1.0) + shrink[j]
            keep[r] = near_j <= far_i and nd > 1e-12
            coincide[r] = nd <= 1e-12
            ec = _dot(e, centers[i])
            mid = 0.5 * (far_i + near_j)
            for k in range(dim):
                pts[r, k] = (centers[i, k] - ec * e[k]) + mid * e[k]
            r += 1
    count = 0
    for r in range(pairs):
        count += keep[r] + coincide[r]
    lens = np.empty((count, dim))
    w = 0
    for r in range(pairs):
        if keep[r]:
            lens[w] = pts[r]
            w += 1
    r = 0
    for ia in range(P):
        for _ib in range(ia + 1, P):
            if coincide[r]:
                lens[w] = centers[members[ia]]
                w += 1
            r += 1
    y = np.empty(dim)
    if count:
        for k in range(dim):
            y[k] = 0.0
        for m in range(count):
            for k in range(dim):
                y[k] += lens[m, k]
        for k in range(dim):
            y[k] = y[k] / count
    else:
        y[:] = centroid
    if P > 1:
        reduced = np.empty((P, a.shape[0]))
        for p in range(P):
            for j in range(a.shape[0]):
                reduced[p, j] = support[members[p], j] - shrink[members[p]]
        step = np.empty(dim)
        for _ in range(12):
            viol = 0
            for k in range(dim):
                step[k] = 0.0
            for p in range(P):
                ex, face = _excess_max(a, reduced, p, y)
                push = ex + depth
                if push > 0.0:
                    viol += 1
                    for k in range(dim):
                        step[k] += push * a[face, k]
            if viol == 0:
                break
            for k in range(dim):
                y[k] = y[k] - step[k] / viol
    worst = -np.inf
    for p in range(P):
        ex, _ = _excess_max(a, support, members[p], y)
        worst = max(worst, ex + shrink[members[p]])
    return y, lens, worst


@njit(cache=True, nogil=True)
def polytope_depth(
    a: np.ndarray, support: np.ndarray, shrink: np.ndarray, members: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """(P, m) ``max_j (a_j.y - h_p(a_j)) + shrink_p`` (``_Builder._member_depth`` without balls)."""
    P, m, D = members.shape[0], points.shape[0], a.shape[0]
    heights = np.empty(D)
    out = np.empty((P, m))
    for c in range(m):
        for j in range(D):
            heights[j] = _dot(a[j], points[c])
        for p in range(P):
            best = -np.inf
            for j in range(D):
                best = max(best, heights[j] - support[members[p], j])
            out[p, c] = best + shrink[members[p]]
    return out


@njit(cache=True, nogil=True)
def candidates(
    a: np.ndarray,
    support: np.ndarray,
    shrink: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    members: np.ndarray,
    common: np.ndarray,
    lens: np.ndarray,
    side_dirs: np.ndarray,
    pushes: np.ndarray,
    radius_c: float,
    depth_c: float,
    rho_t: float,
    min_radius: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Candidate kernel centres of the scored search and their (P, c) member depths.

    The rows of ``_Builder._select_kernel`` with a side: the common point, the lens
    points, the members' centres, (when the common point is deeper than
    ``min_radius``) 0.85 of the way to the exit of the common point's rays along
    ``side_dirs`` (the side, then the perpendiculars) from the members' support
    polytopes eroded by ``rho_t`` (``_ray_depth_exit``), the common point pushed
    toward the side by ``pushes`` cluster radii, and the centres pushed by half their
    bounding radii. ``side_dirs`` with no rows: no side (the first three groups).
    """
    P, dim, D = members.shape[0], common.shape[0], a.shape[0]
    has_side = side_dirs.shape[0] > 0
    ray = has_side and depth_c < -min_radius
    count = 1 + lens.shape[0] + P
    if has_side:
        count += pushes.shape[0] + P
        if ray:
            count += side_dirs.shape[0]
    cand = np.empty((count, dim))
    cand[0] = common
    w = 1
    for m in range(lens.shape[0]):
        cand[w] = lens[m]
        w += 1
    for p in range(P):
        cand[w] = centers[members[p]]
        w += 1
    if has_side:
        side = side_dirs[0]
        if ray:
            # the tightest member per face first (as _ray_depth_exit)
            slack = np.empty(D)
            for j in range(D):
                low = np.inf
                for p in range(P):
                    low = min(low, support[members[p], j] - shrink[members[p]] - rho_t)
                slack[j] = low - _dot(a[j], common)
            for s in range(side_dirs.shape[0]):
                reach = np.inf
                for j in range(D):
                    ae = _dot(side_dirs[s], a[j])
                    if ae > 1e-12:
                        reach = min(reach, slack[j] / ae)
                reach = max(reach, 0.0)
                for k in range(dim):
                    cand[w, k] = common[k] + 0.85 * reach * side_dirs[s, k]
                w += 1
        for s in range(pushes.shape[0]):
            for k in range(dim):
                cand[w, k] = common[k] + pushes[s] * radius_c * side[k]
            w += 1
        for p in range(P):
            for k in range(dim):
                cand[w, k] = centers[members[p], k] + 0.5 * radii[members[p]] * side[k]
            w += 1
    return cand, polytope_depth(a, support, shrink, members, cand)


@njit(cache=True, nogil=True)
def score(
    cand: np.ndarray,
    depth: np.ndarray,
    clearance: np.ndarray,
    common: np.ndarray,
    frame_origin: np.ndarray,
    frame_axis: np.ndarray,
    side: np.ndarray,
    has_side: bool,
    segment_length: float,
    radius_c: float,
    rho_t: float,
    min_radius: float,
    axis_clearance: float,
    axis_weight: float,
    side_weight: float,
) -> tuple[int, np.ndarray]:
    """Radii and scores of the candidates (``_Builder._kernel_radii``, ``_select_kernel``).

    Radius ``min(rho_t, clearance / 2)``, limited by the depth where the candidate is
    inside every member; score = hull growth + axis and side penalties (with a side)
    + 1e-6 x the distance to the common point. Returns the first best candidate
    among those with a radius >= ``min_radius`` (-1 if none) and the (c,) radii.
    """
    P, c = depth.shape
    dim = cand.shape[1]
    rho = np.empty(c)
    best = np.inf
    win = -1
    off = max(axis_clearance * radius_c, 1e-9)
    seg = segment_length
    for w in range(c):
        worst = -np.inf
        for p in range(P):
            worst = max(worst, depth[p, w])
        r = min(rho_t, 0.5 * clearance[w])
        if worst < 0.0:
            r = min(r, max(-worst, 0.25 * rho_t))
        rho[w] = r
        if not r >= min_radius:
            continue
        cost = 0.0
        for p in range(P):
            cost += max(depth[p, w] + r, 0.0)
        if has_side:
            along_raw = 0.0
            for k in range(dim):
                along_raw += (cand[w, k] - frame_origin[k]) * frame_axis[k]
            along = min(max(along_raw, 0.0), seg)
            d2 = 0.0
            lat = 0.0
            for k in range(dim):
                rel = cand[w, k] - frame_origin[k]
                g = rel - along * frame_axis[k]
                d2 += g * g
                lat += (rel - along_raw * frame_axis[k]) * side[k]
            cost += axis_weight * radius_c * max(0.0, 1.0 - np.sqrt(d2) / off)
            cost += side_weight * max(0.0, -lat)
        t2 = 0.0
        for k in range(dim):
            t = cand[w, k] - common[k]
            t2 += t * t
        cost += 1e-6 * np.sqrt(t2)
        if cost < best:
            best = cost
            win = w
    return win, rho


@njit(cache=True, nogil=True)
def _piece_faces(
    a: np.ndarray,
    axes: np.ndarray,
    axis_rows: np.ndarray,
    centers: np.ndarray,
    members: np.ndarray,
    kernel_center: np.ndarray,
    separators: np.ndarray,
    valid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Faces (P, F, n) of the hull pieces and centre-to-kernel distances (P,) (``_piece_faces``).

    Per piece: the shared directions ``a``, the body axes (rows of ``axes[i]``, the
    frame's columns) and their opposites, the tip toward the kernel centre, one
    separating face per excluded point (the kernel certificates ``separators``
    where ``valid``, else ``a[0]``).
    """
    P, dim, D = members.shape[0], kernel_center.shape[0], a.shape[0]
    q = separators.shape[1]
    F = D + 2 * dim + 1 + q
    A = np.empty((P, F, dim))
    nk = np.empty(P)
    tip = D + 2 * dim
    for p in range(P):
        i, r = members[p], axis_rows[p]
        for j in range(D):
            A[p, j] = a[j]
        for k in range(dim):
            for m in range(dim):
                A[p, D + k, m] = axes[r, m, k]
                A[p, D + dim + k, m] = -axes[r, m, k]
        n2 = 0.0
        for m in range(dim):
            t = kernel_center[m] - centers[i, m]
            n2 += t * t
        nk[p] = np.sqrt(n2)
        for m in range(dim):
            if nk[p] > 1e-12:
                A[p, tip, m] = (kernel_center[m] - centers[i, m]) / nk[p]
            else:
                A[p, tip, m] = a[0, m]
        for s in range(q):
            for m in range(dim):
                A[p, tip + 1 + s, m] = separators[p, s, m] if valid[p, s] else a[0, m]
    return A, nk


@njit(cache=True, nogil=True)
def _kernel_top(row: np.ndarray, K: np.ndarray) -> float:
    """``max_k row . K_k``: the support of the kernel points."""
    top = -np.inf
    for m in range(K.shape[0]):
        top = max(top, _dot(row, K[m]))
    return top


@njit(cache=True, nogil=True)
def hull_faces(
    a: np.ndarray,
    support: np.ndarray,
    shrink: np.ndarray,
    kinds: np.ndarray,
    centers: np.ndarray,
    frames: np.ndarray,
    sizes: np.ndarray,
    members: np.ndarray,
    kernel_center: np.ndarray,
    K: np.ndarray,
    separators: np.ndarray,
    valid: np.ndarray,
    pad: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Faces (P, F, n), offsets (P, F) and centre-to-kernel distances (P,) of the star hull.

    Per piece CH(O_p ∪ K) of a box or ellipsoid (``_Builder._convex_star_hull``): the
    faces of :func:`_piece_faces` (body axes: the frames' columns) and the offsets
    ``max(h_p(a) - shrink_p, max_k a.K_k + pad)``.
    """
    A, nk = _piece_faces(a, frames, members, centers, members, kernel_center, separators, valid)
    P, F, D = A.shape[0], A.shape[1], a.shape[0]
    b = np.empty((P, F))
    k_base = np.empty(D)
    for j in range(D):
        k_base[j] = _kernel_top(a[j], K) + pad
    for p in range(P):
        i = members[p]
        for j in range(D):
            b[p, j] = max(support[i, j] - shrink[i], k_base[j])
        for f in range(D, F):
            h = _support(kinds, centers, frames, sizes, i, A[p, f], 1.0)
            b[p, f] = max(h - shrink[i], _kernel_top(A[p, f], K) + pad)
    return A, b, nk


@njit(cache=True, nogil=True)
def cluster_side(
    kinds: np.ndarray,
    centers: np.ndarray,
    frames: np.ndarray,
    sizes: np.ndarray,
    shrink: np.ndarray,
    members: np.ndarray,
    perps: np.ndarray,
    origin: np.ndarray,
    axis: np.ndarray,
    centroid: np.ndarray,
    preference: np.ndarray,
    tool: np.ndarray,
) -> int:
    """Index of the side in ``perps`` (s, n) the kernel goes to (``_cluster_side``, ``_best_side``).

    The far side of the cluster from the robot-goal axis (``origin``, unit ``axis``):
    reach ``max_p (h_p(s) - shrink_p) - s . foot`` (foot: the centroid's projection
    on the axis), plus ``preference[s]`` (the preferred-side tie-break), minus
    ``tool[s]`` (s . tool), then the first of equal scores after ``- 1e-9 s``.
    """
    dim = origin.shape[0]
    along = 0.0
    for k in range(dim):
        along += (centroid[k] - origin[k]) * axis[k]
    foot = np.empty(dim)
    for k in range(dim):
        foot[k] = origin[k] + axis[k] * along
    best = -np.inf
    win = 0
    for s in range(perps.shape[0]):
        reach = -np.inf
        for p in range(members.shape[0]):
            i = members[p]
            h = _support(kinds, centers, frames, sizes, i, perps[s], 1.0)
            reach = max(reach, h - shrink[i])
        score = (((reach - _dot(perps[s], foot)) + preference[s]) - tool[s]) - 1e-9 * s
        if score > best:
            best = score
            win = s
    return win


@njit(cache=True, nogil=True)
def pieces_separated(base_a: np.ndarray, base_b: np.ndarray, opposite: np.ndarray) -> np.ndarray:
    """(Pa, Pb) True for the piece pairs a shared direction separates (``_pieces_separated``).

    Pieces ``{y : a_j.y <= base[j]}``; separated when ``min_j base_a[j] + base_b[opp(j)]``
    is below -1e-9 m.
    """
    Pa, Pb, D = base_a.shape[0], base_b.shape[0], base_a.shape[1]
    out = np.empty((Pa, Pb), dtype=np.bool_)
    for i in range(Pa):
        for k in range(Pb):
            apart = False
            for j in range(D):
                if base_a[i, j] + base_b[k, opposite[j]] < -1e-9:
                    apart = True
                    break
            out[i, k] = apart
    return out


@njit(cache=True, nogil=True)
def all_pieces_separated(base_a: np.ndarray, base_b: np.ndarray, opposite: np.ndarray) -> bool:
    """``pieces_separated(base_a, base_b, opposite).all()``, stopping at the first pair of
    pieces that no shared direction separates."""
    Pa, Pb, D = base_a.shape[0], base_b.shape[0], base_a.shape[1]
    for i in range(Pa):
        for k in range(Pb):
            apart = False
            for j in range(D):
                if base_a[i, j] + base_b[k, opposite[j]] < -1e-9:
                    apart = True
                    break
            if not apart:
                return False
    return True


@njit(cache=True, nogil=True)
def points_separated(
    A: np.ndarray, b: np.ndarray, points: np.ndarray, free: np.ndarray, valid: np.ndarray
) -> bool:
    """True if every piece's own separating face puts each free point strictly outside.

    ``_Builder._separated``: the last q faces of each piece (P, F, n), offsets (P, F),
    are the separating faces of the q excluded points (q, n); for every free point
    and piece where the certificate is ``valid``, ``a.x - b > 1e-12``.
    """
    P, F, dim = A.shape
    q = points.shape[0]
    for p in range(P):
        for s in range(q):
            if not free[s]:
                continue
            f = F - q + s
            excess = 0.0
            for m in range(dim):
                excess += A[p, f, m] * points[s, m]
            if not (excess - b[p, f] > 1e-12 and valid[p, s]):
                return False
    return True


@njit(cache=True, nogil=True)
def ring_perpendiculars(
    axis: np.ndarray, e1: np.ndarray, e1_norm: float, ring_cos: np.ndarray, ring_sin: np.ndarray
) -> np.ndarray:
    """(R, 3) side directions about a 3-D unit ``axis``: ``cos_r e1 + sin_r e2``.

    The arithmetic of ``_Builder._perpendiculars`` after its one dot product: ``e1``
    (3,) is the axis crossed with a basis vector and ``e1_norm`` its length (numpy's
    dot, BLAS, stays with the caller); ``e1`` is normalised here, ``e2 = axis x e1``,
    and each row is ``ring_cos[r] * e1 + ring_sin[r] * e2`` (R,) with one rounding per
    product and per sum, as numpy's broadcast.
    """
    x1, y1, z1 = e1[0] / e1_norm, e1[1] / e1_norm, e1[2] / e1_norm
    ax, ay, az = axis[0], axis[1], axis[2]
    x2, y2, z2 = ay * z1 - az * y1, az * x1 - ax * z1, ax * y1 - ay * x1
    out = np.empty((ring_cos.shape[0], 3))
    for r in range(ring_cos.shape[0]):
        c, s = ring_cos[r], ring_sin[r]
        out[r, 0] = c * x1 + s * x2
        out[r, 1] = c * y1 + s * y2
        out[r, 2] = c * z1 + s * z2
    return out


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every kernel of this module."""
    ring = frozen_copy(np.ones(8))  # the module constants of world.py are read-only
    ring_perpendiculars(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), 1.0, ring, ring)
    for dim in (2, 3):
        rng = np.random.default_rng(0)
        a = rng.normal(size=(8, dim))
        a /= np.linalg.norm(a, axis=1)[:, None]
        frozen = frozen_copy(a)  # a direction set's rows are read-only
        N = 3
        support = rng.uniform(0.5, 1.0, (N, 8))
        shrink = np.zeros(N)
        kinds = np.array([1, 2, 1], dtype=np.int64)
        centers = rng.normal(size=(N, dim)) * 0.1
        frames = np.stack([np.eye(dim)] * N)
        sizes = np.full((N, dim), 0.3)
        members = np.arange(N, dtype=np.int64)
        for dirs in (a, frozen):
            y, lens, depth_c = common_point(
                dirs, support, shrink, kinds, centers, frames, sizes, members, centers[0], 0.05
            )
            radii = np.ones(N)
            pushes = np.array([0.25, 0.5])
            for side_dirs in (dirs[:3].copy(), np.zeros((0, dim))):
                cand, depth = candidates(
                    dirs, support, shrink, centers, radii, members, y, lens, side_dirs,
                    pushes, 1.0, depth_c, 0.05, 0.01,
                )  # fmt: skip
                score(
                    cand, depth, np.ones(cand.shape[0]), y, centers[0], dirs[0], dirs[1], True,
                    1.0, 1.0, 0.05, 0.01, 0.3, 2.0, 0.25,
                )  # fmt: skip
            polytope_depth(dirs, support, shrink, members, centers)
            K = centers[: dim + 1].copy() if N > dim else np.zeros((dim + 1, dim))
            seps = np.zeros((N, 2, dim))
            valid = np.ones((N, 2), dtype=np.bool_)
            hull_faces(
                dirs, support, shrink, kinds, centers, frames, sizes, members, y, K, seps,
                valid, 1e-12,
            )  # fmt: skip
            for perps in (dirs[:4].copy(), frozen_copy(dirs[:4])):
                zero = np.zeros(4)
                cluster_side(
                    kinds, centers, frames, sizes, shrink, members, perps, y, dirs[0], y, zero,
                    zero,
                )  # fmt: skip
            opposite = np.arange(8)[::-1].copy()
            pieces_separated(support, support, opposite)
            pieces_separated(support, support, frozen_copy(opposite))
            for base in (support, frozen_copy(support)):  # a proxy's base support: read-only
                pieces_separated(base, base, frozen_copy(opposite))
                all_pieces_separated(base, base, frozen_copy(opposite))
            # the safety net's cheap test (_Builder._separated) of a cluster's pieces
            points_separated(
                np.zeros((N, 2, dim)), np.zeros((N, 2)), centers[:1].copy(),
                np.ones(1, dtype=np.bool_), np.ones((N, 1), dtype=np.bool_),
            )  # fmt: skip


def frozen_copy(v: np.ndarray) -> np.ndarray:
    """A read-only copy of ``v`` (a memoised array's signature)."""
    out = v.copy()
    out.setflags(write=False)
    return out
