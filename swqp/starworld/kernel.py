r"""Admissible kernel: exact exclusion test and certified kernel balls (DESIGN 3.1).

Dahlin & Karayiannidis define the admissible kernel of a cluster as the set of
points k such that no excluded point :math:`\bar x` (the robot points and the goal)
lies in :math:`\mathrm{CH}(O_i \cup \{k\})` for any member :math:`O_i`. For a
convex O and :math:`\bar x \notin O`, :math:`\bar x \in \mathrm{CH}(O \cup K)` iff
:math:`\mathrm{CH}(K)` meets the *shadow*

.. math::

    S(\bar x, O) = \{\bar x + t(\bar x - o) : t \ge 0,\ o \in O\}
                 = \bar x + C, \qquad C = \mathrm{cone}(\bar x - O),

so k is forbidden iff the ray from :math:`\bar x` along :math:`\bar x - k` hits O
(:meth:`Obstacle.ray_hits`, exact).

**Certificate of a kernel ball** (used to certify B(k, ρ) ⊇ CH(K)). S is a closed
convex cone with apex :math:`\bar x`; a compact convex set B is disjoint from it iff
a hyperplane strictly separates them, and for a cone the hyperplane can be taken
through the apex (a linear function bounded above on a cone is <= 0 on it). With
the polar cone

.. math::

    C^\circ = \{u : u\cdot(\bar x - o) \le 0\ \forall o \in O\}
            = \{u : g(u) := u\cdot\bar x + h_O(-u) \le 0\},

(:math:`h_O` the support function), Moreau's decomposition gives
:math:`\mathrm{dist}(k, S) = \max_{u \in C^\circ, \|u\| \le 1} u\cdot(k - \bar x)`.
Hence **any** unit u with :math:`g(u) \le 0` proves
:math:`\mathrm{dist}(k, S) \ge u\cdot(k - \bar x)`, and B(k, ρ) misses S if that
bound exceeds ρ. Membership :math:`g(u) \le 0` is checked with the exact support
function, so a certificate is never wrong; a poor u only makes it loose. The half
space :math:`\{y : u\cdot(y - \bar x) \ge 0\}` then contains O and B(k, ρ), hence
:math:`\mathrm{CH}(O \cup K)`, with :math:`\bar x` on its boundary: the hull
builder adds ``-u`` as a face so that the *stored* polytope excludes
:math:`\bar x` too.

How u is found: start from :math:`u_0 = -\nabla d_O(\bar x)` (toward the closest
point of O, :math:`g(u_0) = -d_O(\bar x) < 0`), and walk the great circle toward
:math:`\hat z = (k - \bar x)/\|k - \bar x\|`. If :math:`\hat z \in C^\circ`, the
apex is the closest point of S and the bound is exact. Otherwise the feasible part
of the arc is an interval starting at :math:`u_0` (:math:`C^\circ` is convex), found
by bisection. For a sphere, :math:`C^\circ` is a circular cone of half-angle
:math:`\arccos(r/D)` about :math:`u_0`, the walk is optimal and done in closed form
(exact distance to the circular shadow cone). The closed form uses the ball of
radius :math:`r + \tau` (:math:`\tau` = ``_POLAR_TOL``): its certificates then
satisfy :math:`g(u) \le -\tau` like those of the other shapes, so that the stored
separating face keeps :math:`\bar x` strictly outside (not on the face up to
rounding), and the bound is the exact distance to the shadow of that slightly
larger ball (conservative by about :math:`\tau`). In 3-D the arc walk is a lower
bound for other shapes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swqp.starworld.scene import ObstacleTable

#: tolerance of the polar-cone test g(u) <= -tol, m (strict separation)
_POLAR_TOL = 1e-9
#: bisection steps of the great-circle walk (angular precision ~ angle / 2^steps)
_ARC_STEPS = 14


def regular_simplex(dim: int) -> np.ndarray:
    """(n+1, n) vertices of a regular simplex centred at 0, on the unit sphere.

    2-D: an equilateral triangle; 3-D: a regular tetrahedron (paper, Sec. Kernel Selection).
    """
    if dim == 2:
        ang = np.pi / 2 + 2 * np.pi * np.arange(3) / 3
        return np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.array(
        [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
    ) / np.sqrt(3.0)


_SIMPLEX = {n: regular_simplex(n) for n in (2, 3)}
for _simplex in _SIMPLEX.values():
    _simplex.setflags(write=False)


def kernel_points(center: np.ndarray, radius: float) -> np.ndarray:
    """(n+1, n) kernel points K: a regular simplex inscribed in B(center, radius)."""
    return center[None, :] + radius * _SIMPLEX[center.shape[0]]


@dataclass(frozen=True)
class ShadowClearance:
    """Certified clearances of candidate kernel centres from the shadows of P obstacles.

    Attributes:
        clearance: (P, q, c) lower bound of dist(candidate c, S(x̄_q, O_p)), m;
            ``+inf`` for excluded points inside O_p (they cannot be excluded).
        direction: (P, q, c, n) unit certificate u in the polar cone: O_p lies in
            ``{y : u.(y - x̄_q) >= 0}`` and ``u.(k_c - x̄_q) = clearance``.
        valid: (P, q) False where x̄_q lies inside O_p (the pair is not constrained).
    """

    clearance: np.ndarray
    direction: np.ndarray
    valid: np.ndarray


def _unit(v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    n = np.sqrt(np.einsum("...n,...n->...", v, v))[..., None]
    return v / np.where(n > 1e-15, n, 1.0), n[..., 0]


def _perpendicular(u: np.ndarray) -> np.ndarray:
    """A unit vector perpendicular to each row of u (..., n)."""
    dim = u.shape[-1]
    if dim == 2:
        return np.stack([-u[..., 1], u[..., 0]], axis=-1)
    axis = np.zeros_like(u)
    pick = np.argmin(np.abs(u), axis=-1)
    np.put_along_axis(axis, pick[..., None], 1.0, axis=-1)
    return _unit(_cross(u, axis))[0]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise 3-D cross product (np.cross has a large fixed overhead)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0], axis=-1)


def shadow_clearance(
    table: ObstacleTable,
    members: np.ndarray,
    excluded: np.ndarray,
    candidates: np.ndarray,
    with_directions: bool = True,
) -> ShadowClearance:
    """Certified lower bounds of dist(k, S(x̄, O_i)) for all (member, x̄, k) triples.

    Args:
        table: the obstacle table.
        members: (P,) obstacle indices.
        excluded: (q, n) excluded points x̄, m.
        candidates: (c, n) candidate kernel centres k, m.
        with_directions: also return the certificates u (else ``direction`` is empty).

    Returns:
        clearance (P, q, c), direction (P, q, c, n), valid (P, q).
    """
    members = np.asarray(members, dtype=int)
    dim = table.dim
    P, q, c = members.size, excluded.shape[0], candidates.shape[0]
    clearance = np.empty((P, q, c))
    direction = np.empty((P, q, c, dim) if with_directions else (0,))
    bound = excluded is table.excluded  # classified once per build (ObstacleTable)
    if bound:
        valid = table.outside[members]  # (P, q)
    else:
        valid = table.signed_distance(members, excluded) > 1e-9
    z = candidates[None, :, :] - excluded[:, None, :]  # (q, c, n)
    zhat, length = _unit(z)
    sph = np.flatnonzero(table.is_sphere[members])
    if sph.size:
        idx = members[sph]
        w = table.centers[idx][:, None, :] - excluded[None, :, :]  # (S, q, n)
        u0, dist_c = _unit(w)
        # polar cone of a ball: a circular cone about u0 of half-angle acos(r / D); the
        # ball of radius r + tol gives certificates with g(u) <= -tol (module docstring)
        radius = table.sphere_radius[idx][:, None] + _POLAR_TOL
        cos_h = np.clip(radius / np.maximum(dist_c, 1e-15), -1.0, 1.0)
        sin_h = np.sqrt(1.0 - cos_h**2)
        cos_psi = np.clip(np.einsum("qcn,sqn->sqc", zhat, u0), -1.0, 1.0)
        sin_psi = np.sqrt(1.0 - cos_psi**2)
        inside = cos_psi >= cos_h[..., None]
        # cos(psi - half): the exact distance to the shadow cone, over |z|
        edge = cos_psi * cos_h[..., None] + sin_psi * sin_h[..., None]
        clearance[sph] = length[None] * np.where(inside, 1.0, edge)
        if with_directions:
            tang, tnorm = _unit(zhat[None] - cos_psi[..., None] * u0[:, :, None, :])
            # z along u0: the edge direction is only needed outside the polar cone
            degenerate = (tnorm < 1e-12) & ~inside
            if np.any(degenerate):
                tang[degenerate] = _perpendicular(
                    np.broadcast_to(u0[:, :, None, :], tang.shape)[degenerate]
                )
            u_edge = cos_h[..., None, None] * u0[:, :, None, :] + sin_h[..., None, None] * tang
            direction[sph] = np.where(inside[..., None], zhat[None], u_edge)
    for row in np.flatnonzero(~table.is_sphere[members]):
        lam, u = _generic_clearance(table, int(members[row]), excluded, z, zhat, length, bound)
        clearance[row] = lam
        if with_directions:
            direction[row] = u
    clearance = np.where(valid[..., None], clearance, np.inf)
    return ShadowClearance(clearance, direction, valid)


@dataclass(frozen=True)
class SphereShadows:
    """Shadow clearances of candidates for a cluster of spheres (:func:`sphere_clearance`).

    Attributes:
        clearance: (c,) min over (member, excluded point) of the exact distance of
            candidate c to the shadow cone, m (``+inf`` without constrained pairs).
        valid: (P, q) False where x̄_q lies inside member p (not constrained).
    """

    clearance: np.ndarray
    valid: np.ndarray
    _cos_psi: np.ndarray  # (P, q, c)
    _zhat: np.ndarray  # (q, c, n)
    _u0: np.ndarray  # (P, q, n)
    _cos_h: np.ndarray  # (P, q)
    _sin_h: np.ndarray  # (P, q)

    def direction(self, w: int) -> np.ndarray:
        """(P, q, n) certificates u of candidate ``w`` (same as :func:`shadow_clearance`)."""
        cos_psi = self._cos_psi[:, :, w]
        zhat = self._zhat[:, w, :]
        u0, cos_h = self._u0, self._cos_h[..., None]
        inside = cos_psi >= self._cos_h
        tang, tnorm = _unit(zhat[None] - cos_psi[..., None] * u0)
        degenerate = (tnorm < 1e-12) & ~inside
        if degenerate.any():
            tang[degenerate] = _perpendicular(u0[degenerate])
        u_edge = cos_h * u0 + self._sin_h[..., None] * tang
        return np.where(inside[..., None], zhat[None], u_edge)


def sphere_clearance(
    table: ObstacleTable, members: np.ndarray, candidates: np.ndarray
) -> SphereShadows:
    """Exact shadow clearances of candidate centres when every member is a :class:`Sphere`.

    The closed form of :func:`shadow_clearance` for balls (distance to a circular
    cone), for the excluded points bound to ``table`` and with the polar cones
    precomputed once per build (:meth:`ObstacleTable.sphere_polar`); certificates
    are made only for the chosen candidate (:meth:`SphereShadows.direction`).
    """
    u0_all, cos_all, sin_all = table.sphere_polar(_POLAR_TOL)
    u0, cos_h, sin_h = u0_all[members], cos_all[members], sin_all[members]
    valid = table.outside[members]
    z = candidates[None, :, :] - table.excluded[:, None, :]  # (q, c, n)
    zhat, length = _unit(z)
    cos_psi = np.einsum("qcn,sqn->sqc", zhat, u0)
    np.minimum(np.maximum(cos_psi, -1.0, out=cos_psi), 1.0, out=cos_psi)  # np.clip, cheaper
    inside = cos_psi >= cos_h[..., None]
    edge = cos_psi * cos_h[..., None] + np.sqrt(1.0 - cos_psi**2) * sin_h[..., None]
    clearance = np.where(
        valid[..., None], length[None] * np.where(inside, 1.0, edge), np.inf
    ).reshape(-1, candidates.shape[0])
    if clearance.shape[0]:
        best = np.minimum.reduce(clearance, axis=0)
    else:
        best = np.full(candidates.shape[0], np.inf)
    return SphereShadows(best, valid, cos_psi, zhat, u0, cos_h, sin_h)


def _generic_clearance(
    table: ObstacleTable,
    index: int,
    excluded: np.ndarray,
    z: np.ndarray,
    zhat: np.ndarray,
    length: np.ndarray,
    bound: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """Great-circle walk from u0 toward z/|z| inside the polar cone (module docstring)."""
    dim = table.dim
    q, c = z.shape[0], z.shape[1]
    if bound:
        u0, g0 = table.polar_start(index)
    else:
        u0 = -table.normal(index, excluded)  # (q, n)
        g0 = np.einsum("qn,qn->q", u0, excluded) + table.support_of(index, -u0)
    u = np.broadcast_to(u0[:, None, :], z.shape).copy()
    ok0 = g0 <= -_POLAR_TOL
    xq = np.broadcast_to(excluded[:, None, :], z.shape).reshape(-1, dim)

    def polar(dirs: np.ndarray) -> np.ndarray:
        flat = dirs.reshape(-1, dim)
        g = np.einsum("mn,mn->m", flat, xq) + table.support_of(index, -flat)
        return (g <= -_POLAR_TOL).reshape(q, c)

    full = polar(zhat) & (length > 1e-12)
    u[full] = zhat[full]
    todo = ~full
    if np.any(todo):
        # bisect only the pairs whose z/|z| is outside the polar cone (usually a few)
        qi, ci = np.nonzero(todo)
        start, goal, x = u0[qi], zhat[qi, ci], excluded[qi]
        lo = np.zeros(qi.size)
        hi = np.ones(qi.size)
        for _ in range(_ARC_STEPS):
            mid = 0.5 * (lo + hi)
            cand = _unit((1.0 - mid)[:, None] * start + mid[:, None] * goal)[0]
            g = np.einsum("mn,mn->m", cand, x) + table.support_of(index, -cand)
            feas = g <= -_POLAR_TOL
            lo = np.where(feas, mid, lo)
            hi = np.where(feas, hi, mid)
        u[qi, ci] = _unit((1.0 - lo)[:, None] * start + lo[:, None] * goal)[0]
    clearance = np.einsum("qcn,qcn->qc", u, z)
    # a shape whose normal is not the exact distance gradient: no certificate
    return np.where(ok0[:, None], clearance, -np.inf), u


def is_admissible(
    table: ObstacleTable, members: np.ndarray, excluded: np.ndarray, points: np.ndarray
) -> np.ndarray:
    """(m,) exact pointwise admissibility: no ``ray_hits(x̄, x̄ - k)`` (x̄ outside the member)."""
    ok = np.ones(points.shape[0], dtype=bool)
    for i in members:
        inside = table.signed_distance([i], excluded)[0] <= 0.0
        obstacle = table.obstacles[int(i)]
        for x, skip in zip(excluded, inside, strict=True):
            if not skip:
                ok &= ~obstacle._ray_hits(x, x[None, :] - points)
    return ok
