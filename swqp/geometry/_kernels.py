r"""Compiled queries on convex shapes, one implementation for every kind.

A shape is a row of a :class:`swqp.geometry.table.ShapeTable`: its ``kind``, centre
``c``, rotation ``R`` (body axes as columns), sizes ``s`` and, for a polytope, its
vertices in the body frame. Every query also takes a ``margin`` m >= 0 and answers for
the shape grown by the ball of radius m (the exact Minkowski sum, rounded edges and
all): its support is :math:`h(u) + m\|u\|` and its signed distance :math:`d - m`.

Queries (all exact up to rounding, except where noted):

* :func:`support_point` / :func:`support_value`: the support function
  :math:`h(u) = \max_{y \in O} u \cdot y` and a point attaining it;
* :func:`point_distance`: signed Euclidean distance and its gradient (the outward unit
  normal; a subgradient at a kink), closed form per kind, Newton's method on the
  ellipsoid's secular equation, and GJK on the vertices of a polytope outside it;
* :func:`segment_distance`: the minimum of the convex :math:`f(t) = d(p_0 + t e)` over
  [0, 1] (cubic Hermite steps on a bracket with tangent-crossing certificates), with
  its witness t and the normal there;
* :func:`ray_exit`: where the ray from a point inside leaves the shape (the radial
  function of Huber's :math:`\Gamma`), by Newton's method on the convex
  :math:`t \mapsto d(o + t u)` from beyond the root.

Kinds: sphere (radius), box (half extents), cylinder (radius, half height; axis z),
capsule (radius, half length; axis z), ellipsoid (semi-axes), polytope (vertices).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SPHERE = 0
BOX = 1
CYLINDER = 2
CAPSULE = 3
ELLIPSOID = 4
POLYTOPE = 5

#: Newton steps of the ellipsoid's closest-point solve (quadratic convergence)
_ELLIPSOID_STEPS = 60
#: GJK iterations on a polytope's vertices
_GJK_STEPS = 64
#: f(t) minimisation on a segment stops within this of its certified lower bound, m
_SEGMENT_GAP_M = 1e-12
_SEGMENT_STEPS = 60
_RAY_STEPS = 60


@njit(cache=True, nogil=True, inline="always")
def _local(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v."""
    out = np.empty(3)
    for i in range(3):
        out[i] = R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2]
    return out


@njit(cache=True, nogil=True, inline="always")
def _world(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v."""
    out = np.empty(3)
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]
    return out


@njit(cache=True, nogil=True, inline="always")
def _norm(v: np.ndarray) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@njit(cache=True, nogil=True, inline="always")
def _sign(x: float) -> float:
    return 1.0 if x >= 0.0 else -1.0


@njit(cache=True, nogil=True)
def support_point(
    kind: int,
    c: np.ndarray,
    R: np.ndarray,
    s: np.ndarray,
    verts: np.ndarray,
    margin: float,
    u: np.ndarray,
) -> np.ndarray:
    """(3,) a point of the (grown) shape attaining its support in direction ``u``."""
    w = _local(R, u)
    p = np.zeros(3)
    if kind == SPHERE:
        n = _norm(w)
        if n > 0.0:
            for i in range(3):
                p[i] = s[0] * w[i] / n
    elif kind == BOX:
        for i in range(3):
            p[i] = _sign(w[i]) * s[i]
    elif kind == CYLINDER:
        r = math.sqrt(w[0] * w[0] + w[1] * w[1])
        if r > 0.0:
            p[0] = s[0] * w[0] / r
            p[1] = s[0] * w[1] / r
        p[2] = _sign(w[2]) * s[1]
    elif kind == CAPSULE:
        n = _norm(w)
        p[2] = _sign(w[2]) * s[1]
        if n > 0.0:
            for i in range(3):
                p[i] += s[0] * w[i] / n
    elif kind == ELLIPSOID:
        n = math.sqrt((s[0] * w[0]) ** 2 + (s[1] * w[1]) ** 2 + (s[2] * w[2]) ** 2)
        if n > 0.0:
            for i in range(3):
                p[i] = s[i] * s[i] * w[i] / n
    else:  # POLYTOPE
        best = -np.inf
        for k in range(verts.shape[0]):
            value = verts[k, 0] * w[0] + verts[k, 1] * w[1] + verts[k, 2] * w[2]
            if value > best:
                best = value
                p[0], p[1], p[2] = verts[k, 0], verts[k, 1], verts[k, 2]
    out = _world(R, p)
    if margin > 0.0:
        n = _norm(u)
        if n > 0.0:
            for i in range(3):
                out[i] += margin * u[i] / n
    for i in range(3):
        out[i] += c[i]
    return out


@njit(cache=True, nogil=True, inline="always")
def support_value(
    kind: int,
    c: np.ndarray,
    R: np.ndarray,
    s: np.ndarray,
    verts: np.ndarray,
    margin: float,
    u: np.ndarray,
) -> float:
    """The support function h(u) of the (grown) shape, m (u of any length).

    In closed form per kind in the body frame (w = R^T u), without the support point.
    """
    w0 = R[0, 0] * u[0] + R[1, 0] * u[1] + R[2, 0] * u[2]
    w1 = R[0, 1] * u[0] + R[1, 1] * u[1] + R[2, 1] * u[2]
    w2 = R[0, 2] * u[0] + R[1, 2] * u[1] + R[2, 2] * u[2]
    if kind == SPHERE:
        h = s[0] * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    elif kind == BOX:
        h = s[0] * abs(w0) + s[1] * abs(w1) + s[2] * abs(w2)
    elif kind == CYLINDER:
        h = s[0] * math.sqrt(w0 * w0 + w1 * w1) + s[1] * abs(w2)
    elif kind == CAPSULE:
        h = s[0] * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2) + s[1] * abs(w2)
    elif kind == ELLIPSOID:
        h = math.sqrt((s[0] * w0) ** 2 + (s[1] * w1) ** 2 + (s[2] * w2) ** 2)
    else:  # POLYTOPE
        h = -np.inf
        for k in range(verts.shape[0]):
            h = max(h, verts[k, 0] * w0 + verts[k, 1] * w1 + verts[k, 2] * w2)
    h += c[0] * u[0] + c[1] * u[1] + c[2] * u[2]
    if margin > 0.0:
        h += margin * math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return h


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
def point_distance(
    kind: int,
    c: np.ndarray,
    R: np.ndarray,
    s: np.ndarray,
    verts: np.ndarray,
    faces: np.ndarray,
    margin: float,
    p: np.ndarray,
) -> tuple[float, np.ndarray]:
    """Signed distance (m, negative inside) of the (grown) shape at ``p`` and the
    outward unit normal there. ``faces``: (F, 4) unit facet normals and offsets of a
    polytope in its body frame (unused for other kinds).

    The body-frame point and normal are scalars (the ellipsoid's and polytope's
    iterations excepted): the primitive every query calls, kept free of temporaries.
    """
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
            m0, m1, m2 = _sign(z0) * e0 / dist, _sign(z1) * e1 / dist, _sign(z2) * e2 / dist
        elif q0 >= q1 and q0 >= q2:
            dist, m0 = q0, _sign(z0)
        elif q1 >= q2:
            dist, m1 = q1, _sign(z1)
        else:
            dist, m2 = q2, _sign(z2)
    elif kind == CYLINDER:
        r = math.sqrt(z0 * z0 + z1 * z1)
        u0, u1 = (z0 / r, z1 / r) if r > 0.0 else (1.0, 0.0)
        dr = r - s[0]
        dz = abs(z2) - s[1]
        if dr > 0.0 and dz > 0.0:
            dist = math.sqrt(dr * dr + dz * dz)
            m0, m1, m2 = u0 * dr / dist, u1 * dr / dist, _sign(z2) * dz / dist
        elif dr > dz:
            dist, m0, m1 = dr, u0, u1
        else:
            dist, m2 = dz, _sign(z2)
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
def segment_distance(
    kind: int,
    c: np.ndarray,
    R: np.ndarray,
    s: np.ndarray,
    verts: np.ndarray,
    faces: np.ndarray,
    margin: float,
    a: np.ndarray,
    e: np.ndarray,
) -> tuple[float, float, np.ndarray]:
    """(min over t in [0, 1] of d(a + t e), the minimiser t, the normal there).

    d is convex along the segment and d'(t) = n . e, so: the ends decide when the
    derivative does not change sign; otherwise a bracket [lo, hi] with d'(lo) < 0 <=
    d'(hi) is shrunk by cubic Hermite steps (a tangent-crossing step after a stall),
    and the search stops when the better end is within 1e-12 m of the lower bound
    where the two tangents cross (convexity).
    """
    f_lo, n_lo = point_distance(kind, c, R, s, verts, faces, margin, a)
    g_lo = n_lo[0] * e[0] + n_lo[1] * e[1] + n_lo[2] * e[2]
    if g_lo >= 0.0:
        return f_lo, 0.0, n_lo
    b = a + e
    f_hi, n_hi = point_distance(kind, c, R, s, verts, faces, margin, b)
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
        f, n = point_distance(kind, c, R, s, verts, faces, margin, a + t * e)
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
def _quadratic_exit(a: float, b: float, c: float) -> float:
    """The larger root of a t^2 + 2 b t + c (c <= 0: the origin is inside), or +inf."""
    if a <= 0.0:
        return np.inf
    return (-b + math.sqrt(max(b * b - a * c, 0.0))) / a


@njit(cache=True, nogil=True)
def _slab_exit(z: np.ndarray, w: np.ndarray, half: np.ndarray) -> float:
    """Where z + t w leaves the box |y_i| <= half_i."""
    t = np.inf
    for i in range(3):
        if w[i] > 0.0:
            t = min(t, (half[i] - z[i]) / w[i])
        elif w[i] < 0.0:
            t = min(t, (-half[i] - z[i]) / w[i])
    return t


@njit(cache=True, nogil=True)
def _outer_exit(
    kind: int, s: np.ndarray, faces: np.ndarray, margin: float, z: np.ndarray, w: np.ndarray
) -> tuple[float, bool]:
    """In the body frame, where z + t w leaves a shape holding the grown one, and whether
    that is the grown shape itself (closed form: a sphere, or any kind but the capsule
    and the grown ellipsoid without growth). +inf when no such shape is known."""
    if kind == SPHERE:
        r = s[0] + margin
        return _quadratic_exit(w @ w, z @ w, z @ z - r * r), True
    if kind == BOX:
        return _slab_exit(z, w, s + margin), margin == 0.0
    if kind == CYLINDER:
        r = s[0] + margin
        a = w[0] * w[0] + w[1] * w[1]
        radial = _quadratic_exit(a, z[0] * w[0] + z[1] * w[1], z[0] * z[0] + z[1] * z[1] - r * r)
        h = s[1] + margin
        cap = (h - z[2]) / w[2] if w[2] > 0.0 else (-h - z[2]) / w[2] if w[2] < 0.0 else np.inf
        return min(radial, cap), margin == 0.0
    if kind == ELLIPSOID and margin == 0.0:
        a = b = c = 0.0
        for i in range(3):
            k = 1.0 / (s[i] * s[i])
            a += k * w[i] * w[i]
            b += k * z[i] * w[i]
            c += k * z[i] * z[i]
        return _quadratic_exit(a, b, c - 1.0), True
    if kind == POLYTOPE:
        t = np.inf
        for f in range(faces.shape[0]):
            aw = faces[f, 0] * w[0] + faces[f, 1] * w[1] + faces[f, 2] * w[2]
            if aw > 0.0:
                az = faces[f, 0] * z[0] + faces[f, 1] * z[1] + faces[f, 2] * z[2]
                t = min(t, (faces[f, 3] + margin - az) / aw)
        return t, margin == 0.0
    return np.inf, False


@njit(cache=True, nogil=True)
def ray_exit(
    kind: int,
    c: np.ndarray,
    R: np.ndarray,
    s: np.ndarray,
    verts: np.ndarray,
    faces: np.ndarray,
    margin: float,
    bound: float,
    origin: np.ndarray,
    u: np.ndarray,
) -> float:
    """t > 0 where ``origin + t u`` (origin inside, u unit) leaves the (grown) shape, m.

    In closed form where the grown shape has one (:func:`_outer_exit`); otherwise
    g(t) = d(origin + t u) is convex with g(0) < 0, so Newton's method from a t beyond
    the root decreases monotonically to it. The start is the least of ``bound`` (any
    length at least the distance to the far boundary), the support bound h(u) - u.origin
    and the exit of a closed-form shape holding the grown one.
    """
    z = _local(R, origin - c)
    w = _local(R, u)
    outer, exact = _outer_exit(kind, s, faces, margin, z, w)
    if exact:
        return max(outer, 0.0)
    h = support_value(kind, c, R, s, verts, margin, u) - (
        u[0] * origin[0] + u[1] * origin[1] + u[2] * origin[2]
    )
    t = min(bound, h, outer)
    for _ in range(_RAY_STEPS):
        f, n = point_distance(kind, c, R, s, verts, faces, margin, origin + t * u)
        slope = n[0] * u[0] + n[1] * u[1] + n[2] * u[2]
        if f <= 1e-13 or slope <= 0.0:
            break
        t -= f / slope
    return max(t, 0.0)


# --------------------------------------------------------------- table batches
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
        far = bound[i] + _norm(origins[j] - center[i])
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
def gamma_normal(
    kind: int,
    c: np.ndarray,
    R: np.ndarray,
    s: np.ndarray,
    verts: np.ndarray,
    faces: np.ndarray,
    margin: float,
    bound: float,
    x: np.ndarray,
) -> tuple[float, np.ndarray]:
    """Huber's Γ = |x - c| / ρ(u) of the (grown) shape seen from its centre c (ρ the radial
    function along u = (x - c)/|x - c|), and the outward normal at x."""
    rel = x - c
    norm = _norm(rel)
    _, n = point_distance(kind, c, R, s, verts, faces, margin, x)
    if norm <= 0.0:
        return 0.0, n
    u = rel / norm
    rho = ray_exit(kind, c, R, s, verts, faces, margin, bound, c, u)
    return norm / rho, n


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
