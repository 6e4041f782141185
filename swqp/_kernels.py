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
