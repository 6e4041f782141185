r"""Compiled inner loops of the star-world build: shadow certificates and hull queries.

**Shadow certificates** (DESIGN, admissible kernel). For a convex member O and an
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

from swqp.geometry._kernels import support_value

#: a certificate needs g(u) <= -POLAR_TOL, m (strict separation, above rounding)
POLAR_TOL = 1e-9
#: bisection steps on the arc (angular precision ~ angle / 2^steps)
ARC_STEPS = 16


@njit(cache=True, nogil=True)
def _g(kind, c, R, s, verts, margin, x, u, minus) -> float:  # noqa: ANN001 - compiled
    """u . x + h_O(-u) (``minus`` is scratch space)."""
    for i in range(3):
        minus[i] = -u[i]
    return (
        u[0] * x[0] + u[1] * x[1] + u[2] * x[2] + support_value(kind, c, R, s, verts, margin, minus)
    )


@njit(cache=True, nogil=True)
def _arc(u0: np.ndarray, z: np.ndarray, t: float, out: np.ndarray) -> None:
    """out = the unit vector of u0 + t (z - u0)."""
    n = 0.0
    for i in range(3):
        out[i] = u0[i] + t * (z[i] - u0[i])
        n += out[i] * out[i]
    n = math.sqrt(n)
    for i in range(3):
        out[i] = out[i] / n if n > 0.0 else (1.0 if i == 0 else 0.0)


@njit(cache=True, nogil=True)
def _pair_clearance(
    kind, center, rotation, size, vert_start, verts, margin, i, x, u0, k, floor, enough, scratch
) -> float:  # noqa: ANN001 - compiled
    """The certified clearance of centre ``k`` from the shadow of member row ``i`` seen
    from ``x`` (module docstring); the certificate's direction is left in scratch[2].
    The bisection stops once the clearance is surely below ``floor`` or at least
    ``enough``."""
    minus, z, trial = scratch[0], scratch[1], scratch[2]
    v = verts[vert_start[i] : vert_start[i + 1]]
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
    args = (kind[i], center[i], rotation[i], size[i], v, margin[i], x)
    if dist > 0.0 and _g(*args, z, minus) <= -POLAR_TOL:
        trial[0], trial[1], trial[2] = z[0], z[1], z[2]
        return dist
    lo, hi = 0.0, 1.0
    for _ in range(ARC_STEPS):
        mid = 0.5 * (lo + hi)
        _arc(u0, z, mid, trial)
        if _g(*args, trial, minus) <= -POLAR_TOL:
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
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    margin: np.ndarray,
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
        kind ... margin: the scene's :class:`~swqp.geometry.table.ShapeTable` arrays.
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
                kind, center, rotation, size, vert_start, verts, margin, members[last_a],
                points[last_b], toward[last_a, last_b], k, floor_, enough_, scratch,
            )  # fmt: skip
        if worst >= floor_:
            for bb in range(q):
                b = (bb + q - 1) % q  # the last point (the goal) first: it rejects most
                for a in range(P):
                    if not valid[a, b] or (a == last_a and b == last_b):
                        continue
                    value = _pair_clearance(
                        kind, center, rotation, size, vert_start, verts, margin, members[a],
                        points[b], toward[a, b], k, floor_, enough_, scratch,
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
    A: np.ndarray, b: np.ndarray, points: np.ndarray, check: np.ndarray, tol: float
) -> bool:
    """Whether every point with ``check`` is strictly outside (by more than ``tol``) every
    piece ``{y : A[p] y <= b[p]}`` of a hull. A: (P, F, 3), b: (P, F), points: (q, 3)."""
    for p in range(A.shape[0]):
        for k in range(points.shape[0]):
            if not check[k]:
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
    kind: np.ndarray,
    center: np.ndarray,
    rotation: np.ndarray,
    size: np.ndarray,
    vert_start: np.ndarray,
    verts: np.ndarray,
    support: np.ndarray,
    opposite: np.ndarray,
    first: np.ndarray,
    second: np.ndarray,
    planar: bool,
) -> np.ndarray:
    """(k,) a lower bound of the distance between the (ungrown) shapes of each pair.

    The separating-axis bound :math:`\\max_a -(h_i(a) + h_j(-a))` over the shared
    directions (``support`` (N, D) their values, ``opposite`` the index of -a) and the
    body axes of both shapes (which makes it exact for two boxes face to face).
    Negative when the bound cannot separate them (they may intersect). ``planar``: a
    2-D scene (in the plane z = 0), whose out-of-plane axes separate nothing.
    """
    out = np.empty(first.shape[0])
    a = np.empty(3)
    for k in range(first.shape[0]):
        i, j = first[k], second[k]
        best = -np.inf
        for d in range(support.shape[1]):
            value = -(support[i, d] + support[j, opposite[d]])
            if value > best:
                best = value
        vi = verts[vert_start[i] : vert_start[i + 1]]
        vj = verts[vert_start[j] : vert_start[j + 1]]
        for owner in (i, j):
            for col in range(3):
                for sign in (-1.0, 1.0):
                    for r in range(3):
                        a[r] = sign * rotation[owner, r, col]
                    if planar and abs(a[2]) > 0.5:
                        continue
                    hi = support_value(kind[i], center[i], rotation[i], size[i], vi, 0.0, a)
                    hj = support_value(kind[j], center[j], rotation[j], size[j], vj, 0.0, -a)
                    if -(hi + hj) > best:
                        best = -(hi + hj)
        out[k] = best
    return out
