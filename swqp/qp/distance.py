"""Link-to-obstacle distances as velocity dampers (DESIGN 3.4).

For every (capsule, obstacle) pair closer than the influence distance the QP
gets the row

.. math::

    n^T (J_p(w)\\,\\dot q - v_{obs}) \\ge -\\xi \\frac{d - d_s}{d_i}

with d the distance from the capsule's surface to the set, w the witness
point on the capsule's axis, n the unit normal pointing from the set to w,
d_s the safety distance and d_i the influence distance beyond it. Both sides
are velocities (m/s), unlike mink's ``CollisionAvoidanceLimit`` whose bound is
1/dt too loose (DESIGN 3.4). The angular part of the capsule's motion does not
change the distance to first order, because the surface point lies on n
through w, so the axis point's Jacobian is the right one.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swqp.qp.problem import DistanceRows
from swqp.robots.base import RobotModel


def pair_distances(
    segments: tuple[np.ndarray, np.ndarray],
    radii: np.ndarray,
    movable: np.ndarray,
    obstacles: Sequence,
    reach_m: float,
) -> list[tuple[int, int, float, float, np.ndarray]]:
    """(capsule, obstacle, distance, t, normal) of every pair within ``reach_m``.

    A cheap bounding-ball test culls far pairs before the exact query.

    Args:
        segments: world end points (c, 3), (c, 3) of the capsule axes.
        radii: (c,) capsule radii, m.
        movable: (c,) False for capsules the joints cannot move.
        obstacles: sets with ``segment_distance``-like ``_segment_distance`` and
            ``bounding_ball()`` or ``center``/``bounding_radius``.
        reach_m: keep pairs whose surface distance is below this, m.
    """
    p0, p1 = segments
    idx = np.flatnonzero(movable)
    a = p0[idx]
    b = p1[idx]
    r = radii[idx]
    seg = b - a
    length2 = np.einsum("ij,ij->i", seg, seg)
    safe = np.where(length2 > 0.0, length2, 1.0)
    pairs: list[tuple[int, int, float, float, np.ndarray]] = []
    for j, obstacle in enumerate(obstacles):
        center, bound = _bounding_ball(obstacle)
        # distance from each axis to the ball centre: a lower bound of the true one
        t = np.clip(np.einsum("ij,ij->i", center - a, seg) / safe, 0.0, 1.0)
        t = np.where(length2 > 0.0, t, 0.0)
        lower = np.linalg.norm(a + t[:, None] * seg - center, axis=1) - bound - r
        near = np.flatnonzero(lower < reach_m)
        if near.size == 0:
            continue
        result = obstacle.segment_distance(a[near], b[near])
        dist = result.distance - r[near]
        for k, i in enumerate(near):
            if dist[k] < reach_m:
                pairs.append((int(idx[i]), j, float(dist[k]), float(result.t[k]), result.normal[k]))
    return pairs


def _bounding_ball(obstacle: object) -> tuple[np.ndarray, float]:
    ball = getattr(obstacle, "bounding_ball", None)
    if callable(ball):
        return ball()
    return obstacle.center, float(obstacle.bounding_radius)  # type: ignore[attr-defined]


def distance_rows(
    robot: RobotModel,
    segments: tuple[np.ndarray, np.ndarray],
    pairs: list[tuple[int, int, float, float, np.ndarray]],
    obstacles: Sequence,
    safety_m: float,
    influence_m: float,
    gain_mps: float,
) -> DistanceRows:
    """Velocity-damper rows of the given pairs (see module docstring).

    Args:
        robot: kinematics already evaluated at the current q.
        segments: world capsule end points, as passed to :func:`pair_distances`.
        pairs: output of :func:`pair_distances`.
        safety_m: d_s, m (may be negative: inside the inflation layer).
        influence_m: d_i, the damper acts from d_s + d_i down to d_s, m.
        gain_mps: xi, m/s.
    """
    p0, p1 = segments
    k = len(pairs)
    matrix = np.empty((k, robot.nv))
    rhs = np.empty(k)
    dist = np.empty(k)
    cap = np.empty(k, dtype=int)
    obs = np.empty(k, dtype=int)
    for row, (c, j, d, t, n) in enumerate(pairs):
        witness = p0[c] + t * (p1[c] - p0[c])
        matrix[row] = n @ robot.point_jacobian(c, witness)
        rhs[row] = -gain_mps * (d - safety_m) / influence_m + float(n @ obstacles[j].velocity)
        dist[row] = d
        cap[row] = c
        obs[row] = j
    return DistanceRows(matrix, rhs, dist, cap, obs)
