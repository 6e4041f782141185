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

Along the chord :math:`v(s) = u_0 + s(\hat z - u_0)`, :math:`g(v(s))` is convex in
s, so the feasible arc is :math:`[0, s^*]`. For a box it is piecewise linear (kinks
where a body coordinate of v changes sign) and for an ellipsoid
:math:`\{c + R\,\mathrm{diag}(a) w : |w| \le 1\}` its root solves a quadratic, so
:math:`s^*` is found in closed form, on the shape grown by :math:`2\tau`; the end
point is then checked with the exact support function (:math:`g \le -\tau`) and
bisected like other shapes in the rare case it fails. In 2-D the walk from
:math:`u_0` is optimal (the polar cone is a wedge), so these certificates are the
exact distance to the shadow of the grown shape.

For members that are all boxes and ellipsoids the walks (starts, closed-form ends,
exact checks, bisection) run compiled, row by row
(:mod:`swqp.starworld._shadow_kernels`; the numpy code here is the reference,
``_shadow_kernels.COMPILED = False``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swqp.starworld import _shadow_kernels
from swqp.starworld.scene import BOX, ELLIPSOID, ObstacleTable, last_axis_sum

#: tolerance of the polar-cone test g(u) <= -tol, m (strict separation)
_POLAR_TOL = 1e-9
#: the certificates of a ball are those of the ball grown by up to this much (half
#: the point's distance to it, and at least _POLAR_TOL), m: the stored separating
#: face then keeps the point that far outside, so that a robot point moving toward
#: the hull still passes the reuse certificate on the next ticks
_BALL_FACE_MARGIN_M = 1e-3


def ball_growth(distance: np.ndarray, radius: np.ndarray) -> np.ndarray:
    """Growth of a ball (radius ``radius``) for the certificates of points at centre
    distance ``distance`` (:data:`_BALL_FACE_MARGIN_M`), m."""
    return np.minimum(np.maximum(0.5 * (distance - radius), _POLAR_TOL), _BALL_FACE_MARGIN_M)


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
    return center + radius * _SIMPLEX[center.shape[0]]  # broadcast over the n + 1 rows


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
    pick = np.abs(u).argmin(axis=-1)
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
    sph = table.is_sphere[members].nonzero()[0]
    if sph.size:
        idx = members[sph]
        w = table.centers[idx][:, None, :] - excluded[None, :, :]  # (S, q, n)
        u0, dist_c = _unit(w)
        # polar cone of a ball: a circular cone about u0 of half-angle acos(r / D); the
        # ball grown by tau >= tol gives certificates with g(u) <= -tau (module docstring)
        radius = table.sphere_radius[idx][:, None]
        radius = radius + ball_growth(dist_c, radius)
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
            if degenerate.any():
                tang[degenerate] = _perpendicular(
                    np.broadcast_to(u0[:, :, None, :], tang.shape)[degenerate]
                )
            u_edge = cos_h[..., None, None] * u0[:, :, None, :] + sin_h[..., None, None] * tang
            direction[sph] = np.where(inside[..., None], zhat[None], u_edge)
    gen = (~table.is_sphere[members]).nonzero()[0]
    if gen.size and _shadow_kernels.COMPILED and table.boxes_or_ellipsoids(members[gen]):
        lam, u = _compiled_walks(
            table, members[gen], excluded, candidates, valid[gen], with_directions
        )
        clearance[gen] = lam
        if with_directions:
            direction[gen] = u
    elif gen.size:
        lam, u = _generic_clearance(table, members[gen], excluded, z, zhat, length, valid[gen])
        clearance[gen] = lam
        if with_directions:
            direction[gen] = u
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
    u0_all, cos_all, sin_all = table.sphere_polar(ball_growth)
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


#: margin of the lower bound that skips a (member, point, candidate) walk, m (rounding)
_SKIP_MARGIN = 1e-9


@dataclass(frozen=True)
class CappedClearance:
    """Shadow clearances of candidates, exact wherever they can limit the kernel radius.

    Made by :func:`capped_clearance`. Attributes:
        clearance: (c,) ``m_c`` with ``min(cap, m_c / 2)`` equal to ``min(cap, mu_c / 2)``,
            ``mu_c`` the min over (member, excluded point) of the clearances of
            :func:`shadow_clearance` (``+inf`` without constrained pairs).
        valid: (P, q) False where x̄_q lies inside member p (not constrained).
    """

    clearance: np.ndarray
    valid: np.ndarray
    _table: ObstacleTable
    _members: np.ndarray
    _candidates: np.ndarray
    _u0: np.ndarray  # (P, q, n) walk starts
    _ok0: np.ndarray  # (P, q) starts with g(u0) <= -tol

    def direction(self, w: int) -> np.ndarray:
        """(P, q, n) certificates u of candidate ``w`` (those of :func:`shadow_clearance`).

        For boxes and ellipsoids this is one compiled call
        (:func:`swqp.starworld._shadow_kernels.certificates`, row by row as
        :func:`capped_clearance`). The numpy path makes the test ``g(z/|z|) <= -tol``
        of a one-kind cluster for all members at once with matrix products, whose
        rounding (~1e-16) differs from the row-wise evaluation: the two can only
        disagree on a u whose margin is within rounding of the tolerance, and either
        choice is a valid certificate.
        """
        t, members, u0 = self._table, self._members, self._u0
        if _shadow_kernels.COMPILED and t.boxes_or_ellipsoids(members):
            return _shadow_kernels.certificates(
                t.kind, t.centers, t.frame, t.size, members, t.excluded, self._candidates, w,
                u0, self._ok0,
            )  # fmt: skip
        P, q, n = u0.shape
        x = t.excluded
        zhat, length = _unit(self._candidates[w] - x)  # (q, n)
        kind = t.uniform_kind
        if kind == -1:  # the kind the members share, if they do
            kinds = t.kind[members]
            kind = int(kinds[0]) if bool((kinds == kinds[0]).all()) else -1
        if kind in (BOX, ELLIPSOID):
            # g(z/|z|) = z/|z| . x + h(-z/|z|) of every member at once (Box/Ellipsoid._support)
            d = -zhat
            body = (d @ t.frame[members]) * t.size[members][:, None, :]  # (P, q, n)
            if kind == BOX:
                h = t.centers[members] @ d.T + last_axis_sum(np.abs(body, out=body))
            else:
                h = t.centers[members] @ d.T + np.sqrt(np.einsum("pqk,pqk->pq", body, body))
            g = np.einsum("qn,qn->q", zhat, x)[None, :] + h
            full = (g <= -_POLAR_TOL) & (length > 1e-12)[None, :]
            u = np.where(full[..., None], zhat[None], u0)
            todo = ~full & self._ok0
            if todo.any():
                pi, qi = np.nonzero(todo)
                u[pi, qi] = _arc_end(t, members[pi], u0[pi, qi], zhat[qi], x[qi])
            return u
        obs = np.repeat(members, q)
        xr = np.broadcast_to(x, (P, q, n)).reshape(-1, n)
        zr = np.broadcast_to(zhat, (P, q, n)).reshape(-1, n)
        full = _polar_ok(t, obs, zr, xr) & np.tile(length > 1e-12, P)
        start = u0.reshape(-1, n)
        u = np.where(full[:, None], zr, start)
        todo = ~full & self._ok0.reshape(-1)
        if todo.any():
            u[todo] = _arc_end(t, obs[todo], start[todo], zr[todo], xr[todo])
        return u.reshape(P, q, n)


def capped_clearance(
    table: ObstacleTable, members: np.ndarray, candidates: np.ndarray, cap: float
) -> CappedClearance:
    """The kernel-radius part of :func:`shadow_clearance` for clusters without spheres.

    The radius of a kernel ball is ``min(cap, clearance / 2)``, so a clearance of at
    least ``2 cap`` never limits it. Along the walk from u0 toward z/|z| the angle to z
    decreases, so ``u0 . z`` is a lower bound of the certified clearance (and ``|z|``,
    the clearance of z/|z| itself, is larger still): the walk (support evaluations,
    arc ends) is made only for the triples whose bound is below ``2 cap`` (few: an
    excluded point is seldom that close to a kernel candidate), with the excluded
    points bound to ``table``; the other triples keep their bound, which is at least
    ``2 cap`` and so gives the same radius. The certificates are made only for the
    chosen candidate (:meth:`CappedClearance.direction`). Boxes and ellipsoids: one
    compiled call (:func:`swqp.starworld._shadow_kernels.capped_clearance`).
    """
    x = table.excluded
    valid = table.outside[members]
    u0, g0 = table.polar_starts(members)
    ok0 = g0 <= -_POLAR_TOL  # implies valid (rows of points not outside have g0 = 1)
    if _shadow_kernels.COMPILED and table.boxes_or_ellipsoids(members):
        best = _shadow_kernels.capped_clearance(
            table.kind, table.centers, table.frame, table.size, members, x, candidates, cap,
            u0, ok0, valid,
        )  # fmt: skip
        return CappedClearance(best, valid, table, members, candidates, u0, ok0)
    z = candidates[None, :, :] - x[:, None, :]  # (q, c, n)
    # one matrix product per excluded point (einsum is ~10x slower on large clusters);
    # its rounding does not matter: the bound only skips triples at least _SKIP_MARGIN
    # beyond 2 cap, and as a value it never limits a radius (see the docstring)
    lower = np.matmul(u0.transpose(1, 0, 2), z.transpose(0, 2, 1)).transpose(1, 0, 2)
    clearance = np.where(ok0[..., None], lower, -np.inf)
    need = (lower < 2.0 * cap + _SKIP_MARGIN) & ok0[..., None]
    if need.any():
        pi, qi, ci = np.nonzero(need)
        zr = z[qi, ci]
        zhat, length = _unit(zr)
        obs, xr, start = members[pi], x[qi], u0[pi, qi]
        full = _polar_ok(table, obs, zhat, xr) & (length > 1e-12)
        u = np.where(full[:, None], zhat, start)
        todo = ~full
        if todo.any():
            u[todo] = _arc_end(table, obs[todo], start[todo], zhat[todo], xr[todo])
        clearance[pi, qi, ci] = np.einsum("rn,rn->r", u, zr)
    clearance = np.where(valid[..., None], clearance, np.inf).reshape(-1, candidates.shape[0])
    if clearance.shape[0]:
        best = np.minimum.reduce(clearance, axis=0)
    else:
        best = np.full(candidates.shape[0], np.inf)
    return CappedClearance(best, valid, table, members, candidates, u0, ok0)


def _generic_clearance(
    table: ObstacleTable,
    indices: np.ndarray,
    excluded: np.ndarray,
    z: np.ndarray,
    zhat: np.ndarray,
    length: np.ndarray,
    valid: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Great-circle walk from u0 toward z/|z| inside the polar cone (module docstring).

    For G obstacles ``indices`` at once: clearances (G, q, c) and certificates
    (G, q, c, n). ``valid`` (G, q) marks the excluded points outside each obstacle.
    The end of the feasible arc is found in closed form for boxes (g is piecewise
    linear along the chord) and ellipsoids (a quadratic), on the shape grown by
    twice the tolerance; every end point is then checked with the exact support
    function (``g(u) <= -tol``) and bisected like other shapes where it fails.
    """
    dim = table.dim
    G, q, c = indices.size, z.shape[0], z.shape[1]
    if excluded is table.excluded:
        u0, g0 = table.polar_starts(indices)  # cached per build
    else:
        u0 = np.zeros((G, q, dim))
        u0[..., 0] = 1.0
        g0 = np.ones((G, q))
        gi, qi = np.nonzero(valid)
        if gi.size:
            u = -table.normals_rows(indices[gi], excluded[qi])
            u0[gi, qi] = u
            g0[gi, qi] = np.einsum("rn,rn->r", u, excluded[qi]) + table.support_rows(
                indices[gi], -u
            )
    ok0 = g0 <= -_POLAR_TOL  # (G, q)
    # z/|z| itself in the polar cone: the apex is the closest shadow point (exact)
    dirs = np.broadcast_to(zhat[None], (G, q, c, dim)).reshape(G, q * c, dim)
    g = np.einsum("qcn,qn->qc", zhat, excluded).reshape(1, q * c) + table.support_many(
        indices, -dirs
    )
    full = (g.reshape(G, q, c) <= -_POLAR_TOL) & (length > 1e-12)[None]
    u = np.where(full[..., None], zhat[None], u0[:, :, None, :])
    todo = ~full & ok0[:, :, None]
    if todo.any():
        gi, qi, ci = np.nonzero(todo)
        obs, start, goal, x = indices[gi], u0[gi, qi], zhat[qi, ci], excluded[qi]
        u[gi, qi, ci] = _arc_end(table, obs, start, goal, x)
    clearance = np.einsum("gqcn,qcn->gqc", u, z)
    # a shape whose normal is not the exact distance gradient: no certificate
    return np.where(ok0[:, :, None], clearance, -np.inf), u


def _compiled_walks(
    table: ObstacleTable,
    indices: np.ndarray,
    excluded: np.ndarray,
    candidates: np.ndarray,
    valid: np.ndarray,
    with_directions: bool,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`_generic_clearance` of boxes and ellipsoids, compiled
    (:func:`swqp.starworld._shadow_kernels.shadow_walks`)."""
    t = table
    candidates = np.ascontiguousarray(candidates, dtype=float)  # the compiled signature
    if excluded is t.excluded:
        u0, g0 = t.polar_starts(indices)  # cached per build
    else:
        excluded = np.ascontiguousarray(excluded, dtype=float)
        G, q = valid.shape
        u0 = np.zeros((G, q, t.dim))
        u0[..., 0] = 1.0
        g0 = np.ones((G, q))
        slots = np.arange(G)
        _shadow_kernels.polar_starts(
            t.kind, t.centers, t.frame, t.size, excluded, valid, indices, slots, u0, g0
        )
    return _shadow_kernels.shadow_walks(
        t.kind, t.centers, t.frame, t.size, indices, excluded, candidates, u0,
        g0 <= -_POLAR_TOL, with_directions,
    )  # fmt: skip


def _polar_ok(table: ObstacleTable, obs: np.ndarray, u: np.ndarray, x: np.ndarray) -> np.ndarray:
    """(m,) exact polar-cone test g(u) = u.x + h(-u) <= -tol of unit rows u (m, n)."""
    return np.einsum("mn,mn->m", u, x) + table.support_rows(obs, -u) <= -_POLAR_TOL


def _arc_end(
    table: ObstacleTable, obs: np.ndarray, start: np.ndarray, goal: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """(m, n) the last certified point of the arc from ``start`` (polar) toward ``goal``.

    The arc is ``u(s) = unit((1 - s) start + s goal)``, s in [0, 1]; its feasible part
    is an interval [0, s*] (the polar cone is convex). Closed form for boxes and
    ellipsoids grown by ``2 tol`` (so the exact test keeps a margin of ``tol``),
    bisection for the other shapes and wherever the closed form's point fails the
    exact test.
    """
    step = goal - start
    s = _arc_roots(table, obs, start, step, x - table.centers[obs])
    u = _unit(start + np.maximum(s, 0.0)[:, None] * step)[0]
    redo = s < 0.0
    closed = ~redo
    if closed.any():
        redo[closed] = ~_polar_ok(table, obs[closed], u[closed], x[closed])
    if redo.any():
        u[redo] = _bisect_arc(table, obs[redo], start[redo], goal[redo], x[redo])
    return u


def _arc_roots(
    table: ObstacleTable, obs: np.ndarray, start: np.ndarray, step: np.ndarray, rel: np.ndarray
) -> np.ndarray:
    """(m,) closed-form s* of :func:`_arc_end` per row (-1 where there is none).

    ``rel`` (m, n) is x̄ - c. The chord and the offset are taken to the body frame of
    each box or ellipsoid, with one batch per kind.
    """
    uniform = table.uniform_kind
    if uniform in (BOX, ELLIPSOID):  # one kind: no masks
        groups: list[tuple[int, slice | np.ndarray]] = [(uniform, slice(None))]
        s = np.empty(obs.size)
    else:
        kinds = table.kind[obs]
        groups = [(k, kinds == k) for k in (BOX, ELLIPSOID)]
        s = np.full(obs.size, -1.0)
    for kind, sel in groups:
        if isinstance(sel, np.ndarray) and not sel.any():
            continue
        rot = table.frame[obs[sel]]
        w0 = np.einsum("rn,rnk->rk", start[sel], rot)
        dw = np.einsum("rn,rnk->rk", step[sel], rot)
        l0 = np.einsum("rn,rn->r", start[sel], rel[sel])
        dl = np.einsum("rn,rn->r", step[sel], rel[sel])
        solve = _box_arc if kind == BOX else _ellipsoid_arc
        s[sel] = solve(w0, dw, l0, dl, table.size[obs[sel]])
    return s


def _box_arc(
    w0: np.ndarray, dw: np.ndarray, l0: np.ndarray, dl: np.ndarray, h: np.ndarray
) -> np.ndarray:
    """(m,) root s* in [0, 1] of f(s) = l0 + s dl + sum_i h'_i |w0_i + s dw_i| (h' = h + 2 tol).

    f is g of the grown box along the chord (body-frame coordinates w of v(s)); it is
    convex and piecewise linear with kinks where a w_i changes sign, so the first
    sign change is found exactly by evaluating f at the kinks. 1 when f <= 0 on [0, 1];
    -1 when f(0) > 0 (the closed form does not apply).
    """
    hg = h + 2.0 * _POLAR_TOL
    with np.errstate(divide="ignore", invalid="ignore"):
        kink = -w0 / dw
    kink = np.where((kink > 0.0) & (kink < 1.0), kink, 1.0)
    m, n = w0.shape
    pts = np.empty((m, n + 2))
    pts[:, 0] = 0.0
    pts[:, 1 : n + 1] = np.sort(kink, axis=1)
    pts[:, n + 1] = 1.0
    body = np.abs(w0[:, None, :] + pts[..., None] * dw[:, None, :])
    f = l0[:, None] + pts * dl[:, None] + np.einsum("mpk,mk->mp", body, hg)
    pos = f > 0.0
    k = pos.argmax(axis=1)
    rows = np.arange(m)
    prev = np.maximum(k - 1, 0)
    fa, fb = f[rows, prev], f[rows, k]
    pa, pb = pts[rows, prev], pts[rows, k]
    root = pa + (pb - pa) * (-fa / np.where(fb > fa, fb - fa, 1.0))
    root = np.where(pos.any(axis=1), root, 1.0)
    return np.where(f[:, 0] > 0.0, -1.0, np.minimum(np.maximum(root, 0.0), 1.0))  # np.clip


def _ellipsoid_arc(
    w0: np.ndarray, dw: np.ndarray, l0: np.ndarray, dl: np.ndarray, a: np.ndarray
) -> np.ndarray:
    """(m,) root s* in [0, 1] of f(s) = l(s) + |a' o w(s)| for the grown ellipsoid.

    a' = a (1 + 2 tol / a_min) contains E + B(2 tol) (see :meth:`Ellipsoid.inflated`).
    With l(0) < -|a' o w(0)|, the first zero of the convex f is the first root of the
    quadratic ``l(s)^2 - |a' o w(s)|^2`` in (0, 1] (before it |l| > |a' o w| keeps
    l < 0). 1 when there is none; -1 when f(0) >= 0.
    """
    ag = a * (1.0 + 2.0 * _POLAR_TOL / a.min(axis=1))[:, None]
    m0, dm = ag * w0, ag * dw
    alpha = dl * dl - np.einsum("mk,mk->m", dm, dm)
    beta = 2.0 * (l0 * dl - np.einsum("mk,mk->m", m0, dm))
    gamma = l0 * l0 - np.einsum("mk,mk->m", m0, m0)
    disc = beta * beta - 4.0 * alpha * gamma
    root_d = np.sqrt(np.maximum(disc, 0.0))
    qq = -0.5 * (beta + np.where(beta < 0.0, -root_d, root_d))  # stable quadratic roots
    with np.errstate(divide="ignore", invalid="ignore"):
        r1 = qq / alpha
        r2 = gamma / qq
    r1 = np.where((r1 > 0.0) & (r1 <= 1.0), r1, np.inf)
    r2 = np.where((r2 > 0.0) & (r2 <= 1.0), r2, np.inf)
    root = np.where(disc >= 0.0, np.minimum(r1, r2), np.inf)
    root = np.where(np.isfinite(root), root, 1.0)
    feasible0 = (l0 < 0.0) & (gamma > 0.0)
    return np.where(feasible0, root, -1.0)


def _bisect_arc(
    table: ObstacleTable, obs: np.ndarray, start: np.ndarray, goal: np.ndarray, x: np.ndarray
) -> np.ndarray:
    """(m, n) :func:`_arc_end` by bisection on s with the exact test (any shape)."""
    lo = np.zeros(obs.size)
    hi = np.ones(obs.size)
    for _ in range(_ARC_STEPS):
        mid = 0.5 * (lo + hi)
        cand = _unit((1.0 - mid)[:, None] * start + mid[:, None] * goal)[0]
        feas = _polar_ok(table, obs, cand, x)
        lo = np.where(feas, mid, lo)
        hi = np.where(feas, hi, mid)
    return _unit((1.0 - lo)[:, None] * start + lo[:, None] * goal)[0]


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
