"""The combination of the modulation, compiled: the velocity target at one point.

:func:`swqp.modulation.modulate` evaluates every set at x (Γ, normal, reference point,
velocity) and hands them to :func:`modulate_sets`, which applies Huber's modulation
per set and combines the results; it runs once per control tick on a handful of
sets, so it is written entry by entry (numba) rather than in small numpy operations.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: the constants of :mod:`swqp.modulation`, repeated: numba freezes module globals
#: at compile time, and importing them from there would be circular
_MIN_NORMAL_DOT_REFERENCE = 0.05
_CONTACT_EPS = 1e-12
_TINY_SPEED = 1e-12
#: an offset from a moving set's line of travel shorter than this has no direction, m
_SIDESTEP_EPS_M = 1e-6


@njit(cache=True, nogil=True)
def _smoothstep(t: float) -> float:
    """C1 step 3t^2 - 2t^3 of t clipped to [0, 1]."""
    t = min(max(t, 0.0), 1.0)
    return t * t * (3.0 - 2.0 * t)


@njit(cache=True, nogil=True)
def _norm(v: np.ndarray) -> float:
    total = 0.0
    for d in range(v.shape[0]):
        total += v[d] * v[d]
    return math.sqrt(total)


@njit(cache=True, nogil=True)
def _rescale_keeping_inward(u: np.ndarray, target: float, normal: np.ndarray) -> np.ndarray:
    """:func:`swqp.modulation._rescale_keeping_inward`, in place on ``u``."""
    dim = u.shape[0]
    speed = _norm(u)
    if speed <= _TINY_SPEED:
        return u
    if speed >= target:
        scale = target / speed
        for d in range(dim):
            u[d] *= scale
        return u
    nu = 0.0
    for d in range(dim):
        nu += normal[d] * u[d]
    inward = np.empty(dim)
    rest = np.empty(dim)
    for d in range(dim):
        inward[d] = min(nu, 0.0) * normal[d]
        rest[d] = u[d] - inward[d]
    rest_speed = _norm(rest)
    if rest_speed <= _TINY_SPEED:
        return u
    in2 = 0.0
    for d in range(dim):
        in2 += inward[d] * inward[d]
    scale = math.sqrt(max(target * target - in2, 0.0)) / rest_speed
    for d in range(dim):
        u[d] = inward[d] + rest[d] * scale
    return u


@njit(cache=True, nogil=True)
def _add_sidestep(
    v_rel: np.ndarray, normal: np.ndarray, v: np.ndarray, rel: np.ndarray, gain: float
) -> None:
    """Add to ``v_rel`` (in place) the sidestep of :func:`swqp.modulation.modulate`:
    ``gain`` times the set's approach speed ``n.v`` (nothing if it is not approaching),
    along the tangent of ``normal`` that points away from the set's line of travel
    through its reference point (``rel`` = x - x_r); straight on that line, along the
    tangent projection of the last axis (the first if the normal is that axis)."""
    dim = v.shape[0]
    approach = 0.0
    speed2 = 0.0
    for d in range(dim):
        approach += normal[d] * v[d]
        speed2 += v[d] * v[d]
    if approach <= 0.0:
        return
    speed = math.sqrt(speed2)
    along = 0.0
    for d in range(dim):
        along += rel[d] * v[d] / speed
    side = np.empty(dim)
    for d in range(dim):
        side[d] = rel[d] - along * v[d] / speed
    length = _tangent_part(side, normal)
    if length <= _SIDESTEP_EPS_M:
        for axis in (dim - 1, 0):
            for d in range(dim):
                side[d] = 1.0 if d == axis else 0.0
            length = _tangent_part(side, normal)
            if length > 0.1:
                break
    for d in range(dim):
        v_rel[d] += gain * approach * side[d] / length


@njit(cache=True, nogil=True)
def _tangent_part(u: np.ndarray, normal: np.ndarray) -> float:
    """Remove from ``u`` (in place) its component along the unit ``normal``; its norm."""
    un = 0.0
    for d in range(u.shape[0]):
        un += u[d] * normal[d]
    for d in range(u.shape[0]):
        u[d] -= un * normal[d]
    return _norm(u)


@njit(cache=True, nogil=True)
def modulate_sets(
    f: np.ndarray,
    rel: np.ndarray,
    normal: np.ndarray,
    own_normal: np.ndarray,
    gamma: np.ndarray,
    velocity: np.ndarray,
    cutoff: float,
    b_direction: np.ndarray,
    b_normal: np.ndarray,
    b_gamma: float,
    b_cutoff: float,
    reactivity: float,
    cutoff_blend: float,
    tail_effect: bool,
    tail_blend: float,
    weight_power: float,
    max_speed: float,
    matrix: bool,
    sidestep: float,
) -> tuple[np.ndarray, np.ndarray, float, float, bool]:
    r"""The modulated velocity at x from every set's Γ, reference point, velocity, normal.

    The maths of :func:`swqp.modulation.modulate` once x is known to lie outside every
    set and inside the boundary (Huber 2019, Sec. III-V): the rows are the sets with
    :math:`\Gamma < \Gamma_c` in order, then the boundary when
    ``b_gamma < b_cutoff``; per row :math:`u = M (f - v + s)` (s the sidestep of an
    approaching moving set, :func:`_add_sidestep`) with
    :math:`M v = \lambda_e v + (\lambda_r - \lambda_e) (n.v / n.r) r`, the weights of
    :func:`~swqp.modulation._raw_weights`, and the directional (tangent-space mean)
    or matrix combination.

    Args:
        f: (n,) the nominal velocity at x, m/s.
        rel: (k, n) x minus the reference points, m; the reference direction is
            :math:`(x - x_r)/\|x - x_r\|`.
        normal: (k, n) outward unit normals, read only where ``own_normal``; the
            other rows (spheres) take the reference direction.
        own_normal: (k,) bool.
        gamma: (k,) Γ, all >= 1.
        velocity: (k, n) m/s.
        cutoff: Γ_c of the sets.
        b_direction, b_normal: (n,) the boundary's centre minus x, m, and its inward
            normal at x.
        b_gamma, b_cutoff: its Γ_b at x (inf without a boundary) and its Γ_c.
        reactivity ... sidestep: the fields of
            :class:`~swqp.modulation.ModulationParams` (``matrix``: combination is
            ``"matrix"``).

    Returns:
        (n,) velocity, (k,) weights of the sets (0 beyond the cut-off), the weight
        left on f, the boundary's weight, and False when a normal the combination
        reads is not finite (the result is then meaningless).
    """
    k, dim = rel.shape
    b_active = b_gamma < b_cutoff
    r_is_n = not b_active  # n.r = 1 need not be computed (spheres only)
    rows = np.empty(k, dtype=np.int64)
    a = 0
    for i in range(k):
        if own_normal[i]:
            r_is_n = False
        if gamma[i] < cutoff:
            rows[a] = i
            a += 1
    m = a + 1 if b_active else a
    weights = np.zeros(k)
    if m == 0:
        return f.copy(), weights, 1.0, 0.0, True
    n = np.empty((m, dim))
    r = np.empty((m, dim))
    g = np.empty(m)
    v = np.zeros((m, dim))
    cut = np.full(m, cutoff)
    finite = True
    for j in range(a):
        i = rows[j]
        dist2 = 0.0
        for d in range(dim):
            r[j, d] = rel[i, d]
            dist2 += r[j, d] * r[j, d]
        dist = math.sqrt(dist2)
        for d in range(dim):
            r[j, d] /= dist
            n[j, d] = normal[i, d] if own_normal[i] else r[j, d]
            finite = finite and math.isfinite(n[j, d])
            v[j, d] = velocity[i, d]
        g[j] = gamma[i]
    if b_active:
        # inverted obstacle: reference direction toward the centre, inward normal
        dist2 = 0.0
        for d in range(dim):
            r[a, d] = b_direction[d]
            dist2 += r[a, d] * r[a, d]
        dist = math.sqrt(dist2)
        for d in range(dim):
            r[a, d] /= dist
            n[a, d] = b_normal[d]
        g[a] = b_gamma
        cut[a] = b_cutoff
    if not finite:
        return f.copy(), weights, 0.0, 0.0, False

    u = np.empty((m, dim))
    v_rel = np.empty((m, dim))
    for j in range(m):
        # eigenvalue offset h = Γ^{-1/ρ} (Huber 2019, Sec. III-B), C1-blended to 0 at Γ_c
        h = 1.0 / g[j] if reactivity == 1.0 else g[j] ** (-1.0 / reactivity)
        start = cut[j] - cutoff_blend * (cut[j] - 1.0)
        if g[j] > start:
            h = h * (1.0 - _smoothstep((g[j] - start) / (cut[j] - start)))
        nv = 0.0
        for d in range(dim):
            v_rel[j, d] = f[d] - v[j, d]
            nv += n[j, d] * v_rel[j, d]
        if sidestep > 0.0 and j < a and nv < 0.0:
            _add_sidestep(v_rel[j], n[j], v[j], rel[rows[j]], sidestep)
        lam_r = 1.0 - h
        h_e = h
        if not tail_effect and nv >= 0.0:
            # Huber 2019, Sec. III-D: no radial contraction when moving away; the
            # tangential stretch fades to 1 over tail_blend
            lam_r = 1.0
            cos_away = nv / max(_norm(v_rel[j]), _TINY_SPEED)
            h_e = h * (1.0 - _smoothstep(cos_away / tail_blend))
        lam_e = 1.0 + h_e
        # n.r is kept >= _MIN_NORMAL_DOT_REFERENCE by tilting r toward n
        coef = (lam_r - lam_e) * nv
        if not r_is_n:
            nr = 0.0
            for d in range(dim):
                nr += n[j, d] * r[j, d]
            if nr < _MIN_NORMAL_DOT_REFERENCE:
                tilt = _MIN_NORMAL_DOT_REFERENCE - nr
                for d in range(dim):
                    r[j, d] += tilt * n[j, d]
                nr = _MIN_NORMAL_DOT_REFERENCE
            coef = coef / nr
        for d in range(dim):
            u[j, d] = lam_e * v_rel[j, d] + coef * r[j, d]

    # weights (Huber 2022, Sec. IV) with the per-row C1 cut-off: _raw_weights
    w = np.empty(m)
    closest = np.inf
    for j in range(m):
        closest = min(closest, g[j] - 1.0)
    if closest <= _CONTACT_EPS:
        contacts = 0
        for j in range(m):
            if g[j] - 1.0 <= _CONTACT_EPS:
                contacts += 1
        for j in range(m):
            w[j] = (1.0 if g[j] - 1.0 <= _CONTACT_EPS else 0.0) / contacts
    else:
        total = 0.0
        for j in range(m):
            raw = max(1.0 / (g[j] - 1.0) - 1.0 / (cut[j] - 1.0), 0.0)
            w[j] = raw * raw if weight_power == 2.0 else raw**weight_power
            total += w[j]
        if total > 1.0:
            for j in range(m):
                w[j] /= total
    w_sum = 0.0
    dominant = 0
    for j in range(m):
        w_sum += w[j]
        if w[j] > w[dominant]:
            dominant = j
    w0 = max(0.0, 1.0 - w_sum)
    for j in range(a):
        weights[rows[j]] = w[j]
    wb = w[a] if b_active else 0.0

    out = np.empty(dim)
    if matrix:
        # seed paper: sum_i w_i M_i (f - v_i), rescaled to the unmodulated speed
        plain = np.empty(dim)
        for d in range(dim):
            wu = 0.0
            wv = 0.0
            for j in range(m):
                wu += w[j] * u[j, d]
                wv += w[j] * v_rel[j, d]
            out[d] = w0 * f[d] + wu
            plain[d] = w0 * f[d] + wv
        out = _rescale_keeping_inward(out, min(_norm(plain), max_speed), n[dominant])
        for d in range(dim):
            wv = 0.0
            for j in range(m):
                wv += w[j] * v[j, d]
            out[d] += wv
        return out, weights, w0, wb, True

    # directional (Huber 2019, Sec. IV): u saturated, then xdot = u + v
    xdot = np.empty((m, dim))
    mags = np.empty(m)
    for j in range(m):
        speed = _norm(u[j])
        scale = max_speed / speed if speed > max_speed else 1.0
        for d in range(dim):
            xdot[j, d] = u[j, d] * scale + v[j, d]
        mags[j] = _norm(xdot[j])
    if w0 == 0.0 and w[dominant] == 1.0:
        # one set holds all the weight (e.g. on its boundary): exp(log(d)) = d
        return xdot[dominant].copy(), weights, w0, wb, True
    f_speed = _norm(f)
    w_mags = 0.0
    for j in range(m):
        w_mags += w[j] * mags[j]
    magnitude = w0 * f_speed + w_mags
    base = np.empty(dim)
    if f_speed > _TINY_SPEED:
        for d in range(dim):
            base[d] = f[d] / f_speed
    else:
        for d in range(dim):
            out[d] = 0.0
            for j in range(m):
                out[d] += w[j] * xdot[j, d]
        mean_norm = _norm(out)
        if mean_norm <= _TINY_SPEED:
            return out, weights, w0, wb, True
        for d in range(dim):
            base[d] = out[d] / mean_norm
    # the weighted mean of the log maps at base of the directions (_mean_log)
    kappa = np.zeros(dim)
    direction = np.empty(dim)
    perp = np.empty(dim)
    for j in range(m):
        for d in range(dim):
            direction[d] = xdot[j, d] / mags[j] if mags[j] > _TINY_SPEED else base[d]
        cos = 0.0
        for d in range(dim):
            cos += direction[d] * base[d]
        for d in range(dim):
            perp[d] = direction[d] - cos * base[d]
        sin = _norm(perp)
        coef = math.atan2(sin, cos) / max(sin, 1e-300)
        if cos < -1.0 + 1e-12 and sin < 1e-9:  # antipodal: a fixed perpendicular
            jj = 0
            for d in range(1, dim):
                if abs(base[d]) < abs(base[jj]):
                    jj = d
            for d in range(dim):
                perp[d] = -base[jj] * base[d]
            perp[jj] += 1.0
            length = _norm(perp)
            for d in range(dim):
                perp[d] /= length
            coef = math.pi
        for d in range(dim):
            kappa[d] += w[j] * coef * perp[d]
    # the exponential map at base (_exp_map)
    theta = _norm(kappa)
    if theta < 1e-15:
        for d in range(dim):
            out[d] = magnitude * base[d]
        return out, weights, w0, wb, True
    c = math.cos(theta)
    s = math.sin(theta) / theta
    for d in range(dim):
        out[d] = magnitude * (c * base[d] + s * kappa[d])
    return out, weights, w0, wb, True


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every kernel of this module."""
    x = np.array([0.5, 0.0, 0.0])
    rel = x[None, :].copy()
    normal = np.array([[1.0, 0.0, 0.0]])
    own_normal = np.ones(1, dtype=np.bool_)
    gamma = np.full(1, 2.0)
    velocity = np.zeros((1, 3))
    f = np.array([-0.1, 0.0, 0.0])
    modulate_sets(
        f, rel, normal, own_normal, gamma, velocity, 5.0,
        -x, f, 1.2, 1.5, 1.0, 0.5, False, 0.2, 2.0, 0.25, False, 1.0,
    )  # fmt: skip
