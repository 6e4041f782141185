"""Compiled shadow-clearance certificates of boxes and ellipsoids (numba).

The great-circle walk of :mod:`swqp.starworld.kernel` (module docstring there: the
polar cone ``g(u) = u.x + h(-u) <= -tol``, the walk from ``u0 = -normal`` toward
``z/|z|``, the closed-form end of the feasible arc on the shape grown by ``2 tol``,
its exact check and the bisection fallback) costs, for the few obstacles of a
build, the per-call overhead of many small numpy operations. The kernels here
compute the same quantities row by row, for tables whose rows are boxes and
ellipsoids (:data:`BOX`, :data:`ELLIPSOID`; both kinds may be mixed):

* :func:`polar_starts` -- the walk starts (normals, ``g0``) of
  :meth:`swqp.starworld.scene.ObstacleTable.polar_starts`;
* :func:`capped_clearance` -- the clearances of
  :func:`swqp.starworld.kernel.capped_clearance`, one call;
* :func:`certificates` -- :meth:`swqp.starworld.kernel.CappedClearance.direction`;
* :func:`shadow_walks` -- the walks of :func:`swqp.starworld.shadow_clearance`
  (``_generic_clearance``) for every (member, point, candidate) triple.

The numpy code there stays the reference (:data:`COMPILED` selects the path) and
is what the tests compare against. Row-wise sums may round differently from
numpy's batched products, so a test ``g(u) <= -tol`` can flip only for a u whose
margin is within rounding of the tolerance (either choice is a valid certificate).
As in :mod:`swqp._kernels`, ``cache=True`` keeps the machine code next to this
file and :func:`warm_up` loads or compiles every signature production code uses.
"""

from __future__ import annotations

import numpy as np
from numba import njit

#: False takes the numpy code everywhere (kernel.py and scene.py): the reference path
COMPILED = True
#: constants of :mod:`swqp.starworld.scene` and :mod:`swqp.starworld.kernel`, repeated:
#: numba freezes module globals at compile time (a test keeps them equal)
BOX, ELLIPSOID = 1, 2
_POLAR_TOL = 1e-9
_ARC_STEPS = 14
_SKIP_MARGIN = 1e-9
_NEWTON_STEPS = 60


@njit(cache=True, nogil=True, inline="always")
def _support(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray, i: int,
    d: np.ndarray,
) -> float:  # fmt: skip
    """h_i(d) of box or ellipsoid i: ``d.c + sum_k s_k |(R^T d)_k|`` or ``d.c + |s o R^T d|``."""
    dim = centers.shape[1]
    lin = 0.0
    for n in range(dim):
        lin += d[n] * centers[i, n]
    body = 0.0
    for k in range(dim):
        b = 0.0
        for n in range(dim):
            b += d[n] * frame[i, n, k]
        b *= size[i, k]
        body += abs(b) if kind[i] == BOX else b * b
    return lin + (body if kind[i] == BOX else np.sqrt(body))


@njit(cache=True, nogil=True, inline="always")
def _polar_ok(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray, i: int,
    u: np.ndarray, x: np.ndarray, scratch: np.ndarray,
) -> bool:  # fmt: skip
    """The exact polar-cone test ``g(u) = u.x + h_i(-u) <= -tol`` of a unit u."""
    dim = centers.shape[1]
    ux = 0.0
    for n in range(dim):
        ux += u[n] * x[n]
        scratch[n] = -u[n]
    return ux + _support(kind, centers, frame, size, i, scratch) <= -_POLAR_TOL


@njit(cache=True, nogil=True, inline="always")
def _unit_into(v: np.ndarray, out: np.ndarray) -> float:
    """out = v / |v| (v itself when |v| <= 1e-15); returns |v|."""
    dim = v.shape[0]
    nrm = 0.0
    for n in range(dim):
        nrm += v[n] * v[n]
    nrm = np.sqrt(nrm)
    safe = nrm if nrm > 1e-15 else 1.0
    for n in range(dim):
        out[n] = v[n] / safe
    return nrm


@njit(cache=True, nogil=True, error_model="numpy")
def _box_arc(
    w0: np.ndarray, dw: np.ndarray, l0: float, dl: float, h: np.ndarray, pts: np.ndarray
) -> float:
    """:func:`swqp.starworld.kernel._box_arc` of one row (``pts`` scratch of n + 2)."""
    dim = w0.shape[0]
    pts[0] = 0.0
    for k in range(dim):
        kink = -w0[k] / dw[k]
        pts[k + 1] = kink if 0.0 < kink < 1.0 else 1.0
    pts[dim + 1] = 1.0
    for a in range(2, dim + 1):  # insertion sort of the kinks
        v = pts[a]
        b = a - 1
        while b >= 1 and pts[b] > v:
            pts[b + 1] = pts[b]
            b -= 1
        pts[b + 1] = v
    # f at the points in order: the first positive one brackets the root with the
    # one before (f(0) > 0: no closed form)
    fa = 0.0
    for p in range(dim + 2):
        t = pts[p]
        f = l0 + t * dl
        body = 0.0
        for k in range(dim):
            body += abs(w0[k] + t * dw[k]) * (h[k] + 2.0 * _POLAR_TOL)
        f += body
        if f > 0.0:
            if p == 0:
                return -1.0
            pa = pts[p - 1]
            root = pa + (t - pa) * (-fa / (f - fa if f > fa else 1.0))
            return min(max(root, 0.0), 1.0)
        fa = f
    return 1.0


@njit(cache=True, nogil=True, error_model="numpy")
def _ellipsoid_arc(w0: np.ndarray, dw: np.ndarray, l0: float, dl: float, a: np.ndarray) -> float:
    """:func:`swqp.starworld.kernel._ellipsoid_arc` of one row."""
    dim = w0.shape[0]
    amin = a[0]
    for k in range(1, dim):
        amin = min(amin, a[k])
    grow = 1.0 + 2.0 * _POLAR_TOL / amin
    mm = 0.0
    m0dm = 0.0
    m00 = 0.0
    for k in range(dim):
        ag = a[k] * grow
        m0 = ag * w0[k]
        dm = ag * dw[k]
        mm += dm * dm
        m0dm += m0 * dm
        m00 += m0 * m0
    alpha = dl * dl - mm
    beta = 2.0 * (l0 * dl - m0dm)
    gamma = l0 * l0 - m00
    if not (l0 < 0.0 and gamma > 0.0):
        return -1.0
    disc = beta * beta - 4.0 * alpha * gamma
    if not disc >= 0.0:
        return 1.0
    root_d = np.sqrt(disc)
    qq = -0.5 * (beta + (-root_d if beta < 0.0 else root_d))
    r1 = qq / alpha
    r2 = gamma / qq
    root = np.inf
    if 0.0 < r1 <= 1.0:
        root = r1
    if 0.0 < r2 <= 1.0:
        root = min(root, r2)
    return root if np.isfinite(root) else 1.0


@njit(cache=True, nogil=True)
def _arc_end(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray, i: int,
    start: np.ndarray, goal: np.ndarray, x: np.ndarray, out: np.ndarray, work: np.ndarray,
) -> None:  # fmt: skip
    """:func:`swqp.starworld.kernel._arc_end` of one row into ``out`` (``work`` (6, n + 2))."""
    dim = centers.shape[1]
    step, w0, dw, v, neg, pts = work[0], work[1], work[2], work[3], work[4], work[5]
    l0 = 0.0
    dl = 0.0
    for n in range(dim):
        step[n] = goal[n] - start[n]
        rel = x[n] - centers[i, n]
        l0 += start[n] * rel
        dl += step[n] * rel
    for k in range(dim):
        a = 0.0
        b = 0.0
        for n in range(dim):
            a += start[n] * frame[i, n, k]
            b += step[n] * frame[i, n, k]
        w0[k] = a
        dw[k] = b
    if kind[i] == BOX:
        s = _box_arc(w0[:dim], dw[:dim], l0, dl, size[i], pts)
    else:
        s = _ellipsoid_arc(w0[:dim], dw[:dim], l0, dl, size[i])
    if s >= 0.0:
        for n in range(dim):
            v[n] = start[n] + s * step[n]
        _unit_into(v[:dim], out)
        if _polar_ok(kind, centers, frame, size, i, out, x, neg):
            return
    # bisection on s with the exact test (_bisect_arc)
    lo = 0.0
    hi = 1.0
    for _ in range(_ARC_STEPS):
        mid = 0.5 * (lo + hi)
        for n in range(dim):
            v[n] = (1.0 - mid) * start[n] + mid * goal[n]
        _unit_into(v[:dim], out)
        if _polar_ok(kind, centers, frame, size, i, out, x, neg):
            lo = mid
        else:
            hi = mid
    for n in range(dim):
        v[n] = (1.0 - lo) * start[n] + lo * goal[n]
    _unit_into(v[:dim], out)


@njit(cache=True, nogil=True, error_model="numpy")
def _ellipsoid_normal(z: np.ndarray, a: np.ndarray, out: np.ndarray, w: np.ndarray) -> None:
    """Body-frame outward normal at z outside the ellipsoid a into ``out``
    (:func:`swqp.starworld.scene._ellipsoid_normal_outside` of one row)."""
    dim = z.shape[0]
    a2min = a[0] * a[0]
    for k in range(1, dim):
        a2min = min(a2min, a[k] * a[k])
    dmax = 0.0
    wsum = 0.0
    lo = -np.inf
    for k in range(dim):
        delta = a[k] * a[k] - a2min
        dmax = max(dmax, delta)
        w[k] = (a[k] * z[k]) ** 2
        wsum += w[k]
        lo = max(lo, np.sqrt(w[k]) - delta)
    hi = np.sqrt(wsum)
    lo = max(lo, hi - dmax)
    u = min(max(lo, 0.0), hi)
    for _ in range(_NEWTON_STEPS):
        s = 0.0
        t = 0.0
        for k in range(dim):
            den = u + (a[k] * a[k] - a2min)
            if not den > 0.0:  # only where w = 0
                den = 1.0
            r = w[k] / den**2
            s += r
            t += r / den
        root = 1.0 / np.sqrt(s)  # s**-0.5 (pow is 3x slower; rounding-level apart)
        g = root - 1.0
        dg = root / s * t  # s**-1.5 * t
        new = min(u - min(g, 0.0) / dg, hi)
        done = g >= 0.0 or new - u <= 1e-15 * max(u, a2min)
        u = new
        if done:
            break
    nrm = 0.0
    for k in range(dim):
        out[k] = z[k] / (u + (a[k] * a[k] - a2min))
        nrm += out[k] * out[k]
    nrm = np.sqrt(nrm)
    for k in range(dim):
        if nrm > 1e-15:
            out[k] = out[k] / nrm
        else:
            out[k] = 1.0 if k == 0 else 0.0


@njit(cache=True, nogil=True)
def polar_starts(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray,
    excluded: np.ndarray, outside: np.ndarray, todo: np.ndarray, slots: np.ndarray,
    u0: np.ndarray, g0: np.ndarray,
) -> None:  # fmt: skip
    """The walk starts of obstacles ``todo`` (boxes and ellipsoids), written in place.

    For obstacle ``i = todo[r]``, its row ``s = slots[r]`` of ``outside``, ``u0`` and
    ``g0``, and every excluded point q with ``outside[s, q]``:
    ``u0[s, q] = -normal_i(x_q)`` (:meth:`~swqp.starworld.scene.ObstacleTable.normals_rows`:
    box closed form, ellipsoid bracketed Newton) and ``g0[s, q] = u0.x + h_i(-u0)``.
    Other rows are left as they are.
    """
    dim = centers.shape[1]
    z = np.empty(dim)
    local = np.empty(dim)
    normal = np.empty(dim)
    w = np.empty(dim)
    for r in range(todo.shape[0]):
        i = todo[r]
        slot = slots[r]
        for q in range(excluded.shape[0]):
            if not outside[slot, q]:
                continue
            for k in range(dim):
                zk = 0.0
                for n in range(dim):
                    zk += (excluded[q, n] - centers[i, n]) * frame[i, n, k]
                z[k] = zk
            if kind[i] == BOX:  # (_box_normal_outside)
                nrm = 0.0
                for k in range(dim):
                    local[k] = max(abs(z[k]) - size[i, k], 0.0)
                    nrm += local[k] * local[k]
                nrm = np.sqrt(nrm)
                safe = nrm if nrm > 0.0 else 1.0
                for k in range(dim):
                    local[k] = (-1.0 if z[k] < 0.0 else 1.0) * local[k] / safe
            else:
                _ellipsoid_normal(z, size[i], local, w)
            ux = 0.0
            for n in range(dim):
                v = 0.0
                for k in range(dim):
                    v += frame[i, n, k] * local[k]
                normal[n] = v
                u0[slot, q, n] = -v
                ux += -v * excluded[q, n]
            g0[slot, q] = ux + _support(kind, centers, frame, size, i, normal)


@njit(cache=True, nogil=True)
def capped_clearance(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray,
    members: np.ndarray, excluded: np.ndarray, candidates: np.ndarray, cap: float,
    u0: np.ndarray, ok0: np.ndarray, valid: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """(c,) clearances of :func:`swqp.starworld.kernel.capped_clearance` (boxes, ellipsoids).

    Per (member p, excluded point q, candidate c): ``+inf`` where q is not outside p,
    ``-inf`` where the start ``u0[p, q]`` is not certified (``ok0``), the bound
    ``u0.z`` where it is at least ``2 cap + _SKIP_MARGIN``, else the walk's
    clearance ``u.z``; the minimum over (p, q).
    """
    P, q_count, dim = u0.shape
    c_count = candidates.shape[0]
    best = np.full(c_count, np.inf)
    z = np.empty(dim)
    zhat = np.empty(dim)
    u = np.empty(dim)
    neg = np.empty(dim)
    work = np.empty((6, dim + 2))
    limit = 2.0 * cap + _SKIP_MARGIN
    for p in range(P):
        i = members[p]
        for q in range(q_count):
            if not valid[p, q]:
                continue
            if not ok0[p, q]:  # no certified start: no certificate
                best[:] = -np.inf
                continue
            x = excluded[q]
            start = u0[p, q]
            for c in range(c_count):
                lower = 0.0
                for n in range(dim):
                    z[n] = candidates[c, n] - x[n]
                    lower += start[n] * z[n]
                value = lower
                if lower < limit:
                    length = _unit_into(z, zhat)
                    if length > 1e-12 and _polar_ok(kind, centers, frame, size, i, zhat, x, neg):
                        u[:] = zhat
                    else:
                        _arc_end(kind, centers, frame, size, i, start, zhat, x, u, work)
                    value = 0.0
                    for n in range(dim):
                        value += u[n] * z[n]
                best[c] = min(best[c], value)
    return best


@njit(cache=True, nogil=True)
def certificates(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray,
    members: np.ndarray, excluded: np.ndarray, candidates: np.ndarray, w: int,
    u0: np.ndarray, ok0: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """(P, q, n) certificates of candidate ``w``
    (:meth:`swqp.starworld.kernel.CappedClearance.direction`): ``z/|z|`` where it is in
    the polar cone, else the walk's end from ``u0`` (``u0`` itself where ``ok0`` is False).
    """
    P, q_count, dim = u0.shape
    out = np.empty((P, q_count, dim))
    z = np.empty(dim)
    zhat = np.empty(dim)
    neg = np.empty(dim)
    work = np.empty((6, dim + 2))
    for q in range(q_count):
        x = excluded[q]
        for n in range(dim):
            z[n] = candidates[w, n] - x[n]
        length = _unit_into(z, zhat)
        for p in range(P):
            i = members[p]
            u = out[p, q]
            if length > 1e-12 and _polar_ok(kind, centers, frame, size, i, zhat, x, neg):
                u[:] = zhat
            elif ok0[p, q]:
                _arc_end(kind, centers, frame, size, i, u0[p, q], zhat, x, u, work)
            else:
                u[:] = u0[p, q]
    return out


@njit(cache=True, nogil=True)
def shadow_walks(
    kind: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray,
    indices: np.ndarray, excluded: np.ndarray, candidates: np.ndarray, u0: np.ndarray,
    ok0: np.ndarray, with_directions: bool,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """The walks of :func:`swqp.starworld.kernel._generic_clearance` for every triple.

    Returns (G, q, c) clearances ``u.z`` (``-inf`` where ``ok0`` is False) and the
    (G, q, c, n) certificates u (an empty (0, 0, 0, n) array without directions).
    """
    G, q_count, dim = u0.shape
    c_count = candidates.shape[0]
    clearance = np.empty((G, q_count, c_count))
    keep = G if with_directions else 0
    direction = np.empty((keep, q_count if keep else 0, c_count if keep else 0, dim))
    z = np.empty(dim)
    zhat = np.empty(dim)
    u = np.empty(dim)
    neg = np.empty(dim)
    work = np.empty((6, dim + 2))
    for q in range(q_count):
        x = excluded[q]
        for c in range(c_count):
            for n in range(dim):
                z[n] = candidates[c, n] - x[n]
            length = _unit_into(z, zhat)
            for g in range(G):
                i = indices[g]
                if length > 1e-12 and _polar_ok(kind, centers, frame, size, i, zhat, x, neg):
                    u[:] = zhat
                elif ok0[g, q]:
                    _arc_end(kind, centers, frame, size, i, u0[g, q], zhat, x, u, work)
                else:
                    u[:] = u0[g, q]
                value = 0.0
                for n in range(dim):
                    value += u[n] * z[n]
                clearance[g, q, c] = value if ok0[g, q] else -np.inf
                if with_directions:
                    direction[g, q, c] = u
    return clearance, direction


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every signature of this module."""
    for dim in (2, 3):
        kind = np.array([BOX, ELLIPSOID], dtype=np.int64)
        centers = np.zeros((2, dim))
        centers[1, 0] = 3.0
        frame = np.array([np.eye(dim), np.eye(dim)])
        size = np.full((2, dim), 0.5)
        excluded = np.zeros((2, dim))
        excluded[:, 1] = [1.0, -1.0]
        outside = np.ones((2, 2), dtype=np.bool_)
        members = np.arange(2, dtype=np.int64)
        u0 = np.zeros((2, 2, dim))
        g0 = np.ones((2, 2))
        polar_starts(kind, centers, frame, size, excluded, outside, members, members, u0, g0)
        ok0 = g0 <= -_POLAR_TOL
        cand = np.full((1, dim), 1.5)
        capped_clearance(kind, centers, frame, size, members, excluded, cand, 0.1, u0, ok0, outside)
        certificates(kind, centers, frame, size, members, excluded, cand, 0, u0, ok0)
        shadow_walks(kind, centers, frame, size, members, excluded, cand, u0, ok0, True)
