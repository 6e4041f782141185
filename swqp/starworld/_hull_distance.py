r"""Compiled distances to star hulls (unions of polytope pieces ``{y : A_p y <= b_p}``).

* :func:`polytope_segment_distance` / :func:`hull_capsule_pairs`: the certified lower
  bound :math:`\min_t \max_j (a_j\cdot p(t) - b_j)` of a segment's distance to each
  piece, by cutting planes on the convex piecewise-linear function of t, with the
  normal of the bound's gradient (at a kink, the combination of the two faces whose
  slopes cancel);
* :func:`hull_distances`: the pieces' signed distance (a lower bound outside) of points,
  and the piece of each.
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
    owner: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    reach_m: float,
    gap_m: float,
    max_cuts: int,
    ends: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(capsule, piece) pairs closer than ``reach_m`` over the pieces of several hulls.

    Piece p is faces ``starts[p] .. starts[p+1]`` of the flat ``A`` (faces, 3), ``b``,
    belongs to hull ``owner[p]`` and lies in the ball (``centers[p]``, ``radii[p]``);
    capsules whose surface is farther than the reach from that ball are skipped. The
    others get the certified segment bound of :func:`polytope_segment_distance` to
    segment ``a[i] + t seg[i]``, minus the capsule radius; each piece within reach is a
    pair of its own. With ``ends``, an end of the capsule's axis within reach whose
    witness is not that end gives a pair too (t = 0 or 1, the face active there).

    Returns:
        (k,) capsule rows, (k,) hull rows, (k,) distances, (k,) t, (k, 3) normals.
    """
    c = a.shape[0]
    n_pieces = starts.shape[0] - 1
    most = 1
    for p in range(n_pieces):
        most = max(most, starts[p + 1] - starts[p])
    alpha = np.empty(most)
    omega = np.empty(most)
    beta = np.empty(most)
    end = np.empty(3)
    size = 3 * c * max(n_pieces, 1)
    rows_c = np.empty(size, dtype=np.int64)
    rows_h = np.empty(size, dtype=np.int64)
    dist = np.empty(size)
    t_out = np.empty(size)
    normal = np.empty((size, 3))
    k = 0
    for p in range(n_pieces):
        for i in range(c):
            if not _near_ball(a, seg, capsule_radii, i, centers[p], radii[p], reach_m):
                continue
            for d in range(3):
                end[d] = a[i, d] + seg[i, d]
            val, tt, piece, face, other, mu = _pieces_minimum(
                A, b, starts, p, p + 1, a[i], end, gap_m, max_cuts, alpha, omega, beta,
            )  # fmt: skip
            gap = val - capsule_radii[i]
            if gap >= reach_m:
                continue
            rows_c[k] = i
            rows_h[k] = owner[p]
            dist[k] = gap
            t_out[k] = tt
            _combined_normal(A, starts[p], face, other, mu, normal[k])
            k += 1
            if not ends:
                continue
            # alpha / omega still hold every face at t = 0 and t = 1
            n_f = starts[p + 1] - starts[p]
            for side in range(2):
                at = 0.0 if side == 0 else 1.0
                if abs(tt - at) <= 1e-3:
                    continue
                best = 0
                for f in range(1, n_f):
                    if (alpha[f] if side == 0 else omega[f]) > (
                        alpha[best] if side == 0 else omega[best]
                    ):
                        best = f
                value = (alpha[best] if side == 0 else omega[best]) - capsule_radii[i]
                if value >= reach_m:
                    continue
                rows_c[k] = i
                rows_h[k] = owner[p]
                dist[k] = value
                t_out[k] = at
                for d in range(3):
                    normal[k, d] = A[starts[p] + best, d]
                k += 1
    return rows_c[:k], rows_h[:k], dist[:k], t_out[:k], normal[:k]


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
def hull_distances(
    A: np.ndarray, b: np.ndarray, points: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(m,) min over pieces of max over faces of a.y - b: the signed distance inside a
    piece, a lower bound outside (a piece's scan stops once it cannot be the least);
    (m,) the piece of that least value (the first of equals)."""
    out = np.empty(points.shape[0])
    piece = np.zeros(points.shape[0], dtype=np.int64)
    for k in range(points.shape[0]):
        y = points[k]
        best = np.inf
        for p in range(A.shape[0]):
            top = -np.inf
            for f in range(A.shape[1]):
                e = A[p, f, 0] * y[0] + A[p, f, 1] * y[1] + A[p, f, 2] * y[2] - b[p, f]
                if e > top:
                    top = e
                    if top >= best:
                        break
            if top < best:
                best = top
                piece[k] = p
        out[k] = best
    return out, piece
