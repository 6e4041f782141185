"""Compiled inner loops of the QP's assembly: the joint box, the damper rows' Jacobian
products, the least-squares blocks of the tasks. Each runs once per tick on arrays of
7 to 40 numbers, where numpy's per-call overhead is most of the cost; the maths is that
of the modules that call them (:mod:`swqp.qp.limits`, :mod:`swqp.qp.distance`,
:mod:`swqp.qp.tasks`).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def joint_box(
    q: np.ndarray,
    qdot_prev: np.ndarray,
    dt: float,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    margin_rad: float,
    jerk_max: np.ndarray,
    accel_prev: np.ndarray,
    with_jerk: bool,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, pinned, band depth) of :func:`swqp.qp.limits.joint_box`."""
    n = q.shape[0]
    lower = np.empty(n)
    upper = np.empty(n)
    pinned = np.zeros(n, dtype=np.bool_)
    depth = np.zeros(n)
    for j in range(n):
        a_low, a_high, tau = -a_max[j], a_max[j], dt
        if with_jerk:
            a_low = max(a_low, min(accel_prev[j] - jerk_max[j] * dt, a_max[j]))
            a_high = min(a_high, max(accel_prev[j] + jerk_max[j] * dt, -a_max[j]))
            tau = dt + 2.0 * a_max[j] / jerk_max[j]
        rate_low = qdot_prev[j] + a_low * dt
        rate_high = qdot_prev[j] + a_high * dt
        room_up = (q_max[j] - margin_rad) - q[j]
        room_down = q[j] - (q_min[j] + margin_rad)
        up = min(
            a_max[j] * (math.sqrt(tau * tau + 2.0 * max(room_up, 0.0) / a_max[j]) - tau), v_max[j]
        )
        down = min(
            a_max[j] * (math.sqrt(tau * tau + 2.0 * max(room_down, 0.0) / a_max[j]) - tau), v_max[j]
        )
        lo = max(rate_low, -down)
        hi = min(rate_high, up)
        if lo > hi:  # the rate limit stands: brake toward the allowed interval
            pinned[j] = True
            lo = hi = rate_high if rate_high < -down else rate_low
        lower[j] = lo
        upper[j] = hi
        depth[j] = max(-room_down, 0.0) - max(-room_up, 0.0)
    return lower, upper, pinned, depth


@njit(cache=True, nogil=True)
def damper_matrix(
    witness: np.ndarray, normal: np.ndarray, origins: np.ndarray, jv: np.ndarray, jw: np.ndarray
) -> np.ndarray:
    """(k, nv) rows n^T J_p(w) = n^T J_v - (n x (w - o))^T J_w.

    Used by :func:`swqp.qp.distance.distance_rows`.
    """
    k, nv = jv.shape[0], jv.shape[2]
    out = np.empty((k, nv))
    for r in range(k):
        n0, n1, n2 = normal[r, 0], normal[r, 1], normal[r, 2]
        a0 = witness[r, 0] - origins[r, 0]
        a1 = witness[r, 1] - origins[r, 1]
        a2 = witness[r, 2] - origins[r, 2]
        l0 = n1 * a2 - n2 * a1
        l1 = n2 * a0 - n0 * a2
        l2 = n0 * a1 - n1 * a0
        for j in range(nv):
            out[r, j] = (
                n0 * jv[r, 0, j] + n1 * jv[r, 1, j] + n2 * jv[r, 2, j]
                - (l0 * jw[r, 0, j] + l1 * jw[r, 1, j] + l2 * jw[r, 2, j])
            )  # fmt: skip
    return out


@njit(cache=True, nogil=True)
def add_least_squares(
    H: np.ndarray, c: np.ndarray, weight: float, A: np.ndarray, b: np.ndarray
) -> None:
    """H += 2 w A^T A, c -= 2 w A^T b: the objective of ``w |A x - b|^2``, in place."""
    m, n = A.shape
    for i in range(n):
        acc = 0.0
        for r in range(m):
            acc += A[r, i] * b[r]
        c[i] -= 2.0 * weight * acc
        for j in range(i, n):
            acc = 0.0
            for r in range(m):
                acc += A[r, i] * A[r, j]
            H[i, j] += 2.0 * weight * acc
            if j != i:
                H[j, i] += 2.0 * weight * acc


@njit(cache=True, nogil=True)
def null_space_projector(jv: np.ndarray, damping: float) -> np.ndarray:
    """N = I - J^T (J J^T + damping I)^-1 J for a (3, nv) J, with the 3 x 3 inverse written out."""
    nv = jv.shape[1]
    g = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            acc = 0.0
            for j in range(nv):
                acc += jv[a, j] * jv[b, j]
            g[a, b] = acc + (damping if a == b else 0.0)
    det = (
        g[0, 0] * (g[1, 1] * g[2, 2] - g[1, 2] * g[2, 1])
        - g[0, 1] * (g[1, 0] * g[2, 2] - g[1, 2] * g[2, 0])
        + g[0, 2] * (g[1, 0] * g[2, 1] - g[1, 1] * g[2, 0])
    )
    inv = np.empty((3, 3))
    inv[0, 0] = (g[1, 1] * g[2, 2] - g[1, 2] * g[2, 1]) / det
    inv[0, 1] = (g[0, 2] * g[2, 1] - g[0, 1] * g[2, 2]) / det
    inv[0, 2] = (g[0, 1] * g[1, 2] - g[0, 2] * g[1, 1]) / det
    inv[1, 0] = (g[1, 2] * g[2, 0] - g[1, 0] * g[2, 2]) / det
    inv[1, 1] = (g[0, 0] * g[2, 2] - g[0, 2] * g[2, 0]) / det
    inv[1, 2] = (g[0, 2] * g[1, 0] - g[0, 0] * g[1, 2]) / det
    inv[2, 0] = (g[1, 0] * g[2, 1] - g[1, 1] * g[2, 0]) / det
    inv[2, 1] = (g[0, 1] * g[2, 0] - g[0, 0] * g[2, 1]) / det
    inv[2, 2] = (g[0, 0] * g[1, 1] - g[0, 1] * g[1, 0]) / det
    solved = inv @ jv  # (3, nv)
    out = np.empty((nv, nv))
    for i in range(nv):
        for j in range(nv):
            acc = 0.0
            for a in range(3):
                acc += jv[a, i] * solved[a, j]
            out[i, j] = (1.0 if i == j else 0.0) - acc
    return out
