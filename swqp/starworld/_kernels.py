r"""Compiled inner loops of the star-world build: shadow certificates and hull queries.

**Shadow certificates** (docs/design.md §3.2). For a convex member O and an
excluded point :math:`\bar x \notin O`, a kernel ball B(k, ρ) keeps :math:`\bar x`
outside :math:`\mathrm{CH}(O \cup B)` iff B misses the shadow
:math:`S = \bar x + \mathrm{cone}(\bar x - O)`. With the polar cone
:math:`C^\circ = \{u : g(u) = u\cdot\bar x + h_O(-u) \le 0\}`,
:math:`\mathrm{dist}(k, S) = \max_{u \in C^\circ, |u| \le 1} u\cdot(k - \bar x)`, so any
unit u with :math:`g(u) \le -\tau` proves :math:`\mathrm{dist}(k, S) \ge u\cdot(k -
\bar x)`, and the half space :math:`\{y : u\cdot(y - \bar x) \ge 0\}` then holds O and
B when that bound exceeds ρ: ``-u`` becomes a face of the hull piece, which keeps
:math:`\bar x` outside the *stored* polytope too.

u is found on the great circle from :math:`u_0` (toward the closest point of O,
:math:`g(u_0) = -d_O(\bar x) < 0`) to :math:`\hat z = (k - \bar x)/|k - \bar x|`: if
:math:`\hat z \in C^\circ` the bound is exact (:math:`|k - \bar x|`); otherwise the
feasible part of the chord :math:`u_0 + s(\hat z - u_0)` is an interval [0, s*]
(g is convex along it), found by bisection with the exact support function. The
certificate is exact for a sphere up to the bisection's precision, and a lower bound
for other shapes in 3-D (it is the exact distance in 2-D).

**Hull queries**: the bound :math:`\min_t \max_j (a_j\cdot p(t) - b_j)` of a segment's
distance to a polytope piece is in :mod:`swqp.starworld.hull`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp.geometry._distance import point_distance
from swqp.geometry._ray import ray_exit
from swqp.geometry._support import support_value
from swqp.geometry._table_kernels import TableArrays, row

#: a certificate needs g(u) <= -POLAR_TOL, m (strict separation, above rounding)
POLAR_TOL = 1e-9
#: bisection steps on the arc (angular precision ~ angle / 2^steps)
ARC_STEPS = 16


@njit(cache=True, nogil=True, inline="always")
def _g(shape: tuple, x: np.ndarray, u: np.ndarray, minus: np.ndarray) -> float:
    """u . x + h_O(-u) (``minus`` is scratch space)."""
    for i in range(3):
        minus[i] = -u[i]
    return u[0] * x[0] + u[1] * x[1] + u[2] * x[2] + support_value(shape, minus)


@njit(cache=True, nogil=True, inline="always")
def _arc(u0: np.ndarray, z: np.ndarray, t: float, out: np.ndarray) -> None:
    """out = the unit vector of u0 + t (z - u0)."""
    n = 0.0
    for i in range(3):
        out[i] = u0[i] + t * (z[i] - u0[i])
        n += out[i] * out[i]
    n = math.sqrt(n)
    for i in range(3):
        out[i] = out[i] / n if n > 0.0 else (1.0 if i == 0 else 0.0)


@njit(cache=True, nogil=True, inline="always")
def _pair_clearance(shape, x, u0, k, floor, enough, scratch) -> float:  # noqa: ANN001 - compiled
    """The certified clearance of centre ``k`` from the shadow of the member ``shape``
    seen from ``x`` (module docstring); the certificate's direction is left in
    scratch[2]. The bisection stops once the clearance is surely below ``floor`` or at
    least ``enough``."""
    minus, z, trial = scratch[0], scratch[1], scratch[2]
    r0, r1, r2 = k[0] - x[0], k[1] - x[1], k[2] - x[2]
    value = u0[0] * r0 + u0[1] * r1 + u0[2] * r2  # the bound of u0 itself
    if value >= enough:
        trial[0], trial[1], trial[2] = u0[0], u0[1], u0[2]
        return value
    dist = math.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    if dist > 0.0:
        z[0], z[1], z[2] = r0 / dist, r1 / dist, r2 / dist
    else:
        z[0], z[1], z[2] = 1.0, 0.0, 0.0
    if dist > 0.0 and _g(shape, x, z, minus) <= -POLAR_TOL:
        trial[0], trial[1], trial[2] = z[0], z[1], z[2]
        return dist
    lo, hi = 0.0, 1.0
    for _ in range(ARC_STEPS):
        mid = 0.5 * (lo + hi)
        _arc(u0, z, mid, trial)
        if _g(shape, x, trial, minus) <= -POLAR_TOL:
            lo = mid
            if trial[0] * r0 + trial[1] * r1 + trial[2] * r2 >= enough:
                break
        else:
            hi = mid
            _arc(u0, z, hi, trial)  # the bound is below this one's value
            if trial[0] * r0 + trial[1] * r1 + trial[2] * r2 < floor:
                break
    _arc(u0, z, lo, trial)
    return trial[0] * r0 + trial[1] * r1 + trial[2] * r2


@njit(cache=True, nogil=True)
def shadow_certificates(
    table: tuple,
    members: np.ndarray,
    points: np.ndarray,
    toward: np.ndarray,
    valid: np.ndarray,
    candidates: np.ndarray,
    want_directions: bool,
    floor: float,
    enough: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Certified clearances of candidate kernel centres from every shadow.

    Args:
        table: the scene's (grown) shapes, :attr:`swqp.geometry.table.ShapeTable.arrays`.
        members: (P,) rows of the cluster's members.
        points: (q, 3) excluded points.
        toward: (P, q, 3) unit u0 per (member, point): toward the member's closest point.
        valid: (P, q) the pair is constrained (the point is outside the member).
        candidates: (c, 3) kernel centres.
        want_directions: also return the certificates' directions (every pair certified
            as far as the bisection goes; ``floor`` and ``enough`` are not used).
        floor, enough: without directions, a candidate whose clearance from one shadow
            is below ``floor`` is given up (its clearance is that value), and a pair is
            done as soon as its certificate reaches ``enough`` (only the smallest
            clearance matters, and only up to the kernel's largest ball).

    Returns:
        clearance (c,), m: the smallest over the (member, point) pairs (+inf if none is
        ``valid``), and directions (P, q, c, 3) (unit u, empty unless ``want_directions``).
    """
    P, q, c = members.shape[0], points.shape[0], candidates.shape[0]
    clearance = np.full(c, np.inf)
    directions = np.zeros((P, q, c, 3) if want_directions else (0, 0, 0, 3))
    if not want_directions:
        floor_, enough_ = floor, enough
    else:
        floor_, enough_ = -np.inf, np.inf
    scratch = np.empty((3, 3))
    # the pair that gave up the last candidate is tried first (rejections run in streaks)
    last_a, last_b = -1, -1
    for j in range(c):
        k = candidates[j]
        worst = np.inf
        if last_a >= 0:
            worst = _pair_clearance(
                row(table, members[last_a]), points[last_b], toward[last_a, last_b], k, floor_,
                enough_, scratch,
            )  # fmt: skip
        if worst >= floor_:
            for bb in range(q):
                b = (bb + q - 1) % q  # the last point (the goal) first: it rejects most
                for a in range(P):
                    if not valid[a, b] or (a == last_a and b == last_b):
                        continue
                    value = _pair_clearance(
                        row(table, members[a]), points[b], toward[a, b], k, floor_, enough_,
                        scratch,
                    )  # fmt: skip
                    if want_directions:
                        directions[a, b, j] = scratch[2]
                    if value < worst:
                        worst = value
                        if worst < floor_:
                            last_a, last_b = a, b
                            break
                if worst < floor_:
                    break
        clearance[j] = worst
    return clearance, directions


@njit(cache=True, nogil=True)
def outside_pieces(
    A: np.ndarray,
    b: np.ndarray,
    centers: np.ndarray,
    radii: np.ndarray,
    points: np.ndarray,
    check: np.ndarray,
    tol: float,
) -> bool:
    """Whether every point with ``check`` is strictly outside (by more than ``tol``) every
    piece ``{y : A[p] y <= b[p]}`` of a hull. A: (P, F, 3), b: (P, F), points: (q, 3);
    a point beyond the ball (``centers[p]``, ``radii[p]``) holding piece p is outside
    it without a face scan."""
    for p in range(A.shape[0]):
        r2 = (radii[p] + tol) ** 2
        for k in range(points.shape[0]):
            if not check[k]:
                continue
            g0 = points[k, 0] - centers[p, 0]
            g1 = points[k, 1] - centers[p, 1]
            g2 = points[k, 2] - centers[p, 2]
            if g0 * g0 + g1 * g1 + g2 * g2 > r2:
                continue
            out = False
            for f in range(A.shape[1]):
                e = (
                    A[p, f, 0] * points[k, 0]
                    + A[p, f, 1] * points[k, 1]
                    + A[p, f, 2] * points[k, 2]
                )
                if e - b[p, f] > tol:
                    out = True
                    break
            if not out:
                return False
    return True


@njit(cache=True, nogil=True)
def pair_separations(
    table: tuple,
    support: np.ndarray,
    opposite: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    planar: bool,
) -> np.ndarray:
    """(k,) a lower bound of the distance between the shapes of each pair, m (``table``:
    :attr:`~swqp.geometry.table.ShapeTable.arrays`, here the uninflated shapes).

    The separating-axis bound :math:`\\max_a -(h_i(a) + h_j(-a))` over the shared
    directions (``support`` (N, D) their values, ``opposite`` the index of -a) and the
    body axes of both shapes (which makes it exact for two boxes face to face).
    Negative when the bound cannot separate them (they may intersect). ``planar``: a
    2-D scene (in the plane z = 0), whose out-of-plane axes separate nothing.
    """
    rotation = TableArrays(*table).rotation
    out = np.empty(first.shape[0])
    a = np.empty(3)
    for k in range(first.shape[0]):
        i, j = first[k], second[k]
        best = -np.inf
        for d in range(support.shape[1]):
            value = -(support[i, d] + support[j, opposite[d]])
            if value > best:
                best = value
        shape_i, shape_j = row(table, i), row(table, j)
        for owner in (i, j):
            for col in range(3):
                for sign in (-1.0, 1.0):
                    for r in range(3):
                        a[r] = sign * rotation[owner, r, col]
                    if planar and abs(a[2]) > 0.5:
                        continue
                    hi = support_value(shape_i, a)
                    hj = support_value(shape_j, -a)
                    if -(hi + hj) > best:
                        best = -(hi + hj)
        out[k] = best
    return out


@njit(cache=True, nogil=True)
def unseparated_pieces(
    b1: np.ndarray,
    c1: np.ndarray,
    r1: np.ndarray,
    b2: np.ndarray,
    c2: np.ndarray,
    r2: np.ndarray,
    opposite: np.ndarray,
    tol: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The piece pairs of two unions of polytopes that neither their balls nor a shared
    direction separate (:mod:`swqp.starworld.merge`).

    Args:
        b1, b2: (P, F) offsets, the first D faces on the shared directions.
        c1, r1, c2, r2: (P, 3) centres and (P,) radii of balls holding the pieces.
        opposite: (D,) index of each shared direction's opposite.
        tol: a shared direction separates when b1[p, d] + b2[q, -d] < -tol.

    Returns:
        the (k,) pieces of the first and of the second union, pair by pair.
    """
    P1, P2, D = b1.shape[0], b2.shape[0], opposite.shape[0]
    first = np.empty(P1 * P2, dtype=np.int64)
    second = np.empty(P1 * P2, dtype=np.int64)
    k = 0
    for p in range(P1):
        for q in range(P2):
            dx = c1[p, 0] - c2[q, 0]
            dy = c1[p, 1] - c2[q, 1]
            dz = c1[p, 2] - c2[q, 2]
            reach = r1[p] + r2[q]
            if dx * dx + dy * dy + dz * dz > reach * reach:
                continue
            apart = False
            for d in range(D):
                if b1[p, d] + b2[q, opposite[d]] < -tol:
                    apart = True
                    break
            if not apart:
                first[k], second[k] = p, q
                k += 1
    return first[:k], second[:k]


@njit(cache=True, nogil=True)
def deepest_point(
    table: tuple, members: np.ndarray, y: np.ndarray, depth: float, steps: int
) -> np.ndarray:
    """Averaged projections of ``y`` (3,) onto the members (rows of ``table``) eroded by
    ``depth``, m: a point deep in all of them when they share one (``steps`` of the
    averaged-projection method)."""
    y = y.copy()
    step = np.empty(3)
    for _ in range(steps):
        count = 0
        step[:] = 0.0
        for a in range(members.shape[0]):
            d, n = point_distance(row(table, members[a]), y)
            if d + depth > 0.0:
                for c in range(3):
                    step[c] += (d + depth) * n[c]
                count += 1
        if count == 0:
            break
        for c in range(3):
            y[c] -= step[c] / count
    return y


@njit(cache=True, nogil=True)
def _lens_and_common(
    table: tuple, members: np.ndarray, depth: float, steps: int
) -> tuple[np.ndarray, np.ndarray]:
    """(k, 3) the middle of each pairwise overlap of members along their centre line, and
    the deepest common point found from their mean (:func:`deepest_point`)."""
    center = TableArrays(*table).center
    P = members.shape[0]
    lens = np.empty((P * (P - 1) // 2, 3))
    k = 0
    e = np.empty(3)
    for a in range(P):
        i = members[a]
        shape_i = row(table, i)
        for b in range(a + 1, P):
            j = members[b]
            nd = 0.0
            for c in range(3):
                e[c] = center[j, c] - center[i, c]
                nd += e[c] * e[c]
            nd = math.sqrt(nd)
            if nd <= 1e-12:
                lens[k] = center[i]
                k += 1
                continue
            for c in range(3):
                e[c] /= nd
            far_i = support_value(shape_i, e)
            for c in range(3):
                e[c] = -e[c]
            near_j = -support_value(row(table, j), e)
            for c in range(3):
                e[c] = -e[c]
            if near_j <= far_i:
                along = e[0] * center[i, 0] + e[1] * center[i, 1] + e[2] * center[i, 2]
                for c in range(3):
                    lens[k, c] = center[i, c] + (0.5 * (far_i + near_j) - along) * e[c]
                k += 1
    lens = lens[:k]
    start = np.zeros(3)
    if k:
        for r in range(k):
            start += lens[r]
        start /= k
    else:
        for a in range(P):
            start += center[members[a]]
        start /= P
    if P == 1:
        return lens, start
    common = deepest_point(table, members, start, depth, steps)
    return lens, common


@njit(cache=True, nogil=True)
def search_kernel(
    table: tuple,
    members: np.ndarray,
    points: np.ndarray,
    toward: np.ndarray,
    valid: np.ndarray,
    side: np.ndarray,
    perps: np.ndarray,
    origin: np.ndarray,
    axis: np.ndarray,
    length: float,
    settings: np.ndarray,
    pushes: np.ndarray,
    steps: int,
) -> tuple[bool, np.ndarray, float]:
    """Steps 3-4 of :mod:`swqp.starworld.kernel`: the candidates, their certified balls
    and their score; the best candidate and its radius (``False`` if none holds a ball).

    Args:
        table: the grown shapes, :attr:`swqp.geometry.table.ShapeTable.arrays`.
        members, points, toward, valid: as for :func:`shadow_certificates`.
        side: (3,) unit side, or zeros for none (then ``perps``, ``origin``, ``axis``
            and ``length`` are not used).
        settings: (6,) the largest and smallest kernel radius, the axis clearance, the
            axis weight and the side weight (:class:`swqp.StarWorldParams`), and 1.0
            if there is a side.
        pushes: (n,) pushes from the common point toward the side, in cluster radii.
        steps: the deepest-common-point iteration's steps.
    """
    cap, min_r, axis_clearance, axis_weight, side_weight = (
        settings[0], settings[1], settings[2], settings[3], settings[4],
    )  # fmt: skip
    has_side = settings[5] > 0.0
    t = TableArrays(*table)
    center, bound = t.center, t.bound
    P = members.shape[0]
    centroid = np.zeros(3)
    for a in range(P):
        centroid += center[members[a]]
    centroid /= P
    radius_c = 0.0
    for a in range(P):
        i = members[a]
        d = math.sqrt(((center[i] - centroid) ** 2).sum()) + bound[i]
        radius_c = max(radius_c, d)
    lens, common = _lens_and_common(table, members, cap, steps)
    # the candidates, in the order of the module docstring
    extra = (1 + perps.shape[0] + pushes.shape[0] + P) if has_side else 0
    cand = np.empty((1 + lens.shape[0] + P + extra, 3))
    n = 0
    cand[n] = common
    n += 1
    for r in range(lens.shape[0]):
        cand[n] = lens[r]
        n += 1
    for a in range(P):
        cand[n] = center[members[a]]
        n += 1
    if has_side:
        depth_c = -np.inf
        for a in range(P):
            d, _ = point_distance(row(table, members[a]), common)
            depth_c = max(depth_c, d)
        if depth_c < -min_r:
            # inside every member: toward the side and around the axis, as deep in the
            # common part as the kernel ball allows (no hull growth at all)
            for r in range(1 + perps.shape[0]):
                u = side if r == 0 else perps[r - 1]
                reach = np.inf
                for a in range(P):
                    i = members[a]
                    kind, c, R, s, v, f, margin = row(table, i)
                    eroded = max(margin - cap, 0.0)
                    far = bound[i] - margin + eroded
                    far += math.sqrt(((common - c) ** 2).sum())
                    exit_t = ray_exit((kind, c, R, s, v, f, eroded), far, common, u)
                    reach = min(reach, exit_t)
                cand[n] = common + 0.85 * reach * u
                n += 1
        for r in range(pushes.shape[0]):
            cand[n] = common + pushes[r] * radius_c * side
            n += 1
        for a in range(P):
            i = members[a]
            cand[n] = center[i] + 0.5 * bound[i] * side
            n += 1
    cand = cand[:n]
    clearance, _ = shadow_certificates(
        table, members, points, toward, valid, cand, False, 2.0 * min_r, 2.0 * cap
    )
    best = np.inf
    best_j = -1
    best_rho = 0.0
    for j in range(n):
        rho = min(cap, 0.5 * clearance[j])
        if rho < min_r:  # the depth only lowers the radius
            continue
        k = cand[j]
        worst = -np.inf
        growth = 0.0
        depths = np.empty(P)
        for a in range(P):
            d, _ = point_distance(row(table, members[a]), k)
            depths[a] = d
            worst = max(worst, d)
        if worst < 0.0:
            rho = min(rho, max(-worst, 0.25 * cap))
        if rho < min_r:
            continue
        for a in range(P):
            growth += max(depths[a] + rho, 0.0)  # how far the ball sticks out, m
        cost = growth
        if has_side:
            rel = k - origin
            along_raw = rel[0] * axis[0] + rel[1] * axis[1] + rel[2] * axis[2]
            along = min(max(along_raw, 0.0), length)
            d_axis = math.sqrt(((rel - along * axis) ** 2).sum())
            off = max(axis_clearance * radius_c, 1e-9)
            cost += axis_weight * radius_c * max(0.0, 1.0 - d_axis / off)
            lateral = rel - along_raw * axis
            cost += side_weight * max(
                0.0, -(lateral[0] * side[0] + lateral[1] * side[1] + lateral[2] * side[2])
            )
        cost += 1e-6 * math.sqrt(((k - common) ** 2).sum())  # a deterministic tie-break
        if cost < best:
            best, best_j, best_rho = cost, j, rho
    if best_j < 0:
        return False, common, 0.0
    return True, cand[best_j].copy(), best_rho
