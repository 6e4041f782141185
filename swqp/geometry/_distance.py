r"""Signed distances to a (grown) shape, compiled, and closest points of segment pairs.

* :func:`point_distance`: signed Euclidean distance and its gradient (the outward unit
  normal; a subgradient at a kink), closed form per kind, Newton's method on the
  ellipsoid's secular equation, and GJK on the vertices of a polytope outside it;
* :func:`segment_distance`: the minimum of the convex :math:`f(t) = d(p_0 + t e)` over
  [0, 1] (cubic Hermite steps on a bracket with tangent-crossing certificates), with
  its witness t and the normal there;
* :func:`segment_pairs_closest`: closest parameters of pairs of segments (link capsules).

A shape is the tuple ``(kind, c, R, s, verts, faces, margin)`` of
:mod:`swqp.geometry._kinds`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp.geometry._kinds import BOX, CAPSULE, CYLINDER, ELLIPSOID, SPHERE, sign

#: Newton steps of the ellipsoid's closest-point solve (quadratic convergence)
_ELLIPSOID_STEPS = 60
#: GJK iterations on a polytope's vertices
_GJK_STEPS = 64
#: f(t) minimisation on a segment stops within this of its certified lower bound, m
_SEGMENT_GAP_M = 1e-12
_SEGMENT_STEPS = 60


@njit(cache=True, nogil=True)
def _ellipsoid_local(s: np.ndarray, z: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed distance and outward normal of the point ``z`` (body frame) to the
    ellipsoid of semi-axes ``s`` (Eberly 2013).

    The closest boundary point is y_i = s_i^2 z_i / (t + s_i^2) for the root t of
    sum (s_i z_i / (t + s_i^2))^2 = 1. In u = t + min s^2 > 0 with d_i = s_i^2 - min s^2,
    g(u) = S(u)^(-1/2) - 1 (S the sum) is concave and increasing, so Newton's method from
    the upper bound converges monotonically; the signed distance is (u - min s^2)|y'| with
    y'_i = z_i / (u + d_i), which is also the normal's direction. No root (u at its
    floor) means the medial disc of the shortest axis, solved in closed form.
    """
    a2 = s * s
    a2min = min(a2[0], a2[1], a2[2])
    shortest = 0
    for k in range(3):
        if a2[k] == a2min:
            shortest = k
            break
    delta = a2 - a2min
    dmax = max(delta[0], delta[1], delta[2])
    floor = 1e-100 * a2min
    w = np.empty(3)
    wsum = 0.0
    level = 0.0
    lo = -np.inf
    for k in range(3):
        w[k] = (s[k] * z[k]) ** 2
        wsum += w[k]
        level += z[k] * z[k] / a2[k]
        lo = max(lo, math.sqrt(w[k]) - delta[k])
    root_wsum = math.sqrt(wsum)
    hi = a2min if level <= 1.0 else max(root_wsum, floor)
    lo = min(max(max(lo, root_wsum - dmax), floor), hi)
    u = hi
    for _ in range(_ELLIPSOID_STEPS):
        total = 0.0
        slope = 0.0
        for k in range(3):
            den = u + delta[k]
            r = w[k] / (den * den)
            total += r
            slope += r / den
        new = u + total * (math.sqrt(total) - 1.0) / slope if slope > 0.0 else lo
        if not new >= lo:  # also NaN (w = 0 at the centre)
            new = lo
        step = new - u
        u = new
        if abs(step) <= 1e-14 * u:
            break
    n = np.zeros(3)
    y = np.empty(3)
    if u <= floor:  # no root in u > 0: the medial disc of the shortest axis
        rest = 1.0
        for k in range(3):
            if delta[k] != 0.0:
                y[k] = a2[k] * z[k] / delta[k]
                rest -= (y[k] / s[k]) ** 2
            else:
                y[k] = 0.0
        y[shortest] = s[shortest] * math.sqrt(max(rest, 0.0))
        dist2 = 0.0
        nrm2 = 0.0
        for k in range(3):
            dist2 += (z[k] - y[k]) ** 2
            nrm2 += (y[k] / a2[k]) ** 2
        nrm = math.sqrt(nrm2)
        for k in range(3):
            n[k] = y[k] / a2[k] / nrm if nrm > 1e-15 else (1.0 if k == shortest else 0.0)
        return -math.sqrt(dist2), n
    nrm2 = 0.0
    for k in range(3):
        y[k] = z[k] / (u + delta[k])
        nrm2 += y[k] * y[k]
    nrm = math.sqrt(nrm2)
    for k in range(3):
        n[k] = y[k] / nrm
    return (u - a2min) * nrm, n


@njit(cache=True, nogil=True)
def _polytope_closest(verts: np.ndarray, z: np.ndarray) -> np.ndarray:
    """(3,) the point of the convex hull of ``verts`` nearest to ``z`` (GJK with
    Johnson's distance sub-algorithm on the simplex, by explicit Gram solves)."""
    simplex = np.empty((4, 3))
    count = 1
    best = 0
    bd = np.inf
    for k in range(verts.shape[0]):
        d = (verts[k, 0] - z[0]) ** 2 + (verts[k, 1] - z[1]) ** 2 + (verts[k, 2] - z[2]) ** 2
        if d < bd:
            bd, best = d, k
    simplex[0] = verts[best] - z
    v = simplex[0].copy()
    for _ in range(_GJK_STEPS):
        # the vertex of the shifted hull farthest along -v
        low = np.inf
        pick = 0
        for k in range(verts.shape[0]):
            value = 0.0
            for i in range(3):
                value += (verts[k, i] - z[i]) * v[i]
            if value < low:
                low, pick = value, k
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        if vv - low <= 1e-12 * max(vv, 1e-30) or vv < 1e-30:
            break
        w = verts[pick] - z
        simplex[count] = w
        count += 1
        # the point of minimum norm in the simplex, and the smallest face holding it
        count = _min_norm_simplex(simplex, count, v)
    out = np.empty(3)
    for i in range(3):
        out[i] = v[i] + z[i]
    return out


@njit(cache=True, nogil=True)
def _solve_small(A: np.ndarray, b: np.ndarray, size: int) -> bool:
    """Solve A[:size, :size] x = b[:size] in place (x in b) by Gaussian elimination with
    partial pivoting; False if a pivot is below 1e-14 (a degenerate sub-simplex)."""
    for col in range(size):
        piv = col
        for r in range(col + 1, size):
            if abs(A[r, col]) > abs(A[piv, col]):
                piv = r
        if abs(A[piv, col]) < 1e-14:
            return False
        if piv != col:
            for k in range(size):
                A[col, k], A[piv, k] = A[piv, k], A[col, k]
            b[col], b[piv] = b[piv], b[col]
        for r in range(col + 1, size):
            f = A[r, col] / A[col, col]
            if f != 0.0:
                for k in range(col, size):
                    A[r, k] -= f * A[col, k]
                b[r] -= f * b[col]
    for col in range(size - 1, -1, -1):
        acc = b[col]
        for k in range(col + 1, size):
            acc -= A[col, k] * b[k]
        b[col] = acc / A[col, col]
    return True


@njit(cache=True, nogil=True)
def _min_norm_simplex(simplex: np.ndarray, count: int, v: np.ndarray) -> int:
    """Minimum-norm point (into ``v``) of the simplex of ``count`` points (rows of
    ``simplex``), by trying every sub-simplex (at most 15) and keeping the best whose
    barycentric coordinates are positive; the simplex is reduced to that sub-simplex in
    place and its size returned."""
    A = np.empty((5, 5))
    b = np.empty(5)
    idx = np.empty(4, dtype=np.int64)
    reduced = np.empty((4, 3))
    best_n = np.inf
    best_mask = 1
    v[0], v[1], v[2] = simplex[0, 0], simplex[0, 1], simplex[0, 2]
    for mask in range(1, 1 << count):
        m = 0
        for i in range(count):
            if mask & (1 << i):
                idx[m] = i
                m += 1
        # minimise |sum l_i p_i| with sum l_i = 1: solve the (m+1) KKT system
        size = m + 1
        for a in range(m):
            for bb in range(m):
                A[a, bb] = (
                    simplex[idx[a], 0] * simplex[idx[bb], 0]
                    + simplex[idx[a], 1] * simplex[idx[bb], 1]
                    + simplex[idx[a], 2] * simplex[idx[bb], 2]
                )
            A[a, m] = 1.0
            A[m, a] = 1.0
            b[a] = 0.0
        A[m, m] = 0.0
        b[m] = 1.0
        if not _solve_small(A, b, size):
            continue
        ok = True
        for a in range(m):
            if b[a] < -1e-12:
                ok = False
        if not ok:
            continue
        x0 = x1 = x2 = 0.0
        for a in range(m):
            x0 += b[a] * simplex[idx[a], 0]
            x1 += b[a] * simplex[idx[a], 1]
            x2 += b[a] * simplex[idx[a], 2]
        nv = x0 * x0 + x1 * x1 + x2 * x2
        if nv < best_n - 1e-18:
            best_n, best_mask = nv, mask
            v[0], v[1], v[2] = x0, x1, x2
    kept = 0
    for i in range(count):
        if best_mask & (1 << i):
            reduced[kept] = simplex[i]
            kept += 1
    for i in range(kept):
        simplex[i] = reduced[i]
    return kept


@njit(cache=True, nogil=True)
def point_distance(shape: tuple, p: np.ndarray) -> tuple[float, np.ndarray]:
    """Signed distance (m, negative inside) of the (grown) shape at ``p`` (3,) and the
    outward unit normal (3,) there.

    The body-frame point and normal are scalars (the ellipsoid's and polytope's
    iterations excepted): the primitive every query calls, kept free of temporaries.
    """
    kind, c, R, s, verts, faces, margin = shape
    d0, d1, d2 = p[0] - c[0], p[1] - c[1], p[2] - c[2]
    z0 = R[0, 0] * d0 + R[1, 0] * d1 + R[2, 0] * d2
    z1 = R[0, 1] * d0 + R[1, 1] * d1 + R[2, 1] * d2
    z2 = R[0, 2] * d0 + R[1, 2] * d1 + R[2, 2] * d2
    m0 = m1 = m2 = 0.0  # the body-frame normal
    if kind == SPHERE:
        d = math.sqrt(z0 * z0 + z1 * z1 + z2 * z2)
        if d > 0.0:
            m0, m1, m2 = z0 / d, z1 / d, z2 / d
        else:
            m0 = 1.0
        dist = d - s[0]
    elif kind == BOX:
        q0, q1, q2 = abs(z0) - s[0], abs(z1) - s[1], abs(z2) - s[2]
        e0, e1, e2 = max(q0, 0.0), max(q1, 0.0), max(q2, 0.0)
        outside = e0 * e0 + e1 * e1 + e2 * e2
        if outside > 0.0:
            dist = math.sqrt(outside)
            m0, m1, m2 = sign(z0) * e0 / dist, sign(z1) * e1 / dist, sign(z2) * e2 / dist
        elif q0 >= q1 and q0 >= q2:
            dist, m0 = q0, sign(z0)
        elif q1 >= q2:
            dist, m1 = q1, sign(z1)
        else:
            dist, m2 = q2, sign(z2)
    elif kind == CYLINDER:
        r = math.sqrt(z0 * z0 + z1 * z1)
        u0, u1 = (z0 / r, z1 / r) if r > 0.0 else (1.0, 0.0)
        dr = r - s[0]
        dz = abs(z2) - s[1]
        if dr > 0.0 and dz > 0.0:
            dist = math.sqrt(dr * dr + dz * dz)
            m0, m1, m2 = u0 * dr / dist, u1 * dr / dist, sign(z2) * dz / dist
        elif dr > dz:
            dist, m0, m1 = dr, u0, u1
        else:
            dist, m2 = dz, sign(z2)
    elif kind == CAPSULE:
        t = min(max(z2, -s[1]), s[1])
        w2 = z2 - t
        d = math.sqrt(z0 * z0 + z1 * z1 + w2 * w2)
        if d > 0.0:
            m0, m1, m2 = z0 / d, z1 / d, w2 / d
        else:
            m0 = 1.0
        dist = d - s[0]
    elif kind == ELLIPSOID:
        dist, m = _ellipsoid_local(s, np.array([z0, z1, z2]))
        m0, m1, m2 = m[0], m[1], m[2]
    else:  # POLYTOPE: exact inside from the facets, GJK on the vertices outside
        k = 0
        worst = -np.inf
        for f in range(faces.shape[0]):
            e = faces[f, 0] * z0 + faces[f, 1] * z1 + faces[f, 2] * z2 - faces[f, 3]
            if e > worst:
                worst, k = e, f
        dist = worst
        m0, m1, m2 = faces[k, 0], faces[k, 1], faces[k, 2]
        if worst > 0.0:
            y = _polytope_closest(verts, np.array([z0, z1, z2]))
            g0, g1, g2 = z0 - y[0], z1 - y[1], z2 - y[2]
            gap = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
            if gap > 1e-15:
                dist, m0, m1, m2 = gap, g0 / gap, g1 / gap, g2 / gap
    n = np.empty(3)
    for i in range(3):
        n[i] = R[i, 0] * m0 + R[i, 1] * m1 + R[i, 2] * m2
    return dist - margin, n


@njit(cache=True, nogil=True)
def segment_distance(shape: tuple, a: np.ndarray, e: np.ndarray) -> tuple[float, float, np.ndarray]:
    """(min over t in [0, 1] of d(a + t e), m, the minimiser t, the normal (3,) there), for
    the segment from ``a`` (3,) along ``e`` (3,).

    d is convex along the segment and d'(t) = n . e, so: the ends decide when the
    derivative does not change sign; otherwise a bracket [lo, hi] with d'(lo) < 0 <=
    d'(hi) is shrunk by cubic Hermite steps (a tangent-crossing step after a stall),
    and the search stops when the better end is within 1e-12 m of the lower bound
    where the two tangents cross (convexity).
    """
    f_lo, n_lo = point_distance(shape, a)
    g_lo = n_lo[0] * e[0] + n_lo[1] * e[1] + n_lo[2] * e[2]
    if g_lo >= 0.0:
        return f_lo, 0.0, n_lo
    b = a + e
    f_hi, n_hi = point_distance(shape, b)
    g_hi = n_hi[0] * e[0] + n_hi[1] * e[1] + n_hi[2] * e[2]
    if g_hi <= 0.0:
        return f_hi, 1.0, n_hi
    lo, hi = 0.0, 1.0
    stalls = 0
    cross = 0.5
    width_before = np.inf
    for _ in range(_SEGMENT_STEPS):
        width = hi - lo
        if stalls == 0:
            d1 = g_lo + g_hi - 3.0 * (f_hi - f_lo) / width
            d2 = math.sqrt(max(d1 * d1 - g_lo * g_hi, 0.0))
            denom = g_hi - g_lo + 2.0 * d2
            t = hi - width * (g_hi + d2 - d1) / denom if denom > 0.0 else lo + 0.5 * width
        elif stalls == 1:
            t = cross
        else:
            t = lo + 0.5 * width
        t = min(max(t, lo), hi)
        f, n = point_distance(shape, a + t * e)
        g = n[0] * e[0] + n[1] * e[1] + n[2] * e[2]
        if g >= 0.0:
            hi, f_hi, g_hi, n_hi = t, f, g, n
        else:
            lo, f_lo, g_lo, n_lo = t, f, g, n
        cross = (f_hi - f_lo + g_lo * lo - g_hi * hi) / (g_lo - g_hi)
        gap = min(f_lo, f_hi) - (f_lo + g_lo * (cross - lo))
        if gap <= _SEGMENT_GAP_M or hi - lo <= 1e-15:
            break
        if hi - lo > 0.5 * width_before:
            stalls += 1
        else:
            stalls = 0
        width_before = width
    if f_lo <= f_hi:
        return f_lo, lo, n_lo
    return f_hi, hi, n_hi


@njit(cache=True, nogil=True)
def segment_pairs_closest(
    a: np.ndarray, e: np.ndarray, b: np.ndarray, f: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Closest parameters (s, t), each (m,), of m pairs of segments ``a + s e`` and
    ``b + t f`` (s, t in [0, 1]; all (m, 3)).

    The squared distance is a convex quadratic in (s, t): s from the stationary point
    clamped to [0, 1], t as the best for that s clamped, then s again as the best for
    that t, clamped (exact for a convex quadratic on a rectangle: the second pass moves
    s only when t was clamped). Degenerate (zero-length) segments are points.
    """
    m = a.shape[0]
    s_out = np.empty(m)
    t_out = np.empty(m)
    for k in range(m):
        ee = e[k, 0] * e[k, 0] + e[k, 1] * e[k, 1] + e[k, 2] * e[k, 2]
        ff = f[k, 0] * f[k, 0] + f[k, 1] * f[k, 1] + f[k, 2] * f[k, 2]
        ef = e[k, 0] * f[k, 0] + e[k, 1] * f[k, 1] + e[k, 2] * f[k, 2]
        w0, w1, w2 = a[k, 0] - b[k, 0], a[k, 1] - b[k, 1], a[k, 2] - b[k, 2]
        we = w0 * e[k, 0] + w1 * e[k, 1] + w2 * e[k, 2]
        wf = w0 * f[k, 0] + w1 * f[k, 1] + w2 * f[k, 2]
        tiny = 1e-300
        if ee <= tiny and ff <= tiny:
            s, t = 0.0, 0.0
        elif ee <= tiny:
            s, t = 0.0, min(max(wf / ff, 0.0), 1.0)
        elif ff <= tiny:
            s, t = min(max(-we / ee, 0.0), 1.0), 0.0
        else:
            det = ee * ff - ef * ef
            s = min(max((ef * wf - ff * we) / det, 0.0), 1.0) if det > 1e-12 * ee * ff else 0.0
            t = (ef * s + wf) / ff
            if t < 0.0:
                t = 0.0
                s = min(max(-we / ee, 0.0), 1.0)
            elif t > 1.0:
                t = 1.0
                s = min(max((ef - we) / ee, 0.0), 1.0)
        s_out[k], t_out[k] = s, t
    return s_out, t_out
