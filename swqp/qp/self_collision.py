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

import numpy as np
from numba import njit

from swqp.geometry._kernels import segment_pairs_closest
from swqp.qp.problem import DistanceRows
from swqp.robots.base import RobotModel

#: an end of an axis this close (in its parameter) to the witness is that witness
_SAME_POINT = 1e-3
#: below this witness separation, m, the normal comes from the axes' directions
_TOUCHING_M = 1e-9


def _witnesses(
    segments: tuple[np.ndarray, np.ndarray], a: np.ndarray, b: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(s, t, w_a, w_b): closest parameters and points of the axes of pairs (a, b)."""
    p0, p1 = segments
    e, f = p1[a] - p0[a], p1[b] - p0[b]
    s, t = segment_pairs_closest(p0[a], e, p0[b], f)
    return s, t, p0[a] + s[:, None] * e, p0[b] + t[:, None] * f


def _normals(gap: np.ndarray, e: np.ndarray, f: np.ndarray) -> np.ndarray:
    """(k, 3) unit normals along ``gap``; for touching axes, across both axes."""
    length = np.linalg.norm(gap, axis=1)
    out = gap / np.maximum(length, _TOUCHING_M)[:, None]
    touching = length < _TOUCHING_M
    for k in np.flatnonzero(touching):
        across = np.cross(e[k], f[k])
        if np.linalg.norm(across) < 1e-12:  # parallel or degenerate axes
            helper = np.eye(3)[int(np.argmin(np.abs(e[k])))] if e[k].any() else np.eye(3)[0]
            across = np.cross(e[k] if e[k].any() else np.eye(3)[2], helper)
        out[k] = across / np.linalg.norm(across)
    return out


@njit(cache=True, nogil=True)
def _near_pairs(
    p0: np.ndarray, p1: np.ndarray, radii: np.ndarray, pairs: np.ndarray, reach: float
) -> np.ndarray:
    """(p,) True for the pairs whose capsules' axis-aligned boxes are closer than
    ``reach``: the broad phase (the gap between the boxes is at most the distance)."""
    out = np.zeros(pairs.shape[0], dtype=np.bool_)
    for k in range(pairs.shape[0]):
        i, j = pairs[k, 0], pairs[k, 1]
        gap2 = 0.0
        for d in range(3):
            low_i = min(p0[i, d], p1[i, d]) - radii[i]
            high_i = max(p0[i, d], p1[i, d]) + radii[i]
            low_j = min(p0[j, d], p1[j, d]) - radii[j]
            high_j = max(p0[j, d], p1[j, d]) + radii[j]
            gap = max(low_j - high_i, low_i - high_j, 0.0)
            gap2 += gap * gap
        out[k] = gap2 < reach * reach
    return out


def robot_self_pairs(robot: RobotModel) -> np.ndarray:
    """(p, 2) int: the robot's ``self_collision_pairs``, none for a model without them.

    Called when a controller is made; it also compiles (or loads) the broad phase's
    kernel then, so that no control tick does.
    """
    pairs = getattr(robot, "self_collision_pairs", None)
    out = np.zeros((0, 2), dtype=np.int64) if pairs is None else np.array(pairs, dtype=np.int64)
    out = np.ascontiguousarray(out.reshape(-1, 2))
    _near_pairs(np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1), np.zeros((1, 2), np.int64), 1.0)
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
    reach = clearance_m + reach_m
    p0, p1 = segments
    near = _near_pairs(p0, p1, radii, pairs, reach)
    if not near.any():
        return DistanceRows.empty(nv)
    a, b = pairs[:, 0], pairs[:, 1]
    a, b = a[near], b[near]
    s, t, wa, wb = _witnesses(segments, a, b)
    distance = np.linalg.norm(wa - wb, axis=1) - radii[a] - radii[b]
    near = distance < reach
    if not near.any():
        return DistanceRows.empty(nv)
    a, b, s, t = a[near], b[near], s[near], t[near]
    wa, wb, distance = wa[near], wb[near], distance[near]
    rows = [(a, b, wa, wb, distance)]
    # each end of either axis against the other axis, unless it is the witness
    for end in (0.0, 1.0):
        for end_on_a in (True, False):
            first, second, own = (a, b, s) if end_on_a else (b, a, t)
            point = p0[first] if end == 0.0 else p1[first]
            e = p1[second] - p0[second]
            ee = np.einsum("ij,ij->i", e, e)
            u = np.einsum("ij,ij->i", point - p0[second], e) / np.where(ee > 0, ee, 1.0)
            on_axis = p0[second] + np.clip(np.where(ee > 0, u, 0.0), 0.0, 1.0)[:, None] * e
            d = np.linalg.norm(point - on_axis, axis=1) - radii[first] - radii[second]
            keep = (d < reach) & (np.abs(own - end) > _SAME_POINT)
            if keep.any():
                ends = (point[keep], on_axis[keep]) if end_on_a else (on_axis[keep], point[keep])
                rows.append((a[keep], b[keep], *ends, d[keep]))
    ca, cb, wa, wb, distance = (np.concatenate(col) for col in zip(*rows, strict=True))
    n = _normals(wa - wb, p1[ca] - p0[ca], p1[cb] - p0[cb])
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
        lever = np.cross(n, points - origins)
        return np.einsum("kd,kdj->kj", n, jv) - np.einsum("kd,kdj->kj", lever, jw)
    out = np.empty((capsules.shape[0], robot.nv))
    for row in range(capsules.shape[0]):
        out[row] = n[row] @ robot.point_jacobian(int(capsules[row]), points[row])
    return out
