"""Compiled inner loops of the control step (numba), for the few queries whose cost
is the per-call overhead of many small numpy operations.

Each kernel here has a vectorised numpy counterpart that states the algorithm (and
is what the tests compare against); the kernel computes the same quantity entry by
entry, stopping each entry as soon as it has converged. Compilation happens once
per machine: ``cache=True`` keeps the machine code next to this file (or in
numba's user cache when that is not writable), and :func:`warm_up` -- called when
a :class:`~swqp.controller.Controller` is made -- loads or compiles every kernel
then, so that no control tick waits for the compiler.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _pieces_minimum(
    A: np.ndarray,
    b: np.ndarray,
    starts: np.ndarray,
    first: int,
    last: int,
    x0: np.ndarray,
    x1: np.ndarray,
    gap_m: float,
    max_cuts: int,
    alpha: np.ndarray,
    omega: np.ndarray,
    beta: np.ndarray,
) -> tuple[float, float, int, int, int, float]:
    """Certified lower bound of the distance from one segment [x0, x1] to pieces
    ``first .. last - 1`` of a flat face list (piece p: faces ``starts[p] .. starts[p+1]``
    of ``A`` (faces, n) and ``b`` (faces,)); see :func:`polytope_segment_distance`.

    ``alpha``, ``omega``, ``beta``: scratch of at least the largest face count.

    Returns:
        bound, witness t, piece (index into ``starts``), and the bound's gradient as
        ``mu a_face + (1 - mu) a_other`` (faces within the piece): at an end point
        the face active there (``other == face``, ``mu = 1``); at an interior
        minimum, a kink, the two faces whose tangents bound it, weighted so that
        their slopes along the segment cancel (then the bound moves with a motion of
        the witness point at exactly that rate, to first order: with one face alone
        it moved with that face only, and a link could come in along the other).
    """
    dim = A.shape[1]
    best = np.inf
    best_t = 0.0
    best_piece = first
    best_face = 0
    best_other = 0
    best_mu = 1.0
    for p in range(first, last):
        f0 = starts[p]
        n_f = starts[p + 1] - f0
        # face values at both ends, and their slopes along the segment
        if dim == 3:  # written out (the same sums, in the same order): ~2x faster
            x00, x01, x02 = x0[0], x0[1], x0[2]
            x10, x11, x12 = x1[0], x1[1], x1[2]
            for f in range(n_f):
                row = f0 + f
                a0, a1, a2 = A[row, 0], A[row, 1], A[row, 2]
                lo_v = -b[row] + a0 * x00
                lo_v += a1 * x01
                lo_v += a2 * x02
                hi_v = -b[row] + a0 * x10
                hi_v += a1 * x11
                hi_v += a2 * x12
                alpha[f] = lo_v
                omega[f] = hi_v
                beta[f] = hi_v - lo_v
        else:
            for f in range(n_f):
                lo_v = -b[f0 + f]
                hi_v = -b[f0 + f]
                for d in range(dim):
                    lo_v += A[f0 + f, d] * x0[d]
                    hi_v += A[f0 + f, d] * x1[d]
                alpha[f] = lo_v
                omega[f] = hi_v
                beta[f] = hi_v - lo_v
        face_lo = 0
        face_hi = 0
        for f in range(1, n_f):
            if alpha[f] > alpha[face_lo]:
                face_lo = f
            if omega[f] > omega[face_hi]:
                face_hi = f
        f_lo = alpha[face_lo]
        s_lo = omega[face_lo] - f_lo
        f_hi = omega[face_hi]
        s_hi = f_hi - alpha[face_hi]
        mu = 1.0
        if s_lo >= 0.0:  # increasing from t = 0: the minimum is there
            val, tt, face = f_lo, 0.0, face_lo
            other = face
        elif s_hi <= 0.0:  # still decreasing at t = 1
            val, tt, face = f_hi, 1.0, face_hi
            other = face
        else:
            t_lo, t_hi = 0.0, 1.0
            k_lo, k_hi = face_lo, face_hi  # the faces of the bracket's tangents
            tc = 0.0
            bound = f_lo
            for step in range(max_cuts + 1):
                # tangents at both bracket ends cross at tc; bound = their height
                tc = (f_hi - f_lo + s_lo * t_lo - s_hi * t_hi) / (s_lo - s_hi)
                tc = min(max(tc, t_lo), t_hi)
                bound = f_lo + s_lo * (tc - t_lo)
                k = 0
                top = alpha[0] + beta[0] * tc
                for f in range(1, n_f):
                    v = alpha[f] + beta[f] * tc
                    if v > top:
                        top = v
                        k = f
                f_c = alpha[k] + beta[k] * tc
                s_c = beta[k]
                if f_c - bound <= gap_m or step == max_cuts:
                    break
                if s_c < 0.0:  # the minimiser lies right of tc
                    t_lo, f_lo, s_lo, k_lo = tc, f_c, s_c, k
                else:
                    t_hi, f_hi, s_hi, k_hi = tc, f_c, s_c, k
            # the bound is where the tangents of k_lo (slope s_lo < 0) and k_hi
            # (s_hi >= 0) cross: its gradient is their combination with no slope in t
            face, other = k_lo, k_hi
            mu = s_hi / (s_hi - s_lo)
            val, tt = bound, tc
        if val < best:
            best = val
            best_t = tt
            best_piece = p
            best_face = face
            best_other = other
            best_mu = mu
    return best, best_t, best_piece, best_face, best_other, best_mu


@njit(cache=True, nogil=True)
def polytope_segment_distance(
    A: np.ndarray,
    b: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    gap_m: float,
    max_cuts: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Certified lower bound of the distance from m segments to a union of polytopes.

    Per piece ``P_i = {y : A_i y <= b_i}`` and segment ``p(t) = p0 + t (p1 - p0)``,
    ``f(t) = max_j (a_ij . p(t) - b_ij)`` is convex and piecewise linear; its minimum
    over [0, 1] is bracketed by the tangents at both ends and refined by cutting
    planes until the cut's bound is within ``gap_m`` of f (at most ``max_cuts``
    cuts). The segment's value is the smallest over the pieces (first on ties).

    Args:
        A: (P, F, n) face normals; b: (P, F) offsets.
        p0, p1: (m, n) segment end points.
        gap_m: convergence tolerance of the cuts, m.
        max_cuts: cap on the cuts per (segment, piece).

    Returns:
        (m,) bound, (m,) witness parameter t, (m,) piece and (m, n) the unit normal
        of the bound's gradient with respect to a motion of the witness point (a
        face normal, or at a kink the combination of the two faces there:
        :func:`_pieces_minimum`, :func:`_combined_normal`).
    """
    n_p, n_f, dim = A.shape
    m = p0.shape[0]
    flat_a = np.ascontiguousarray(A).reshape((n_p * n_f, dim))
    flat_b = np.ascontiguousarray(b).reshape(n_p * n_f)
    starts = np.arange(n_p + 1) * n_f
    value = np.empty(m)
    t_out = np.empty(m)
    piece_out = np.zeros(m, dtype=np.int64)
    normal = np.empty((m, dim))
    alpha = np.empty(n_f)  # f_j(0)
    omega = np.empty(n_f)  # f_j(1)
    beta = np.empty(n_f)  # slopes
    for s in range(m):
        val, tt, piece, face, other, mu = _pieces_minimum(
            flat_a,
            flat_b,
            starts,
            0,
            n_p,
            p0[s],
            p1[s],
            gap_m,
            max_cuts,
            alpha,
            omega,
            beta,
        )
        value[s], t_out[s], piece_out[s] = val, tt, piece
        _combined_normal(flat_a, starts[piece], face, other, mu, normal[s])
    return value, t_out, piece_out, normal


#: a kink's combined gradient shorter than this (its faces more than ~150 degrees
#: apart: the segment runs through the piece) gives its first face as the normal
KINK_MIN_NORM = 0.25


@njit(cache=True, nogil=True)
def _combined_normal(
    A: np.ndarray, start: int, face: int, other: int, mu: float, out: np.ndarray
) -> None:
    """The unit normal of a bound's gradient ``g = mu A[start + face] + (1 - mu)
    A[start + other]``: ``g / |g|`` (the face itself when ``face == other``).

    The bound moves at ``|g| <= 1`` times the unit normal's rate, so a link row on the
    unit normal is conservative while the link approaches (its rate bound is < 0)
    and still pushes it out inside the safety distance. Below :data:`KINK_MIN_NORM`
    the direction is ill-defined and the first face is used instead.
    """
    dim = out.shape[0]
    if face != other:
        norm2 = 0.0
        for d in range(dim):
            out[d] = mu * A[start + face, d] + (1.0 - mu) * A[start + other, d]
            norm2 += out[d] * out[d]
        norm = np.sqrt(norm2)
        if norm >= KINK_MIN_NORM:
            for d in range(dim):
                out[d] /= norm
            return
    for d in range(dim):
        out[d] = A[start + face, d]


@njit(cache=True, nogil=True)
def hull_capsule_pairs(
    a: np.ndarray,
    seg: np.ndarray,
    capsule_radii: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    starts: np.ndarray,
    pieces: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    reach_m: float,
    gap_m: float,
    max_cuts: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(capsule, piece) pairs closer than ``reach_m``, for several unions of polytopes at once.

    Hull h is pieces ``pieces[h] .. pieces[h+1]`` of the flat face list (``A``
    (faces, n), ``b`` (faces,), piece p = faces ``starts[p] .. starts[p+1]``) inside
    the ball (``centers[h]``, ``radii[h]``). Per hull, the capsules the ball test
    (:func:`capsules_near_ball`) keeps get, for every piece, the certified segment
    bound of :func:`polytope_segment_distance` to segment ``a[i] + t seg[i]``, minus
    the capsule radius. A union is at least d away exactly when every piece is, so
    each piece within reach is a pair of its own: one row for the nearest piece only
    lets two near-tied pieces take turns as the nearest while the other lets the
    capsule in. Pairs come hull by hull, capsule by capsule, pieces in order: the
    same values, in the same order, as :func:`polytope_segment_distance` called per
    piece, hull by hull.

    Returns:
        (k,) capsule rows, (k,) hull rows, (k,) distances, (k,) t, (k, n) normals.
    """
    c, dim = a.shape
    h_count = centers.shape[0]
    most = 1
    for p in range(starts.shape[0] - 1):
        most = max(most, starts[p + 1] - starts[p])
    alpha = np.empty(most)
    omega = np.empty(most)
    beta = np.empty(most)
    end = np.empty(dim)
    size = c * max(starts.shape[0] - 1, 1)
    rows_c = np.empty(size, dtype=np.int64)
    rows_h = np.empty(size, dtype=np.int64)
    dist = np.empty(size)
    t_out = np.empty(size)
    normal = np.empty((size, dim))
    k = 0
    for h in range(h_count):
        for i in range(c):
            if not _near_ball(a, seg, capsule_radii, i, centers[h], radii[h], reach_m):
                continue
            for d in range(dim):
                end[d] = a[i, d] + seg[i, d]
            for p in range(pieces[h], pieces[h + 1]):
                val, tt, piece, face, other, mu = _pieces_minimum(
                    A, b, starts, p, p + 1, a[i], end, gap_m, max_cuts, alpha, omega, beta,
                )  # fmt: skip
                gap = val - capsule_radii[i]
                if gap < reach_m:
                    rows_c[k] = i
                    rows_h[k] = h
                    dist[k] = gap
                    t_out[k] = tt
                    _combined_normal(A, starts[piece], face, other, mu, normal[k])
                    k += 1
    return rows_c[:k], rows_h[:k], dist[:k], t_out[:k], normal[:k]


@njit(cache=True, nogil=True)
def capsule_sphere_pairs(
    a: np.ndarray,
    seg: np.ndarray,
    capsule_radii: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    reach_m: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(capsule, sphere) pairs whose surface distance is below ``reach_m``, closed form.

    Segment i is ``a[i] + t seg[i]``, t in [0, 1]; the witness t is the projection
    of the centre, clamped. Normals point from the centre to the witness ((1, 0, 0)
    when they coincide). Pairs come capsule by capsule, spheres in order.

    Returns:
        (k,) capsule rows, (k,) sphere rows, (k,) distances, (k,) t, (k, n) normals.
    """
    c, dim = a.shape
    s = centers.shape[0]
    rows_c = np.empty(c * s, dtype=np.int64)
    rows_s = np.empty(c * s, dtype=np.int64)
    dist = np.empty(c * s)
    t_out = np.empty(c * s)
    normal = np.zeros((c * s, dim))
    diff = np.empty(dim)
    k = 0
    for i in range(c):
        length2 = 0.0
        for d in range(dim):
            length2 += seg[i, d] * seg[i, d]
        safe = length2 if length2 > 0.0 else 1.0
        for j in range(s):
            dot = 0.0
            for d in range(dim):
                dot += (centers[j, d] - a[i, d]) * seg[i, d]
            t = min(max(dot / safe, 0.0), 1.0)
            norm2 = 0.0
            for d in range(dim):
                diff[d] = t * seg[i, d] - (centers[j, d] - a[i, d])
                norm2 += diff[d] * diff[d]
            norm = np.sqrt(norm2)
            close = norm - radii[j] - capsule_radii[i]
            if close < reach_m:
                rows_c[k] = i
                rows_s[k] = j
                dist[k] = close
                t_out[k] = t
                if norm > 1e-12:
                    for d in range(dim):
                        normal[k, d] = diff[d] / norm
                else:
                    normal[k, 0] = 1.0
                k += 1
    return rows_c[:k], rows_s[:k], dist[:k], t_out[:k], normal[:k]


@njit(cache=True, nogil=True)
def capsules_near_ball(
    a: np.ndarray,
    seg: np.ndarray,
    capsule_radii: np.ndarray,
    center: np.ndarray,
    radius: float,
    reach_m: float,
) -> np.ndarray:
    """Rows of the capsules whose surface comes closer than ``reach_m`` to a ball.

    A lower bound of the distance to any set inside the ball (the cull before a
    set's own, costlier, segment distance).
    """
    c = a.shape[0]
    out = np.empty(c, dtype=np.int64)
    k = 0
    for i in range(c):
        if _near_ball(a, seg, capsule_radii, i, center, radius, reach_m):
            out[k] = i
            k += 1
    return out[:k]


@njit(cache=True, nogil=True)
def _near_ball(
    a: np.ndarray,
    seg: np.ndarray,
    capsule_radii: np.ndarray,
    i: int,
    center: np.ndarray,
    radius: float,
    reach_m: float,
) -> bool:
    """Whether capsule i's surface comes closer than ``reach_m`` to the ball."""
    dim = a.shape[1]
    length2 = 0.0
    dot = 0.0
    for d in range(dim):
        length2 += seg[i, d] * seg[i, d]
        dot += (center[d] - a[i, d]) * seg[i, d]
    t = min(max(dot / (length2 if length2 > 0.0 else 1.0), 0.0), 1.0)
    gap2 = 0.0
    for d in range(dim):
        g = a[i, d] + t * seg[i, d] - center[d]
        gap2 += g * g
    return np.sqrt(gap2) - radius - capsule_radii[i] < reach_m


@njit(cache=True, nogil=True)
def robot_points(
    x: np.ndarray,
    p0: np.ndarray,
    p1: np.ndarray,
    movable: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    points: np.ndarray,
    keep: np.ndarray,
) -> None:
    """The end effector and three points per movable capsule axis, and which lie outside
    every sphere.

    Writes ``points`` (1 + 3m, n): ``x``, then the axis starts, mid-points and ends of
    capsules ``movable`` (m,); ``keep[p]``: point p is strictly outside every sphere
    (``centers`` (s, n), ``radii`` (s,)); the end effector is always kept.
    """
    m = movable.shape[0]
    dim = x.shape[0]
    for d in range(dim):
        points[0, d] = x[d]
    for k in range(m):
        c = movable[k]
        for d in range(dim):
            points[1 + k, d] = p0[c, d]
            points[1 + 2 * m + k, d] = p1[c, d]
            points[1 + m + k, d] = (p0[c, d] + p1[c, d]) * 0.5
    keep[0] = True
    for p in range(1, points.shape[0]):
        outside = True
        for j in range(centers.shape[0]):
            norm2 = 0.0
            for d in range(dim):
                g = points[p, d] - centers[j, d]
                norm2 += g * g
            if not np.sqrt(norm2) - radii[j] > 0.0:
                outside = False
                break
        keep[p] = outside


@njit(cache=True, nogil=True)
def polish_active_set(
    P: np.ndarray,
    c: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    max_changes: int,
) -> tuple[bool, np.ndarray, np.ndarray]:
    """The active-set polish of :func:`swqp.qp.solver._polish`, compiled (see there).

    The KKT solves are LAPACK's gesv (as there), so the same active set gives the
    same bits. Returns (certified, x, multipliers in OSQP's sign convention).
    """
    n = x.shape[0]
    rows_total = lower.shape[0]
    z = A @ x
    at_lower = (z - lower) < -y
    at_upper = ((upper - z) < y) & ~at_lower
    for _ in range(max_changes):
        rows = np.nonzero(at_lower | at_upper)[0]
        m = rows.shape[0]
        kkt = np.zeros((n + m, n + m))
        kkt[:n, :n] = P
        wanted = np.empty(n + m)
        wanted[:n] = -c
        sign = np.empty(m)
        for k in range(m):
            r = rows[k]
            for j in range(n):
                kkt[j, n + k] = A[r, j]
                kkt[n + k, j] = A[r, j]
            if at_lower[r]:
                wanted[n + k] = lower[r]
                sign[k] = 1.0 - (1.0 if at_upper[r] else 0.0)
            else:
                wanted[n + k] = upper[r]
                sign[k] = -1.0
        try:
            sol = np.linalg.solve(kkt, wanted)
        except Exception:  # noqa: BLE001 - singular: least squares, checked below
            sol = np.linalg.lstsq(kkt, wanted)[0]
        if not np.isfinite(sol).all():
            return False, x, y
        # a nearly singular set can come back solved badly: only a solution of its
        # own system counts
        residual = np.abs(kkt @ sol - wanted)
        if (residual > 1e-9 * (np.abs(kkt) @ np.abs(sol) + np.abs(wanted)) + 1e-12).any():
            return False, x, y
        xp = sol[:n].copy()
        zp = A @ xp
        scale = 1e-9 * (1.0 + np.abs(zp))
        viol_low = lower - zp - scale
        viol_up = zp - upper - scale
        for k in range(m):
            viol_low[rows[k]] = 0.0
            viol_up[rows[k]] = 0.0
        if m:
            wrong = sign * sol[n:]  # a multiplier of the wrong sign is > 0
            worst = int(np.argmax(wrong))
            if wrong[worst] > 1e-9:
                at_lower[rows[worst]] = False
                at_upper[rows[worst]] = False
                continue
        i_low = int(np.argmax(viol_low))
        i_up = int(np.argmax(viol_up))
        if viol_low[i_low] <= 0.0 and viol_up[i_up] <= 0.0:
            multipliers = np.zeros(rows_total)
            for k in range(m):
                multipliers[rows[k]] = sol[n + k]
            return True, xp, multipliers
        if viol_low[i_low] >= viol_up[i_up]:
            at_lower[i_low] = True
        else:
            at_upper[i_up] = True
    return False, x, y


@njit(cache=True, nogil=True)
def damper_rows(
    p0: np.ndarray,
    p1: np.ndarray,
    capsule: np.ndarray,
    t: np.ndarray,
    normal: np.ndarray,
    origins: np.ndarray,
    jv: np.ndarray,
    jw: np.ndarray,
    witness: np.ndarray,
    matrix: np.ndarray,
) -> None:
    """The distance rows' witness points and ``n^T J_p(w)``, row by row.

    The batched expression of :func:`swqp.qp.distance.distance_rows`, entry by entry
    in the same order (the same bits): ``w = p0 + t (p1 - p0)`` of the row's capsule,
    ``n^T J_p(w) = n^T J_v - (n x (w - o))^T J_w``. Writes ``witness`` (k, 3) and
    ``matrix`` (k, nv).
    """
    nv = jv.shape[2]
    lever = np.empty(3)
    arm = np.empty(3)
    for r in range(capsule.shape[0]):
        c = capsule[r]
        for d in range(3):
            start = p0[c, d]
            witness[r, d] = start + t[r] * (p1[c, d] - start)
            arm[d] = witness[r, d] - origins[r, d]
        lever[0] = normal[r, 1] * arm[2] - normal[r, 2] * arm[1]
        lever[1] = normal[r, 2] * arm[0] - normal[r, 0] * arm[2]
        lever[2] = normal[r, 0] * arm[1] - normal[r, 1] * arm[0]
        for j in range(nv):
            linear = 0.0
            angular = 0.0
            for d in range(3):
                linear += normal[r, d] * jv[r, d, j]
                angular += lever[d] * jw[r, d, j]
            matrix[r, j] = linear - angular


@njit(cache=True, nogil=True)
def joint_box(
    q: np.ndarray,
    qdot_prev: np.ndarray,
    dt: float,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    margin_rad: float,
    gain: float,
    lower: np.ndarray,
    upper: np.ndarray,
    relaxed: np.ndarray,
) -> None:
    """The joint-velocity box of :func:`swqp.qp.limits.joint_velocity_bounds`, joint by
    joint with the same operations in the same order (the same bits). Writes
    ``lower``, ``upper`` and ``relaxed`` (nv,)."""
    hard = np.empty(2)
    for j in range(q.shape[0]):
        for side in range(2):
            room = (q_max[j] - margin_rad) - q[j] if side == 0 else q[j] - (q_min[j] + margin_rad)
            brake = np.sqrt(2.0 * a_max[j] * max(room, 0.0))
            closing = gain * room / dt
            toward = min(closing, brake)
            if room < 0.0:  # inside the margin band: push back out, at most v_max
                toward = max(closing, -v_max[j])
            hard[side] = min(toward, v_max[j])
        hard_upper = hard[0]
        hard_lower = -hard[1]
        low = max(hard_lower, qdot_prev[j] - a_max[j] * dt)
        up = min(hard_upper, qdot_prev[j] + a_max[j] * dt)
        relaxed[j] = low > up
        if low > up:  # acceleration gives way
            nearest = min(max(qdot_prev[j], hard_lower), hard_upper)
            low = min(nearest, hard_upper)
            up = max(nearest, hard_lower)
        lower[j] = low
        upper[j] = up


#: dual_active_set's outcomes
DUAL_OPTIMAL = 1
DUAL_INFEASIBLE = -1
DUAL_FAILED = 0
#: dual_active_set: the constraint to add counts as dependent on the active set when
#: its primal direction's curvature ``z.n`` is at most this fraction of ``n' H n``
#: (for an exactly dependent one, ``z.n`` is rounding: up to ~1e-9 of ``n' H n`` was
#: measured at Panda vertices with duplicate link rows, where 1e-10 took the
#: rounding for a step and came back with multipliers ~1e11)
DEPENDENT_CURVATURE = 1e-8


@njit(cache=True, nogil=True)
def _side(A: np.ndarray, lower: np.ndarray, upper: np.ndarray, j: int, rows: int, x: np.ndarray):
    """One-sided constraint j of ``lower <= A x <= upper`` as ``n.x >= b``: (b, n.x - b).

    j < rows: the lower side of row j (``a.x >= l``); else the upper side of row
    j - rows (``-a.x >= -u``).
    """
    r = j if j < rows else j - rows
    sign = 1.0 if j < rows else -1.0
    bound = lower[r] if j < rows else -upper[r]
    value = 0.0
    for i in range(x.shape[0]):
        value += A[r, i] * x[i]
    return bound, sign * value - bound


@njit(cache=True, nogil=True)
def _gram_solve(
    N: np.ndarray, H: np.ndarray, q: int, rhs: np.ndarray, HN: np.ndarray, L: np.ndarray
) -> tuple[bool, np.ndarray]:
    """Solve ``(N_q H N_q^T) r = rhs`` for the first q rows of N, by Cholesky: (ok, r).

    Also leaves ``HN[:, :q] = H N_q^T``. Not ok when the Gram matrix is not
    numerically positive definite (the rows are dependent). Small dense loops: q, n
    <= ~10.
    """
    n = H.shape[0]
    for i in range(n):
        for k in range(q):
            acc = 0.0
            for j in range(n):
                acc += H[i, j] * N[k, j]
            HN[i, k] = acc
    for a in range(q):
        for b in range(a + 1):
            acc = 0.0
            for j in range(n):
                acc += N[a, j] * HN[j, b]
            L[a, b] = acc
    scale = 0.0
    r = np.empty(q)
    for a in range(q):
        scale = max(scale, L[a, a])
    for a in range(q):  # in place: L[a, :a + 1] becomes the Cholesky factor's row
        for b in range(a + 1):
            acc = L[a, b]
            for m in range(b):
                acc -= L[a, m] * L[b, m]
            if a == b:
                if acc <= 1e-13 * scale:
                    return False, r
                L[a, a] = np.sqrt(acc)
            else:
                L[a, b] = acc / L[b, b]
    for a in range(q):
        acc = rhs[a]
        for m in range(a):
            acc -= L[a, m] * r[m]
        r[a] = acc / L[a, a]
    for a in range(q - 1, -1, -1):
        acc = r[a]
        for m in range(a + 1, q):
            acc -= L[m, a] * r[m]
        r[a] = acc / L[a, a]
    return True, r


@njit(cache=True, nogil=True)
def box_guess(
    P: np.ndarray,
    c: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    x_guess: np.ndarray,
    y_guess: np.ndarray,
) -> None:
    """A guess for :func:`dual_active_set` without a last answer: the box's bounds that
    the unconstrained optimum ``-P^-1 c`` crosses, active.

    Writes ``x_guess`` (n,), that optimum clipped to the box (the first n entries of
    ``lower``, ``upper``), and ``y_guess[:n]``: -1 where it was below the box, +1
    above, else 0 (OSQP's sign convention, as dual_active_set reads a guess).
    """
    n = c.shape[0]
    x = np.linalg.solve(P, -c)
    for i in range(n):
        if x[i] < lower[i]:
            x_guess[i] = lower[i]
            y_guess[i] = -1.0
        elif x[i] > upper[i]:
            x_guess[i] = upper[i]
            y_guess[i] = 1.0
        else:
            x_guess[i] = x[i]
            y_guess[i] = 0.0


@njit(cache=True, nogil=True)
def dual_active_set(
    P: np.ndarray,
    c: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    x_guess: np.ndarray,
    y_guess: np.ndarray,
    max_steps: int,
) -> tuple[int, np.ndarray, np.ndarray]:
    """The strictly convex QP ``min 1/2 x'Px + c'x  s.t.  lower <= A x <= upper``, by
    the dual active-set method of Goldfarb and Idnani (1983), started from a guess.

    Each two-sided row is two one-sided constraints ``n.x >= b`` (bounds beyond
    +-1e29 are absent). The method keeps x the optimum of the problem restricted
    to an active set W of linearly independent constraints, with multipliers
    ``u >= 0``; each step takes the most violated constraint p and moves x and u
    along the primal and dual directions of W + p until p is met (p joins W) or
    a multiplier of W reaches zero (that constraint leaves, the step goes on). It
    ends at the optimum when nothing is violated, or proves the problem
    infeasible when p can be met by neither (p depends on W with multipliers of
    the wrong sign: a Farkas certificate, checked here over the bounded variables).
    The directions come from the Cholesky factor of ``N H N^T`` (N: W's normals,
    H = P^-1), recomputed per step: W holds at most n constraints, n ~ 8 here.

    The start: W is the guess's active set (x_guess, y_guess in OSQP's sign
    convention, as :func:`polish_active_set` reads them); constraints whose
    multipliers come out negative leave one by one, and a singular start is
    replaced by the empty set (the unconstrained optimum), so the start is
    always dual feasible. From the last tick's answer most ticks end at the start.

    Returns:
        (outcome, x, y): ``DUAL_OPTIMAL`` with the optimum and its multipliers (OSQP's
        convention: < 0 on a lower bound, > 0 on an upper one), ``DUAL_INFEASIBLE``,
        or ``DUAL_FAILED`` (``max_steps`` reached, or numerically singular), with
        x_guess, y_guess.
    """
    n = c.shape[0]
    rows = lower.shape[0]
    big = 1e29
    H = np.linalg.inv(P)  # P: n x n, positive definite
    x_unc = np.empty(n)
    for i in range(n):
        acc = 0.0
        for j in range(n):
            acc -= H[i, j] * c[j]
        x_unc[i] = acc
    # the active set: one-sided constraint ids, their normals (rows of N) and multipliers
    act = np.empty(n, np.int64)
    N = np.empty((n, n))
    u = np.zeros(n)
    HN = np.empty((n, n))
    L = np.empty((n, n))
    q = 0
    for r in range(rows):
        if q == n:
            break
        z = 0.0
        for i in range(n):
            z += A[r, i] * x_guess[i]
        if lower[r] > -big and (z - lower[r]) < -y_guess[r]:
            act[q] = r
            q += 1
        elif upper[r] < big and (upper[r] - z) < y_guess[r]:
            act[q] = rows + r
            q += 1
    x = x_unc.copy()
    # start: the optimum on W, dropping negative multipliers (and a singular W)
    gap = np.empty(n)
    while q > 0:
        for k in range(q):
            j = act[k]
            r = j if j < rows else j - rows
            sign = 1.0 if j < rows else -1.0
            bound = lower[r] if j < rows else -upper[r]
            acc = bound
            for i in range(n):
                N[k, i] = sign * A[r, i]
                acc -= N[k, i] * x_unc[i]
            gap[k] = acc
        ok, lam = _gram_solve(N, H, q, gap, HN, L)
        if not ok:  # dependent guessed rows: start empty
            q = 0
            break
        worst = int(np.argmin(lam))
        if lam[worst] >= 0.0:
            for i in range(n):
                acc = x_unc[i]
                for k in range(q):
                    acc += HN[i, k] * lam[k]
                x[i] = acc
            for k in range(q):
                u[k] = lam[k]
            break
        act[worst] = act[q - 1]
        q -= 1
    if q == 0:
        x = x_unc.copy()
    normal = np.empty(n)
    Hn = np.empty(n)
    z = np.empty(n)
    w = np.empty(n)
    for _ in range(max_steps):
        # the most violated constraint (relative to its scale)
        p = -1
        worst_s = 0.0
        for j in range(2 * rows):
            r = j if j < rows else j - rows
            if (j < rows and lower[r] <= -big) or (j >= rows and upper[r] >= big):
                continue
            inside = False
            for k in range(q):
                if act[k] == j:
                    inside = True
                    break
            if inside:
                continue
            bound, s = _side(A, lower, upper, j, rows, x)
            tol = 1e-9 * (1.0 + abs(bound))
            if s < -tol and s < worst_s:
                worst_s = s
                p = j
        if p < 0:
            y = np.zeros(rows)
            for k in range(q):
                j = act[k]
                if j < rows:
                    y[j] = -u[k]
                else:
                    y[j - rows] = u[k]
            return DUAL_OPTIMAL, x, y
        rp = p if p < rows else p - rows
        sign_p = 1.0 if p < rows else -1.0
        for i in range(n):
            normal[i] = sign_p * A[rp, i]
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc += H[i, j] * normal[j]
            Hn[i] = acc
        nHn = 0.0
        for i in range(n):
            nHn += normal[i] * Hn[i]
        u_p = 0.0
        added = False
        for _inner in range(n + 1):
            if q > 0:
                for k in range(q):
                    acc = 0.0
                    for i in range(n):
                        acc += N[k, i] * Hn[i]
                    w[k] = acc
                ok, r_dir = _gram_solve(N, H, q, w, HN, L)
                if not ok:
                    return DUAL_FAILED, x_guess, y_guess
                for i in range(n):
                    acc = Hn[i]
                    for k in range(q):
                        acc -= HN[i, k] * r_dir[k]
                    z[i] = acc
            else:
                r_dir = np.zeros(0)
                for i in range(n):
                    z[i] = Hn[i]
            zn = 0.0
            for i in range(n):
                zn += z[i] * normal[i]
            bound_p, s_p = _side(A, lower, upper, p, rows, x)
            t2 = np.inf
            # p's step length; none when p depends on W (z = 0, always so for q = n)
            if q < n and zn > DEPENDENT_CURVATURE * nHn:
                t2 = -s_p / zn
            t1 = np.inf
            k_out = -1
            for k in range(q):
                if r_dir[k] > 1e-12:
                    ratio = u[k] / r_dir[k]
                    if ratio < t1:
                        t1 = ratio
                        k_out = k
            if t1 == np.inf and t2 == np.inf:
                # p = N' r with r <= 0: check the certificate lam = (1 on p, -r on W)
                g = normal.copy()
                demand = bound_p
                for k in range(q):
                    j = act[k]
                    for i in range(n):
                        g[i] -= r_dir[k] * N[k, i]
                    r = j if j < rows else j - rows
                    demand -= r_dir[k] * (lower[r] if j < rows else -upper[r])
                # max of g.x over the box rows (the first n rows bound every variable)
                reach = 0.0
                for i in range(n):
                    reach += max(g[i] * lower[i], g[i] * upper[i])
                if rows >= n and demand > reach + 1e-9 * (1.0 + abs(demand)):
                    return DUAL_INFEASIBLE, x_guess, y_guess
                return DUAL_FAILED, x_guess, y_guess
            t = min(t1, t2)
            if t2 < np.inf:
                for i in range(n):
                    x[i] += t * z[i]
            for k in range(q):
                u[k] -= t * r_dir[k]
            u_p += t
            if t2 <= t1:
                act[q] = p
                u[q] = u_p
                for i in range(n):
                    N[q, i] = normal[i]
                q += 1
                added = True
                break
            # a multiplier of W reached zero: that constraint leaves, the step goes on
            q -= 1
            act[k_out] = act[q]
            u[k_out] = u[q]
            for i in range(n):
                N[k_out, i] = N[q, i]
        if not added:
            return DUAL_FAILED, x_guess, y_guess
    return DUAL_FAILED, x_guess, y_guess


@njit(cache=True, nogil=True)
def free_point_certificate(
    points: np.ndarray,
    skip: np.ndarray,
    center: np.ndarray,
    radius: float,
    A: np.ndarray,
    b: np.ndarray,
    face_scale: float,
) -> tuple[bool, float]:
    """Reuse certificate of a hull proxy's stored polytopes for its free excluded points.

    Every point not in ``skip`` must be beyond the bounding ball (center, radius) or
    outside every piece ``{y : A_i y <= b_i}`` by more than 1e-12 (some face with
    ``a.x - b > 1e-12``). Also returns how far the points may move and still pass:
    the smallest of the gaps to the ball and of ``(min over pieces of max over faces
    (a.x - b) - 1e-12) / face_scale`` (``face_scale``: the largest face-normal norm).

    Returns:
        (certified, margin in m; 0 when not certified, inf without free points).
    """
    q, dim = points.shape
    n_p, n_f, _ = A.shape
    margin = np.inf
    r2 = radius * radius
    for i in range(q):
        if skip[i]:
            continue
        d2 = 0.0
        for d in range(dim):
            g = points[i, d] - center[d]
            d2 += g * g
        if d2 > r2:
            margin = min(margin, np.sqrt(d2) - radius)
            continue
        worst = np.inf
        for p in range(n_p):
            best = -np.inf
            for f in range(n_f):
                e = -b[p, f]
                for d in range(dim):
                    e += A[p, f, d] * points[i, d]
                best = max(best, e)
            worst = min(worst, best)
        if not worst > 1e-12:
            return False, 0.0
        margin = min(margin, (worst - 1e-12) / face_scale)
    return True, margin


@njit(cache=True, nogil=True, error_model="numpy")
def ellipsoid_closest(
    z: np.ndarray, axes: np.ndarray, max_iter: int
) -> tuple[np.ndarray, np.ndarray]:
    """:meth:`swqp.Ellipsoid._closest` compiled: signed distance and outward normal of
    body-frame points ``z`` (m, n) to the ellipsoid of semi-axes ``axes`` (see there for
    the bracketed Newton iteration and the degenerate closed form). Each point stops
    when its own step is below 1e-14 relative (the numpy version iterates all points
    until the last has converged: the results agree to rounding).
    """
    m, dim = z.shape
    a2 = axes * axes
    a2min = a2.min()
    delta = a2 - a2min
    dmax = delta.max()
    floor = 1e-100 * a2min
    shortest = 0
    while delta[shortest] != 0.0:
        shortest += 1
    sd = np.empty(m)
    normal = np.empty((m, dim))
    w = np.empty(dim)
    y = np.empty(dim)
    for i in range(m):
        wsum = 0.0
        level = 0.0
        lo = -np.inf
        for k in range(dim):
            w[k] = (axes[k] * z[i, k]) ** 2
            wsum += w[k]
            level += z[i, k] * z[i, k] / a2[k]
            lo = max(lo, np.sqrt(w[k]) - delta[k])
        root_wsum = np.sqrt(wsum)
        hi = a2min if level <= 1.0 else max(root_wsum, floor)
        lo = min(max(max(lo, root_wsum - dmax), floor), hi)
        u = hi
        for _ in range(max_iter):
            s = 0.0
            t = 0.0
            for k in range(dim):
                den = u + delta[k]
                r = w[k] / (den * den)
                s += r
                t += r / den
            new = u + s * (np.sqrt(s) - 1.0) / t
            if not new >= lo:  # also NaN (w = 0 at the centre), as np.fmax
                new = lo
            step = new - u
            u = new
            if abs(step) <= 1e-14 * u:
                break
        if u <= floor:  # no root in u > 0: the medial disc of the shortest axes
            rest = 1.0
            for k in range(dim):
                if delta[k] != 0.0:
                    y[k] = a2[k] * z[i, k] / delta[k]
                    rest -= (y[k] / axes[k]) ** 2
                else:
                    y[k] = 0.0
            y[shortest] = axes[shortest] * np.sqrt(max(rest, 0.0))
            dist2 = 0.0
            nrm2 = 0.0
            for k in range(dim):
                dist2 += (z[i, k] - y[k]) ** 2
                nrm2 += (y[k] / a2[k]) ** 2
            sd[i] = -np.sqrt(dist2)
            nrm = np.sqrt(nrm2)
            for k in range(dim):
                normal[i, k] = y[k] / a2[k] / nrm if nrm > 1e-15 else (1.0 if k == 0 else 0.0)
            continue
        nrm2 = 0.0
        for k in range(dim):
            y[k] = z[i, k] / (u + delta[k])
            nrm2 += y[k] * y[k]
        nrm = np.sqrt(nrm2)
        sd[i] = (u - a2min) * nrm
        for k in range(dim):
            normal[i, k] = y[k] / nrm
    return sd, normal


@njit(cache=True, nogil=True)
def tick_objective(
    target: np.ndarray,
    rotation: np.ndarray,
    jv: np.ndarray,
    jw: np.ndarray,
    v_des: np.ndarray,
    q: np.ndarray,
    q_nominal: np.ndarray,
    weights: np.ndarray,
    distance: np.ndarray,
    matrix: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, bool]:
    """The QP objective of a control tick, as :func:`swqp.qp.objective.tick_objective`
    composes it from its numpy functions, with the same operations in the same order
    and the same matrix layouts (so the same BLAS and LAPACK calls: the same bits).

    ``weights``: orientation gain, tracking, orientation, posture weights, posture
    gain, damping weight, body-repulsion weight, safety and influence distances.
    ``jv``, ``jw``: (3, nv) C-contiguous rows of the end-effector Jacobian.
    Returns ``(H, c, ok)``; ``ok`` is False (and H, c unset) when J J^T is not
    finite, which the numpy path handles.
    """
    orientation_gain, tw, ow, pw, pg, dw, bw, safety, influence = (
        weights[0], weights[1], weights[2], weights[3], weights[4], weights[5], weights[6],
        weights[7], weights[8],
    )  # fmt: skip
    nv = q.shape[0]
    gram = jv @ jv.T
    for d in range(3):
        gram[d, d] += 1e-6
    for i in range(3):
        for j in range(3):
            if not np.isfinite(gram[i, j]):
                return np.empty((nv, nv)), np.empty(nv), False
    # tracking_objective
    H = tw * (jv.T @ jv)
    g = tw * (jv.T @ v_des)
    if ow > 0.0:
        # rotation_error (its result is unused with no orientation weight)
        rel = target @ rotation.T
        cos = min(max(0.5 * ((rel[0, 0] + rel[1, 1] + rel[2, 2]) - 1.0), -1.0), 1.0)
        angle = math.acos(cos)
        axis = np.empty(3)
        axis[0] = rel[2, 1] - rel[1, 2]
        axis[1] = rel[0, 2] - rel[2, 0]
        axis[2] = rel[1, 0] - rel[0, 1]
        sin = math.sin(angle)
        if sin > 1e-6:
            error = axis * (angle / (2.0 * sin))
        elif angle < 1e-3:
            error = 0.5 * axis
        else:
            diag = np.empty(3)
            for d in range(3):
                diag[d] = math.sqrt(max((rel[d, d] + 1.0) / 2.0, 0.0))
            i = int(np.argmax(diag))
            vec = (rel[:, i] + rel[i, :]) / (4.0 * diag[i])
            vec[i] = diag[i]
            error = angle * vec / math.sqrt(np.dot(vec, vec))
        omega = orientation_gain * error
        H = H + ow * (jw.T @ jw)
        g = g + ow * (jw.T @ omega)
    # null_space_projector
    solved = np.linalg.solve(gram, jv)
    null = jv.T @ solved
    null *= -1.0
    for j in range(nv):
        null[j, j] += 1.0
    ntn = null.T @ null
    H = H + pw * ntn
    for j in range(nv):
        H[j, j] += dw
    g = g + pw * pg * (ntn @ (q_nominal - q))
    H *= 2.0
    g *= -2.0
    # body_repulsion
    if bw > 0.0 and distance.shape[0]:
        phi = np.minimum(np.maximum(1.0 - (distance - safety) / influence, 0.0), 1.0)
        g = g - bw * (null.T @ (phi @ matrix))
    return H, g, True


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every kernel of this module."""
    A = np.zeros((1, 2, 3))
    A[0, 0, 0] = 1.0
    A[0, 1, 0] = -1.0
    b = np.ones((1, 2))
    p0 = np.array([[-2.0, 0.0, 0.0]])
    p1 = np.array([[2.0, 0.0, 0.0]])
    polytope_segment_distance(A, b, p0, p1, 1e-10, 40)
    seg = p1 - p0
    radii = np.ones(1)
    starts = np.array([0, 2])
    hull_capsule_pairs(
        p0, seg, radii, A[0], b[0], starts, np.array([0, 1]), p1, radii, 1.0, 1e-10, 40
    )
    capsule_sphere_pairs(p0, seg, radii, p1, radii, 1.0)
    capsules_near_ball(p0, seg, radii, p1[0], 1.0, 1.0)
    frozen = p1[0].copy()
    frozen.setflags(write=False)  # an obstacle's centre (a proxy's is writable)
    capsules_near_ball(p0, seg, radii, frozen, 1.0, 1.0)
    axes = np.ones(3)
    axes.setflags(write=False)  # as an Ellipsoid's
    ellipsoid_closest(p0, axes, 60)
    free_point_certificate(p0, np.zeros(1, dtype=np.bool_), p1[0], 1.0, A, b, 1.0)
    eye = np.eye(2)
    polish_active_set(eye, np.ones(2), eye, -np.ones(2), np.ones(2), np.zeros(2), np.zeros(2), 12)
    dual_active_set(eye, np.ones(2), eye, -np.ones(2), np.ones(2), np.zeros(2), np.zeros(2), 12)
    box_guess(eye, np.ones(2), -np.ones(2), np.ones(2), np.zeros(2), np.zeros(2))
    box = np.zeros(2)
    joint_box(
        box,
        box,
        0.01,
        box - 1.0,
        box + 1.0,
        box + 1.0,
        box + 1.0,
        0.0,
        0.5,
        box.copy(),
        box.copy(),
        np.zeros(2, np.bool_),
    )
    jac = np.zeros((1, 3, 7))
    damper_rows(
        p0, p1, np.zeros(1, np.int64), radii, p1, p0, jac, jac, np.empty((1, 3)), np.empty((1, 7))
    )
    eye3 = np.eye(3)
    jv3 = np.ones((3, 7))
    tick_objective(
        eye3, eye3, jv3, jv3, np.ones(3), np.ones(7), np.zeros(7), np.ones(9), radii, jac[0, :1]
    )
    robot_points(
        p0[0],
        p0,
        p1,
        np.zeros(1, dtype=np.int64),
        p1,
        radii,
        np.empty((4, 3)),
        np.empty(4, np.bool_),
    )
