r"""Link-to-link distances of the arm as velocity dampers: the self-collision rows.

For every pair (a, b) of the robot's ``self_collision_pairs``
(:mod:`swqp.robots.collision_pairs`) closer than ``clearance + influence``, the QP
gets the row

.. math::

    n^T \left(J_a(w_a) - J_b(w_b)\right) \dot q \ge -\frac{\xi}{d_i} (d - d_s)

with :math:`w_a, w_b` the closest points of the two capsule axes, d the distance
between the capsules' surfaces (:math:`|w_a - w_b| - r_a - r_b`), n the unit normal
from :math:`w_b` to :math:`w_a` and d_s the self clearance: the damper of the obstacle
rows (:mod:`swqp.qp.distance`), at their rate :math:`\xi / d_i` (1/s), with the other
link's witness moving too. A pair enters the QP once closer than
:math:`d_s + d_{i,self}`, a shorter reach than the obstacles' (link pairs pass close
by often). The rate, not the reach, sets how hard an approach is braked: at the
obstacles' rate a Kinova Jaco 2 (2 rad/s^2) stops its wrist in time; at three times
that rate it did not. As there, the angular motion of either capsule does not
change d to first order, so the axis points' Jacobians are the right ones; and a row
is also given at each end of either axis that is within reach and is not the witness
itself (nearly parallel links have witnesses that jump from end to end).

The rows are :class:`~swqp.qp.problem.DistanceRows` whose ``capsule`` is a and whose
``obstacle`` is :math:`-1 - b` (negative: another capsule, not a set), so they stack
under the obstacle rows and share their relaxation (``slack_cap``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp._validation import plain
from swqp.geometry._distance import segment_pairs_closest
from swqp.qp._kernels import damper_matrix
from swqp.qp.problem import DistanceRows
from swqp.robots.base import RobotModel

#: an end of an axis this close (in its parameter) to the witness is that witness
_SAME_POINT = 1e-3
#: below this witness separation, m, the normal comes from the axes' directions
_TOUCHING_M = 1e-9


@njit(cache=True, nogil=True, inline="always")
def _closest_on_axis(y: np.ndarray, p: np.ndarray, q: np.ndarray, out: np.ndarray) -> float:
    """The point of the segment p-q nearest y (into ``out``) and its parameter."""
    e0, e1, e2 = q[0] - p[0], q[1] - p[1], q[2] - p[2]
    ee = e0 * e0 + e1 * e1 + e2 * e2
    u = ((y[0] - p[0]) * e0 + (y[1] - p[1]) * e1 + (y[2] - p[2]) * e2) / ee if ee > 0 else 0.0
    u = min(max(u, 0.0), 1.0)
    out[0], out[1], out[2] = p[0] + u * e0, p[1] + u * e1, p[2] + u * e2
    return u


@njit(cache=True, nogil=True)
def _pair_witnesses(
    p0: np.ndarray, p1: np.ndarray, radii: np.ndarray, pairs: np.ndarray, reach: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The rows' geometry: per pair within ``reach`` its witnesses, then each end of
    either axis that is within reach and is not the witness (module docstring).

    A pair is first screened by its capsules' axis-aligned boxes (the gap between the
    boxes is at most the distance). Returns the rows' capsules a and b, witnesses
    w_a and w_b (k, 3), surface distances (k,) and unit normals from w_b to w_a (k, 3).
    """
    m = pairs.shape[0]
    ca = np.empty(5 * m, dtype=np.int64)
    cb = np.empty(5 * m, dtype=np.int64)
    wa = np.empty((5 * m, 3))
    wb = np.empty((5 * m, 3))
    dist = np.empty(5 * m)
    normal = np.empty((5 * m, 3))
    e = np.empty((1, 3))
    f = np.empty((1, 3))
    x = np.empty((1, 3))
    y = np.empty((1, 3))
    foot = np.empty(3)
    k = 0
    for r in range(m):
        i, j = pairs[r, 0], pairs[r, 1]
        gap2 = 0.0
        for d in range(3):
            low_i = min(p0[i, d], p1[i, d]) - radii[i]
            high_i = max(p0[i, d], p1[i, d]) + radii[i]
            low_j = min(p0[j, d], p1[j, d]) - radii[j]
            high_j = max(p0[j, d], p1[j, d]) + radii[j]
            gap = max(low_j - high_i, low_i - high_j, 0.0)
            gap2 += gap * gap
        if gap2 >= reach * reach:
            continue
        for d in range(3):
            x[0, d], e[0, d] = p0[i, d], p1[i, d] - p0[i, d]
            y[0, d], f[0, d] = p0[j, d], p1[j, d] - p0[j, d]
        s, t = segment_pairs_closest(x, e, y, f)
        first = k
        for d in range(3):
            wa[k, d] = p0[i, d] + s[0] * e[0, d]
            wb[k, d] = p0[j, d] + t[0] * f[0, d]
        ca[k], cb[k] = i, j
        k += 1
        # each end of either axis against the other axis, unless it is the witness
        for end in range(2):
            for on_a in range(2):
                own = s[0] if on_a else t[0]
                if abs(own - end) <= _SAME_POINT:
                    continue
                if on_a:
                    point = p0[i] if end == 0 else p1[i]
                    _closest_on_axis(point, p0[j], p1[j], foot)
                    wa[k], wb[k] = point, foot
                else:
                    point = p0[j] if end == 0 else p1[j]
                    _closest_on_axis(point, p0[i], p1[i], foot)
                    wa[k], wb[k] = foot, point
                ca[k], cb[k] = i, j
                k += 1
        # distances and normals; rows beyond reach are dropped
        kept = first
        for row in range(first, k):
            g0, g1, g2 = wa[row, 0] - wb[row, 0], wa[row, 1] - wb[row, 1], wa[row, 2] - wb[row, 2]
            length = math.sqrt(g0 * g0 + g1 * g1 + g2 * g2)
            d = length - radii[i] - radii[j]
            if d >= reach:
                continue
            if length >= _TOUCHING_M:
                n0, n1, n2 = g0 / length, g1 / length, g2 / length
            else:  # touching axes: across both axes (or any normal of a degenerate one)
                n0 = e[0, 1] * f[0, 2] - e[0, 2] * f[0, 1]
                n1 = e[0, 2] * f[0, 0] - e[0, 0] * f[0, 2]
                n2 = e[0, 0] * f[0, 1] - e[0, 1] * f[0, 0]
                norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                if norm < 1e-12:
                    a0, a1, a2 = e[0, 0], e[0, 1], e[0, 2]
                    if a0 == 0.0 and a1 == 0.0 and a2 == 0.0:
                        a2 = 1.0
                    h = 0 if abs(a0) <= min(abs(a1), abs(a2)) else 1 if abs(a1) <= abs(a2) else 2
                    n0 = -a2 if h == 1 else (a1 if h == 2 else 0.0)
                    n1 = a2 if h == 0 else (-a0 if h == 2 else 0.0)
                    n2 = -a1 if h == 0 else (a0 if h == 1 else 0.0)
                    norm = math.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
                n0, n1, n2 = n0 / norm, n1 / norm, n2 / norm
            ca[kept], cb[kept] = ca[row], cb[row]
            wa[kept], wb[kept] = wa[row], wb[row]
            dist[kept] = d
            normal[kept, 0], normal[kept, 1], normal[kept, 2] = n0, n1, n2
            kept += 1
        k = kept
    return ca[:k], cb[:k], wa[:k], wb[:k], dist[:k], normal[:k]


def robot_self_pairs(robot: RobotModel) -> np.ndarray:
    """(p, 2) int: the robot's ``self_collision_pairs``, none for a model without them.

    Called when a controller is made; it also compiles (or loads) the broad phase's
    kernel then, so that no control tick does.
    """
    pairs = getattr(robot, "self_collision_pairs", None)
    out = np.zeros((0, 2), dtype=np.int64) if pairs is None else np.array(pairs, dtype=np.int64)
    out = np.ascontiguousarray(out.reshape(-1, 2))
    _pair_witnesses(np.zeros((2, 3)), np.ones((2, 3)), np.zeros(2), np.array([[0, 1]]), 1.0)
    return out


def self_collision_rows(
    robot: RobotModel,
    segments: tuple[np.ndarray, np.ndarray],
    pairs: np.ndarray,
    clearance_m: float,
    reach_m: float,
    rate_per_s: float,
    dt: float,
) -> DistanceRows:
    """The self-collision rows of this tick (module docstring).

    Args:
        robot: kinematics already evaluated at the current q.
        segments: world capsule end points (c, 3), (c, 3).
        pairs: (p, 2) int64 capsule index pairs (:func:`robot_self_pairs`).
        clearance_m: d_s, m.
        reach_m: a pair enters once closer than d_s + reach_m, m.
        rate_per_s: the damper's rate xi / d_i, 1/s.
        dt: the period the command is held, s (``slack_cap``, as the obstacle rows).
    """
    nv = robot.nv
    if pairs.shape[0] == 0:
        return DistanceRows.empty(nv)
    radii = robot.capsule_radii
    p0, p1 = segments
    ca, cb, wa, wb, distance, n = _pair_witnesses(p0, p1, radii, pairs, clearance_m + reach_m)
    if not ca.size:
        return DistanceRows.empty(nv)
    matrix = _rates(robot, ca, wa, n) - _rates(robot, cb, wb, n)
    excess = distance - clearance_m
    damper = -rate_per_s * excess
    slack_cap = damper + np.maximum(excess, 0.0) / dt
    return DistanceRows(matrix, damper, distance, slack_cap, ca, -1 - cb)


def _rates(
    robot: RobotModel, capsules: np.ndarray, points: np.ndarray, n: np.ndarray
) -> np.ndarray:
    r"""(k, nv) rows :math:`n^T J_p(w)` of world points ``w`` fixed to the capsules' links."""
    batched = getattr(robot, "capsule_jacobians", None)
    if callable(batched):  # as distance_rows: n^T J_v - (n x (w - o))^T J_w
        origins, jv, jw = batched(capsules)
        return damper_matrix(plain(points), plain(n), plain(origins), plain(jv), plain(jw))
    out = np.empty((capsules.shape[0], robot.nv))
    for row in range(capsules.shape[0]):
        out[row] = n[row] @ robot.point_jacobian(int(capsules[row]), points[row])
    return out


def self_distances(
    p0: np.ndarray, p1: np.ndarray, radii: np.ndarray, pairs: np.ndarray, reach_m: float
) -> np.ndarray:
    """Surface distances of the capsule ``pairs`` (and of their axis ends) closer than
    ``reach_m``, m: the rows' distances without the rows."""
    if pairs.shape[0] == 0:
        return np.zeros(0)
    return _pair_witnesses(plain(p0), plain(p1), plain(radii), pairs, reach_m)[4]
