"""Compiled kernel search of a cluster of spheres (numba), one call per search.

:meth:`swqp.starworld.world._Builder._select_sphere_kernel` runs a few times per
star-world build, each time some 60 small numpy operations on arrays of a handful
of rows (the members, the excluded points, ~20 candidate centres): its cost is the
per-call overhead, not the arithmetic. :func:`sphere_kernel_search` computes the
same search entry by entry, in the same order of operations:

1. the side of the robot-goal axis (:meth:`~swqp.starworld.world._Builder._sphere_side`:
   the remembered side made perpendicular to the axis, else the side of largest
   reach, biased by the preferred side and the tool);
2. the remembered kernel centre, kept if its certified radius is admissible;
3. the candidates: the deepest common point (averaged projections onto the balls
   eroded by the kernel radius, 12 steps at most, started at the mean of the lens
   points), the lens points, the centres, and with a side the ray-depth exits, the
   pushes of the common point toward the side and the centres pushed to the side;
4. their radii, ``min(cap, clearance / 2)`` limited by the member depth, with the
   clearance the exact distance to the shadow cone of each (member, excluded point)
   (:func:`~swqp.starworld.kernel.sphere_clearance`; the polar cones of the members
   are made here, as :meth:`~swqp.starworld.scene.ObstacleTable.sphere_polar` makes
   them for all obstacles);
5. the scores (hull growth, axis and side penalties, the distance to the common
   point as a tie-break) and the first candidate of least score;
6. the winner's certificate directions (:meth:`~swqp.starworld.kernel.SphereShadows.direction`).

Two shortcuts leave the winner and its numbers unchanged: a candidate's radius is
not computed when the terms of its score that do not depend on it already reach the
best score (the hull growth, >= 0, only adds to them), and the clearances of a
candidate stop as soon as half of the smallest so far is below the smallest radius
(it is rejected whatever the others are).

:func:`sphere_cluster_proxy` runs the search and then the star hull of the cluster
(:func:`sphere_hull_faces`) in one call, with what the proxy derives from them
(``_Builder._sphere_proxy``, the first build of a scene makes a few of them).

Rounding. A projection step of (3) lands on the boundary of an eroded ball, so the
next step's violation test ``d + rho > 0`` compares a rounding-level number with 0,
and the path of the iteration depends on the last bit. The sums of products that
the reference makes with ``np.einsum`` are therefore summed here in einsum's order
(:func:`_esum`), which makes the depths, lens points, clearances and certificates
equal to the reference bit for bit (numpy 2.4 on x86-64; the tests check whether
einsum sums so, and else allow a few searches to differ); the few that it makes
with matrix products (BLAS: the side's reaches, the ray exits, the axis and side
scores) are summed in index order and may differ from it by an ulp.

The numpy code in ``_select_sphere_kernel`` is the reference (taken when
:data:`_COMPILED` is False) that the tests compare against. As in
:mod:`swqp._kernels`, ``cache=True`` keeps the machine code next to this file and
:func:`warm_up` loads or compiles every signature the builder uses.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp.starworld.kernel import _BALL_FACE_MARGIN_M, _POLAR_TOL

#: take the compiled search in ``_Builder._select_sphere_kernel`` (else the numpy reference)
_COMPILED = True

#: stand-ins for the absent frame, remembered centre or side, preference and tool, by dimension
#: (writable, as the arrays they stand for: a read-only one would be another signature)
NO_VECTOR = {n: np.zeros(n) for n in (2, 3)}
NO_PERPS = {n: np.zeros((1, n)) for n in (2, 3)}

#: the bounds of kernel.ball_growth, m (arguments: numba would freeze them in its cache)
GROWTH_BOUNDS = (_POLAR_TOL, _BALL_FACE_MARGIN_M)

__all__ = [
    "GROWTH_BOUNDS",
    "sphere_cluster_proxy",
    "sphere_hull_faces",
    "sphere_kernel_search",
    "warm_up",
]


@njit(cache=True, nogil=True, inline="always")
def _esum(a: np.ndarray, b: np.ndarray) -> float:
    """a . b for n = 2 or 3, summed as ``np.einsum`` sums them: (a0 b0 + a2 b2) + a1 b1."""
    if a.shape[0] == 3:
        return (a[0] * b[0] + a[2] * b[2]) + a[1] * b[1]
    return a[0] * b[0] + a[1] * b[1]


@njit(cache=True, nogil=True, inline="always")
def _mdot(a: np.ndarray, b: np.ndarray) -> float:
    """a . b summed in index order (the reference's matrix products, BLAS)."""
    total = a[0] * b[0]
    for d in range(1, a.shape[0]):
        total += a[d] * b[d]
    return total


@njit(cache=True, nogil=True, inline="always")
def _diff(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> np.ndarray:
    for d in range(out.shape[0]):
        out[d] = a[d] - b[d]
    return out


@njit(cache=True, nogil=True)
def _radius(
    c: np.ndarray,
    ctr: np.ndarray,
    rad: np.ndarray,
    shr: np.ndarray,
    u0: np.ndarray,
    cos_h: np.ndarray,
    sin_h: np.ndarray,
    valid: np.ndarray,
    excluded: np.ndarray,
    rho_t: float,
    rho_min: float,
    depth: np.ndarray,
    z: np.ndarray,
) -> float:
    """Certified kernel radius at candidate ``c`` (``radii_of`` of the reference).

    The members' (P, n) centres, (P,) radii and shrink, their polar cones (P, q, n),
    (P, q), (P, q) and (P, q) valid pairs. Fills ``depth`` (P,) with the member
    depths of ``c``; ``z`` is (n,) scratch. As soon as half the clearance so far is
    below ``rho_min`` the radius is too (it is at most that): then that half is
    returned, without the remaining clearances and the depths.
    """
    dim = c.shape[0]
    best = np.inf
    for q in range(excluded.shape[0]):
        _diff(c, excluded[q], z)
        length = math.sqrt(_esum(z, z))
        scale = length if length > 1e-15 else 1.0
        for d in range(dim):
            z[d] = z[d] / scale
        for p in range(ctr.shape[0]):
            if not valid[p, q]:
                continue
            cos_psi = min(max(_esum(z, u0[p, q]), -1.0), 1.0)
            if cos_psi >= cos_h[p, q]:
                value = length  # inside the polar cone: the apex is the closest point
            else:
                edge = cos_psi * cos_h[p, q] + math.sqrt(1.0 - cos_psi * cos_psi) * sin_h[p, q]
                value = length * edge
            best = min(best, value)
            if 0.5 * best < rho_min:  # rejected: the radius is at most 0.5 * best
                return 0.5 * best
    worst = -np.inf
    for p in range(ctr.shape[0]):
        _diff(c, ctr[p], z)
        depth[p] = (math.sqrt(_esum(z, z)) - rad[p]) + shr[p]
        worst = max(worst, depth[p])
    rho = min(rho_t, 0.5 * best)
    if worst < 0.0:
        rho = min(rho, max(-worst, 0.25 * rho_t))
    return rho


@njit(cache=True, nogil=True)
def _separators(
    c: np.ndarray, u0: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray, excluded: np.ndarray
) -> np.ndarray:
    """(P, q, n) face normals ``-u`` of the certificates u of the kernel centre ``c``
    (``SphereShadows.direction``), from the members' polar cones (:func:`_radius`)."""
    dim = c.shape[0]
    P, q_count = u0.shape[0], excluded.shape[0]
    seps = np.empty((P, q_count, dim))
    zhat = np.empty(dim)
    tang = np.empty(dim)
    for q in range(q_count):
        _diff(c, excluded[q], zhat)
        length = math.sqrt(_esum(zhat, zhat))
        scale = length if length > 1e-15 else 1.0
        for d in range(dim):
            zhat[d] = zhat[d] / scale
        for p in range(P):
            u = u0[p, q]
            cos_psi = min(max(_esum(zhat, u), -1.0), 1.0)
            if cos_psi >= cos_h[p, q]:
                for d in range(dim):
                    seps[p, q, d] = -zhat[d]
                continue
            for d in range(dim):
                tang[d] = zhat[d] - cos_psi * u[d]
            tnorm = math.sqrt(_esum(tang, tang))
            tscale = tnorm if tnorm > 1e-15 else 1.0
            for d in range(dim):
                tang[d] = tang[d] / tscale
            if tnorm < 1e-12:  # z along u0: a perpendicular of u0 (kernel._perpendicular)
                if dim == 2:
                    tang[0] = -u[1]
                    tang[1] = u[0]
                else:
                    pick = 0
                    for d in range(1, 3):
                        if abs(u[d]) < abs(u[pick]):
                            pick = d
                    e0 = 1.0 if pick == 0 else 0.0
                    e1 = 1.0 if pick == 1 else 0.0
                    e2 = 1.0 if pick == 2 else 0.0
                    tang[0] = u[1] * e2 - u[2] * e1
                    tang[1] = u[2] * e0 - u[0] * e2
                    tang[2] = u[0] * e1 - u[1] * e0
                    norm = math.sqrt(_esum(tang, tang))
                    norm = norm if norm > 1e-15 else 1.0
                    for d in range(3):
                        tang[d] = tang[d] / norm
            for d in range(dim):
                seps[p, q, d] = -(cos_h[p, q] * u[d] + sin_h[p, q] * tang[d])
    return seps


@njit(cache=True, nogil=True)
def sphere_kernel_search(
    members: np.ndarray,
    centers: np.ndarray,
    ball_radius: np.ndarray,
    bound_radius: np.ndarray,
    shrink: np.ndarray,
    outside: np.ndarray,
    excluded: np.ndarray,
    polar_tol: float,
    face_margin: float,
    centroid: np.ndarray,
    prev_center: np.ndarray,
    has_prev_center: bool,
    prev_side: np.ndarray,
    has_prev_side: bool,
    with_side: bool,
    origin: np.ndarray,
    axis: np.ndarray,
    perps: np.ndarray,
    seg_len: float,
    pref: np.ndarray,
    has_pref: bool,
    tool: np.ndarray,
    has_tool: bool,
    rho_t: float,
    rho_min: float,
    axis_clearance: float,
    axis_weight: float,
    side_weight: float,
    pushes: np.ndarray,
    e0: np.ndarray,
) -> tuple[bool, np.ndarray, float, np.ndarray, np.ndarray, np.ndarray]:
    """The kernel search of a cluster of spheres (module docstring), in one call.

    Args:
        members: (P,) int64 obstacle indices of the cluster.
        centers, ball_radius, bound_radius, shrink: (N, n), (N,), (N,), (N,) of the
            table: centres, sphere radii, bounding radii and inflation given up, m.
        outside: (N, q) excluded point outside the obstacle (the pair is constrained).
        excluded: (q, n) excluded points, m.
        polar_tol, face_margin: the bounds of the ball growth of the certificates, m
            (:func:`~swqp.starworld.kernel.ball_growth`).
        centroid: (n,) mean of the member centres, m.
        prev_center: (n,) remembered kernel centre (if ``has_prev_center``), m.
        prev_side: (n,) remembered side (if ``has_prev_side``).
        with_side: choose a side (a robot-goal frame and not restricted).
        origin, axis, perps, seg_len: the robot-goal frame (end effector, unit axis),
            (s, n) side directions about it and the segment length, m.
        pref, tool: (n,) preferred side and tool vector, if ``has_pref``/``has_tool``.
        rho_t, rho_min: largest and smallest kernel radius, m.
        axis_clearance, axis_weight, side_weight: the score's parameters.
        pushes: (k, 1) pushes of the common point to the side, in cluster radii.
        e0: (>= n,) the normal used at a ball's centre.

    Returns:
        found (False: no admissible candidate), the kernel centre (n,) and radius, m,
        the (P, q, n) separators ``-u``, the (P, q) valid pairs and the side (n,)
        (zeros without a side).
    """
    dim = centroid.shape[0]
    P = members.shape[0]
    q_count = excluded.shape[0]
    valid = np.empty((P, q_count), dtype=np.bool_)
    ctr = np.empty((P, dim))
    rad = np.empty(P)
    shr = np.empty(P)
    for p in range(P):
        m = members[p]
        for q in range(q_count):
            valid[p, q] = outside[m, q]
        for d in range(dim):
            ctr[p, d] = centers[m, d]
        rad[p] = ball_radius[m]
        shr[p] = shrink[m]
    # the polar cones of the members' balls at the excluded points (as
    # ObstacleTable.sphere_polar with kernel.ball_growth): a circular cone about u0
    # of half-angle acos((r + tau) / |c - x|), tau = the growth
    u0 = np.empty((P, q_count, dim))
    cos_h = np.empty((P, q_count))
    sin_h = np.empty((P, q_count))
    for p in range(P):
        for q in range(q_count):
            w = u0[p, q]
            _diff(ctr[p], excluded[q], w)
            dist = math.sqrt(_esum(w, w))
            scale = dist if dist > 1e-15 else 1.0
            for d in range(dim):
                w[d] = w[d] / scale
            radius = rad[p] + min(max(0.5 * (dist - rad[p]), polar_tol), face_margin)
            cos_h[p, q] = min(max(radius / max(dist, 1e-15), -1.0), 1.0)
            sin_h[p, q] = math.sqrt(1.0 - cos_h[p, q] * cos_h[p, q])
    depth = np.empty(P)
    z = np.empty(dim)
    z2 = np.empty(dim)

    # 1. the side (_sphere_side: _kept_side, else the largest reach, _best_side)
    side = np.zeros(dim)
    if with_side:
        kept = False
        if has_prev_side and math.sqrt(_mdot(prev_side, prev_side)) > 0:
            along = _mdot(prev_side, axis)
            for d in range(dim):
                z[d] = prev_side[d] - axis[d] * along
            nps = math.sqrt(_mdot(z, z))
            if nps > 1e-9:
                for d in range(dim):
                    side[d] = z[d] / nps
                kept = True
        if not kept:
            along = _mdot(_diff(centroid, origin, z), axis)
            for d in range(dim):
                z[d] = origin[d] + axis[d] * along  # the foot of the centroid
            best_k = 0
            best_v = -np.inf
            for k in range(perps.shape[0]):
                reach = -np.inf
                for p in range(P):
                    reach = max(reach, (_mdot(ctr[p], perps[k]) + rad[p]) - shr[p])
                extent = reach - _mdot(perps[k], z)
                if has_pref:
                    extent = extent + 1e-6 * _mdot(perps[k], pref)
                if has_tool:
                    extent = extent - _mdot(perps[k], tool)
                score = extent - 1e-9 * k
                if k == 0 or score > best_v:  # the first of equal scores (argmax)
                    best_k, best_v = k, score
            for d in range(dim):
                side[d] = perps[best_k, d]

    # 2. the remembered centre, kept if still admissible
    if has_prev_center:
        rho = _radius(
            prev_center, ctr, rad, shr, u0, cos_h, sin_h, valid, excluded, rho_t, rho_min,
            depth, z,
        )  # fmt: skip
        if rho >= rho_min:
            seps = _separators(prev_center, u0, cos_h, sin_h, excluded)
            return True, prev_center.copy(), rho, seps, valid, side

    radius_c = -np.inf
    for p in range(P):
        _diff(ctr[p], centroid, z)
        radius_c = max(radius_c, math.sqrt(_esum(z, z)) + bound_radius[members[p]])

    # 3. candidates; the lens points: the middle of the overlap on each centre line
    n_pairs = P * (P - 1) // 2
    lens = np.empty((n_pairs, dim))
    n_lens = 0
    coincide = np.empty(n_pairs, dtype=np.int64)  # first members of pairs of one centre
    n_coincide = 0
    for a in range(P):
        for b in range(a + 1, P):
            _diff(ctr[b], ctr[a], z)
            nd = math.sqrt(_esum(z, z))
            if not nd > 1e-12:
                coincide[n_coincide] = a
                n_coincide += 1
                continue
            for d in range(dim):
                z[d] = z[d] / nd
            ec_a = _esum(z, ctr[a])
            far_i = (ec_a + rad[a]) - shr[a]
            near_j = (_esum(z, ctr[b]) - rad[b]) + shr[b]
            if near_j <= far_i:
                mid = 0.5 * (far_i + near_j)
                for d in range(dim):
                    lens[n_lens, d] = (ctr[a, d] - ec_a * z[d]) + mid * z[d]
                n_lens += 1
    for k in range(n_coincide):
        for d in range(dim):
            lens[n_lens, d] = ctr[coincide[k], d]
        n_lens += 1

    # the deepest common point: averaged projections onto the balls eroded by rho_t
    y = np.empty(dim)
    if n_lens:
        for d in range(dim):
            total = lens[0, d]
            for k in range(1, n_lens):
                total += lens[k, d]
            y[d] = total / n_lens
    else:
        for d in range(dim):
            y[d] = centroid[d]
    dist_p = np.empty(P)
    for _ in range(12 if P > 1 else 0):
        for p in range(P):
            _diff(y, ctr[p], z)
            dist_p[p] = math.sqrt(_esum(z, z))
            depth[p] = (dist_p[p] - rad[p]) + shr[p]
        count = 0
        for p in range(P):
            push = depth[p] + rho_t
            if not push > 0.0:
                continue
            norm = dist_p[p]
            for d in range(dim):
                unit = (y[d] - ctr[p, d]) / norm if norm > 1e-15 else e0[d]
                z2[d] = push * unit if count == 0 else z2[d] + push * unit
            count += 1
        if count == 0:
            break
        for d in range(dim):
            y[d] = y[d] - z2[d] / count
    common = y

    n_dirs = 1 + perps.shape[0]
    n_cand = 1 + n_lens + P + ((n_dirs + pushes.shape[0] + P) if with_side else 0)
    cand = np.empty((n_cand, dim))
    cand[0] = common
    cand[1 : 1 + n_lens] = lens[:n_lens]
    cand[1 + n_lens : 1 + n_lens + P] = ctr
    at = 1 + n_lens + P
    if with_side:
        worst = -np.inf
        dd = np.empty(P)
        for p in range(P):
            _diff(common, ctr[p], z)
            dd[p] = _esum(z, z)
            worst = max(worst, (math.sqrt(dd[p]) - rad[p]) + shr[p])
        if worst < -rho_min:
            # the exits of common + s e from every ball eroded by rho_t (_ray_depth_exit)
            for k in range(n_dirs):
                dirs_k = z2
                for d in range(dim):
                    dirs_k[d] = side[d] if k == 0 else perps[k - 1, d]
                s_min = np.inf
                for p in range(P):
                    r = (rad[p] - shr[p]) - rho_t
                    for d in range(dim):
                        z[d] = -(common[d] - ctr[p, d])
                    proj = _mdot(dirs_k, z)
                    disc = (proj * proj - dd[p]) + r * r
                    s_min = min(s_min, proj + math.sqrt(max(disc, 0.0)) if disc >= 0.0 else 0.0)
                reach = 0.85 * max(s_min, 0.0)
                for d in range(dim):
                    cand[at, d] = common[d] + reach * dirs_k[d]
                at += 1
        for k in range(pushes.shape[0]):
            scale = pushes[k, 0] * radius_c
            for d in range(dim):
                cand[at, d] = common[d] + scale * side[d]
            at += 1
        for p in range(P):
            scale = 0.5 * bound_radius[members[p]]
            for d in range(dim):
                cand[at, d] = ctr[p, d] + scale * side[d]
            at += 1

    # 4.-5. radii and scores; the first candidate of least score wins
    off = max(axis_clearance * radius_c, 1e-9)
    axis_scale = axis_weight * radius_c
    best_w = -1
    best_cost = np.inf
    best_rho = 0.0
    for c in range(at):
        # the score is hull growth (>= 0) + axis + side penalties + tie-break, summed in
        # that order; the terms after the growth do not depend on the radius. Rounding
        # is monotone, so the sum without the growth bounds the score from below: a
        # candidate whose bound is not below the best score cannot win (the first of
        # equal scores does), and its radius is not needed
        axis_pen = side_pen = 0.0
        if with_side:
            _diff(cand[c], origin, z)  # rel
            along_raw = _mdot(z, axis)
            along = min(max(along_raw, 0.0), seg_len)
            for d in range(dim):
                z2[d] = z[d] - along * axis[d]
            d_axis = math.sqrt(_esum(z2, z2))
            axis_pen = axis_scale * max(0.0, 1.0 - d_axis / off)
            for d in range(dim):
                z2[d] = z[d] - along_raw * axis[d]  # lateral
            side_pen = side_weight * max(0.0, -_mdot(z2, side))
        _diff(cand[c], common, z)
        tie = 1e-6 * math.sqrt(_esum(z, z))  # deterministic tie-break
        if best_w >= 0:
            low = 0.0
            if with_side:
                low += axis_pen
                low += side_pen
            low += tie
            if not low < best_cost:
                continue
        rho = _radius(
            cand[c], ctr, rad, shr, u0, cos_h, sin_h, valid, excluded, rho_t, rho_min, depth, z
        )
        if not rho >= rho_min:
            continue
        cost = max(depth[0] + rho, 0.0)  # hull growth, m
        for p in range(1, P):
            cost += max(depth[p] + rho, 0.0)
        if with_side:
            cost += axis_pen
            cost += side_pen
        cost += tie
        if best_w < 0 or cost < best_cost:  # the first of equal costs (argmin)
            best_w, best_cost, best_rho = c, cost, rho
    if best_w < 0:
        return False, common, 0.0, np.zeros((P, q_count, dim)), valid, side

    # 6. the winner's certificates
    center = cand[best_w].copy()
    seps = _separators(center, u0, cos_h, sin_h, excluded)
    return True, center, best_rho, seps, valid, side


@njit(cache=True, nogil=True, inline="always")
def _dot(u: np.ndarray, v: np.ndarray) -> float:
    """u . v summed from 0.0 in index order (as ``_build_kernels._dot``)."""
    s = 0.0
    for k in range(u.shape[0]):
        s += u[k] * v[k]
    return s


@njit(cache=True, nogil=True)
def sphere_hull_faces(
    a: np.ndarray,
    support: np.ndarray,
    shrink: np.ndarray,
    sphere_radius: np.ndarray,
    centers: np.ndarray,
    members: np.ndarray,
    kernel_center: np.ndarray,
    kernel_radius: float,
    simplex_support: np.ndarray,
    K: np.ndarray,
    separators: np.ndarray,
    valid: np.ndarray,
    pad: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Faces (P, F, n), offsets (P, F) and centre-to-kernel distances (P,) of the star
    hull of a cluster of spheres (``_Builder._sphere_star_hull``).

    Per piece CH(O_p ∪ K): the shared directions ``a`` (D, n), the body axes (the
    identity) and their opposites, the tip toward the kernel centre, one separating
    face per excluded point (``separators`` where ``valid``, else ``a[0]``). Offsets
    ``max(h_p(a) - shrink_p, h_K(a) + pad)``: the support of the kernel on the shared
    directions is ``a.c + rho max_k a.s_k`` (``simplex_support`` (D,): the unit
    simplex's), that of a ball on a unit face ``e.c + r - shrink``.
    """
    P, dim, D = members.shape[0], kernel_center.shape[0], a.shape[0]
    q = separators.shape[1]
    F = D + 2 * dim + 1 + q
    tip = D + 2 * dim
    A = np.empty((P, F, dim))
    nk = np.empty(P)
    # element by element (a row assignment costs more than its few elements here)
    for p in range(P):
        i = members[p]
        for j in range(D):
            for m in range(dim):
                A[p, j, m] = a[j, m]
        for k in range(dim):
            for m in range(dim):
                unit = 1.0 if m == k else 0.0
                A[p, D + k, m] = unit
                A[p, D + dim + k, m] = -unit  # -0.0 off the diagonal, as np.negative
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
    b = np.empty((P, F))
    k_base = np.empty(D)
    for j in range(D):
        dot = 0.0  # a_j . c summed from 0.0 in index order (_dot)
        for m in range(dim):
            dot += a[j, m] * kernel_center[m]
        k_base[j] = (dot + kernel_radius * simplex_support[j]) + pad
    for p in range(P):
        i = members[p]
        for j in range(D):
            b[p, j] = max(support[i, j] - shrink[i], k_base[j])
        ball = sphere_radius[i] - shrink[i]
        for f in range(D, F):
            lin = 0.0
            for m in range(dim):
                lin += A[p, f, m] * centers[i, m]
            top = -np.inf  # the support of the kernel points, max_k a . K_k (_dot)
            for k in range(K.shape[0]):
                dot = 0.0
                for m in range(dim):
                    dot += A[p, f, m] * K[k, m]
                top = max(top, dot)
            b[p, f] = max(lin + ball, top + pad)
    return A, b, nk


@njit(cache=True, nogil=True)
def sphere_cluster_proxy(
    members: np.ndarray,
    centers: np.ndarray,
    ball_radius: np.ndarray,
    bound_radius: np.ndarray,
    shrink: np.ndarray,
    outside: np.ndarray,
    inside: np.ndarray,
    excluded: np.ndarray,
    support: np.ndarray,
    velocities: np.ndarray,
    directions: np.ndarray,
    simplex: np.ndarray,
    simplex_support: np.ndarray,
    prev_center: np.ndarray,
    has_prev_center: bool,
    prev_side: np.ndarray,
    has_prev_side: bool,
    with_side: bool,
    origin: np.ndarray,
    axis: np.ndarray,
    perps: np.ndarray,
    pref: np.ndarray,
    has_pref: bool,
    tool: np.ndarray,
    has_tool: bool,
    pushes: np.ndarray,
    e0: np.ndarray,
    scalars: np.ndarray,
) -> tuple:
    """The kernel search and the star hull of a cluster of spheres, in one call.

    The steps of ``_Builder._fresh_proxy`` for a cluster of spheres, in their order:
    the members' centroid, :func:`sphere_kernel_search`, the kernel points (the unit
    ``simplex`` (n+1, n) scaled and moved to the kernel ball), :func:`sphere_hull_faces`,
    what :meth:`~swqp.starworld.hull.Proxy.star_hull` derives from them (reference
    point, base offsets, bounding radius) and the safety net's cheap test
    (``_Builder._separated``). Arguments as :func:`sphere_kernel_search` and
    :func:`sphere_hull_faces`, plus the table's ``inside`` (N, q) and ``velocities``
    (N, n); ``scalars``: polar_tol, face_margin, seg_len, rho_t, rho_min,
    axis_clearance, axis_weight, side_weight, pad and the cosine of the direction
    set's covering angle.

    Returns:
        found, the kernel centre, radius, separators, valid pairs and side (as
        :func:`sphere_kernel_search`); the kernel points K, faces A, offsets b, the
        reference point (the mean of K), the base offsets (a copy of the first D
        columns of b), the bounding-ball radius, m; whether every free excluded
        point is outside by its own separating face (else the full containment test
        decides); the members' velocities (P, n), whether any moves, whether they
        differ. Without a kernel the arrays after
        the search's are empty.
    """
    P, dim, D = members.shape[0], centers.shape[1], directions.shape[0]
    centroid = np.empty(dim)
    for d in range(dim):  # np.add.reduce over the rows, then / P
        total = centers[members[0], d]
        for p in range(1, P):
            total += centers[members[p], d]
        centroid[d] = total / P
    polar_tol, face_margin, seg_len, rho_t, rho_min = (
        scalars[0], scalars[1], scalars[2], scalars[3], scalars[4],
    )  # fmt: skip
    axis_clearance, axis_weight, side_weight, pad, cos_cover = (
        scalars[5], scalars[6], scalars[7], scalars[8], scalars[9],
    )  # fmt: skip
    found, center, radius, seps, valid, side = sphere_kernel_search(
        members, centers, ball_radius, bound_radius, shrink, outside, excluded, polar_tol,
        face_margin, centroid, prev_center, has_prev_center, prev_side, has_prev_side,
        with_side, origin, axis, perps, seg_len, pref, has_pref, tool, has_tool, rho_t,
        rho_min, axis_clearance, axis_weight, side_weight, pushes, e0,
    )  # fmt: skip
    if not found:
        none2, none1 = np.empty((0, dim)), np.empty(0)
        return (
            found, center, radius, seps, valid, side, none2, np.empty((0, 0, dim)),
            np.empty((0, 0)), none1, np.empty((0, 0)), 0.0, True, none2, False, False,
            np.empty((0, 0)),
        )  # fmt: skip
    # the kernel points: center + radius * simplex (kernel.kernel_points)
    K = np.empty((dim + 1, dim))
    for k in range(dim + 1):
        for d in range(dim):
            K[k, d] = center[d] + radius * simplex[k, d]
    A, b, nk = sphere_hull_faces(
        directions, support, shrink, ball_radius, centers, members, center, radius,
        simplex_support, K, seps, valid, pad,
    )  # fmt: skip
    ref = np.empty(dim)
    for d in range(dim):  # the centroid of K: np.add.reduce over the rows, then / (n + 1)
        total = K[0, d]
        for k in range(1, dim + 1):
            total += K[k, d]
        ref[d] = total / (dim + 1)
    # Proxy's face slacks b - A x_r, piece by piece (the BLAS call of numpy's stacked
    # product: the same bits)
    slack = np.empty_like(b)
    for p in range(P):
        slack[p] = b[p] - A[p] @ ref
    reach = -np.inf  # max_p (nk_p + R_p) + rho: the exact pieces' reach from the centre
    for p in range(P):
        reach = max(reach, (nk[p] + bound_radius[members[p]]) + radius)
    exact_radius = max(radius, reach)
    base_b = b[:, :D].copy()
    # the safety net's cheap test: every piece's separating face of each free point
    F, q_count = A.shape[1], excluded.shape[0]
    separated = True
    for s in range(q_count):
        free = True
        for p in range(P):
            if inside[members[p], s]:
                free = False
                break
        if not free:
            continue
        for p in range(P):
            f = F - q_count + s
            excess = 0.0
            for m in range(dim):
                excess += A[p, f, m] * excluded[s, m]
            if not (excess - b[p, f] > 1e-12 and valid[p, s]):
                separated = False
    member_velocities = np.empty((P, dim))
    moving = False
    for p in range(P):
        for d in range(dim):
            v = velocities[members[p], d]
            member_velocities[p, d] = v
            moving = moving or v != 0.0
    mixed = False
    if moving:
        for p in range(P):
            for d in range(dim):
                if not abs(member_velocities[p, d] - member_velocities[0, d]) <= 1e-12:
                    mixed = True
    return (
        found, center, radius, seps, valid, side, K, A, b, ref, base_b,
        exact_radius / cos_cover, separated, member_velocities, moving, mixed, slack,
    )  # fmt: skip


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every kernel of this module.

    With the argument types of ``_Builder._select_sphere_kernel``,
    ``_Builder._sphere_star_hull`` and ``_Builder._sphere_proxy``: writable C arrays
    (the table's arrays, the frame and the memory are all made by the build) but the
    read-only direction set, unit simplex and its support values, int64 members and
    Python floats and booleans; 2-D and 3-D scenes share the signatures.
    """
    centers = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0]])
    radius = np.array([0.2, 0.2])
    excluded = np.array([[0.0, 1.0, 0.0], [1.0, 1.0, 0.0]])
    vector = NO_VECTOR[3]
    sphere_kernel_search(
        np.arange(2, dtype=np.int64),
        centers,
        radius,
        radius.copy(),
        np.zeros(2),
        np.ones((2, 2), dtype=np.bool_),
        excluded,
        *GROWTH_BOUNDS,
        centers.mean(axis=0),
        vector,
        False,
        vector,
        False,
        True,
        excluded[0].copy(),
        np.array([1.0, 0.0, 0.0]),
        np.array([[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]),
        1.0,
        vector,
        False,
        vector,
        False,
        0.01,
        1e-4,
        0.3,
        2.0,
        0.25,
        np.array([0.25, 0.5, 0.75])[:, None],
        np.array([1.0, 0.0, 0.0]),
    )
    directions = _frozen(np.array([[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]))
    simplex = _frozen(np.eye(4, 3))
    simplex_support = _frozen(np.ones(3))
    support = np.ones((2, 3))
    members = np.arange(2, dtype=np.int64)
    seps = np.zeros((2, 2, 3))
    valid = np.ones((2, 2), dtype=np.bool_)
    sphere_hull_faces(
        directions, support, np.zeros(2), radius, centers, members, centers[0].copy(), 0.01,
        simplex_support, centers[:1].copy(), seps, valid, 1e-12,
    )  # fmt: skip
    sphere_cluster_proxy(
        members, centers, radius, radius.copy(), np.zeros(2), valid, ~valid, excluded, support,
        np.zeros((2, 3)), directions, simplex, simplex_support, vector, False, vector, False,
        True, excluded[0].copy(), np.array([1.0, 0.0, 0.0]), np.zeros((2, 3)), vector, False,
        vector, False, np.array([0.25, 0.5, 0.75])[:, None], np.array([1.0, 0.0, 0.0]),
        np.array([*GROWTH_BOUNDS, 1.0, 0.01, 1e-4, 0.3, 2.0, 0.25, 1e-12, 0.9]),
    )  # fmt: skip


def _frozen(v: np.ndarray) -> np.ndarray:
    """``v`` made read-only (the memoised arrays' signature)."""
    v.setflags(write=False)
    return v
