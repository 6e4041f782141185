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

A capsule nearly parallel to a face or an edge has a witness that jumps from one
end to the other as the capsule turns: a row at one end lets the other end come
nearer, and a command that meets every row can leave the real distance where it
is, tick after tick (seen: a forearm 1.8 cm under a table edge, its planned rate
+7 mm/s, its real rate 0). :func:`link_pairs` therefore also gives a row at each
end of the capsule's axis that is within reach and is not the witness itself.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swqp._kernels import capsule_sphere_pairs, capsules_near_ball
from swqp.geometry.sphere import Sphere
from swqp.qp.problem import DistanceRows
from swqp.robots.base import RobotModel
from swqp.starworld.hull import HullPack, Proxy, hull_segment_pairs

#: an end of a capsule's axis this close (in t) to a witness is that witness
_SAME_POINT = 1e-3
#: hull proxies in one compiled pass (False: each by its own segment_distance, the
#: reference that the tests compare against)
_BATCHED_HULLS = True


@dataclass(frozen=True)
class Pairs:
    """(capsule, set) pairs within reach, as parallel arrays of length k.

    Attributes:
        capsule, obstacle: (k,) indices.
        distance: (k,) capsule-surface-to-set distance, m.
        t: (k,) witness parameter on the capsule axis, in [0, 1].
        normal: (k, 3) unit normal from the set toward the witness point.
    """

    capsule: np.ndarray
    obstacle: np.ndarray
    distance: np.ndarray
    t: np.ndarray
    normal: np.ndarray

    def __len__(self) -> int:
        return int(self.capsule.shape[0])


def pair_distances(
    segments: tuple[np.ndarray, np.ndarray],
    radii: np.ndarray,
    movable: np.ndarray,
    obstacles: Sequence,
    reach_m: float,
    pack: HullPack | None = None,
    offsets: np.ndarray | None = None,
) -> Pairs:
    """Every (capsule, set) pair whose surface distance is below ``reach_m``.

    Spheres are handled together in closed form (one compiled pass over all
    capsules and spheres, :func:`swqp._kernels.capsule_sphere_pairs`), and so are
    the star world's hull proxies (one compiled pass over all capsules and hulls,
    :func:`swqp.starworld.hull.hull_segment_pairs`, the same values as the hull by
    hull path with ``_BATCHED_HULLS = False``); other sets are culled by their
    bounding ball, then queried with their own ``segment_distance``. A hull proxy
    gives a pair per piece within reach (a union of pieces is at least d away
    exactly when every piece is; with a row for the nearest piece only, two
    near-tied pieces took turns and let a link creep in). Pairs come spheres
    first, then the other sets in the order of ``obstacles``.

    Args:
        segments: world end points (c, 3), (c, 3) of the capsule axes.
        radii: (c,) capsule radii, m.
        movable: (c,) False for capsules the joints cannot move.
        obstacles: sets with ``segment_distance`` and a bounding ball
            (``bounding_ball()`` or ``center`` + ``bounding_radius``).
        reach_m: keep pairs closer than this, m.
        pack: a :class:`~swqp.starworld.hull.HullPack` kept between calls (the hull
            proxies' flat arrays are then made once per set of hulls), or None.
        offsets: (len(obstacles),) lengths, m, subtracted from the distances of the
            sets that are neither spheres nor hull proxies (a pair is kept when its
            distance minus the offset is below ``reach_m``), or None for zeros: the
            distance to a set grown by a ball of that radius (its Minkowski sum,
            exactly), from the set itself.
    """
    p0, p1 = segments
    idx = movable.nonzero()[0]  # methods, not np.* wrappers: ~1-4 us less per call here
    a = p0[idx]
    seg = p1[idx] - a
    r = radii[idx]
    spheres = [j for j, o in enumerate(obstacles) if type(o) is Sphere]
    parts: list[tuple[np.ndarray, ...]] = []
    if spheres:
        centers = np.array([obstacles[j].center for j in spheres])  # (s, 3)
        sradii = np.array([obstacles[j].radius for j in spheres])
        ci, si, close, t, n = capsule_sphere_pairs(a, seg, r, centers, sradii, reach_m)
        if ci.size:
            parts.append((idx[ci], np.array(spheres)[si], close, t, n))
    others = len(obstacles) - len(spheres)
    hulls = (
        [j for j, o in enumerate(obstacles) if type(o) is Proxy and o.pieces is not None]
        if _BATCHED_HULLS
        else []
    )
    rows_of: dict[int, slice] = {}
    if hulls:  # every hull proxy in one compiled pass, pairs hull by hull
        hc, hh, hd, ht, hn = hull_segment_pairs(
            tuple(obstacles[j] for j in hulls), a, seg, r, reach_m, pack
        )
        if len(hulls) == others:  # nothing else to place between them
            if hc.size:
                parts.append((idx[hc], np.array(hulls)[hh], hd, ht, hn))
            others = 0
        else:  # each hull's rows, placed in obstacle order below
            ends = np.searchsorted(hh, np.arange(len(hulls) + 1))
            rows_of = {j: slice(ends[h], ends[h + 1]) for h, j in enumerate(hulls)}
    if others:
        for j, obstacle in enumerate(obstacles):
            if type(obstacle) is Sphere:
                continue
            rows = rows_of.get(j)
            if rows is not None:
                if rows.start < rows.stop:
                    parts.append(
                        (
                            idx[hc[rows]],
                            np.full(rows.stop - rows.start, j),
                            hd[rows],
                            ht[rows],
                            hn[rows],
                        )
                    )
                continue
            offset = 0.0 if offsets is None else float(offsets[j])
            reach = reach_m + offset
            center, bound = _bounding_ball(obstacle)
            near = capsules_near_ball(a, seg, r, np.asarray(center, dtype=float), bound, reach)
            if near.size == 0:
                continue
            if type(obstacle) is Proxy and obstacle.pieces is not None:
                # every piece within reach is a pair (hull_segment_pairs' order)
                value, t, normal = obstacle.piece_segment_distances(a[near], a[near] + seg[near])
                gap = value - r[near][:, None] - offset
                keep = gap < reach_m
                if keep.any():
                    rows, _ = keep.nonzero()
                    parts.append(
                        (idx[near[rows]], np.full(rows.size, j), gap[keep], t[keep], normal[keep])
                    )
                continue
            result = obstacle.segment_distance(a[near], a[near] + seg[near])
            dist = result.distance - r[near] - offset
            keep = dist < reach_m
            if keep.any():
                parts.append(
                    (
                        idx[near[keep]],
                        np.full(int(keep.sum()), j),
                        dist[keep],
                        result.t[keep],
                        result.normal[keep],
                    )
                )
    if not parts:
        return Pairs(np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0), np.zeros((0, 3)))
    if len(parts) == 1:  # e.g. spheres only: nothing to concatenate
        return Pairs(*parts[0])
    return Pairs(*(np.concatenate(cols) for cols in zip(*parts, strict=True)))


def link_pairs(
    segments: tuple[np.ndarray, np.ndarray],
    radii: np.ndarray,
    movable: np.ndarray,
    obstacles: Sequence,
    reach_m: float,
    pack: HullPack | None = None,
    offsets: np.ndarray | None = None,
) -> Pairs:
    """The pairs of :func:`pair_distances`, and those of both ends of each capsule's axis.

    An end's pair (t = 0 or 1 on its capsule) is kept when the capsule has a pair with
    the same set whose witness is elsewhere on the axis (module docstring).
    """
    main = pair_distances(segments, radii, movable, obstacles, reach_m, pack, offsets)
    if len(main) == 0:
        return main
    p0, p1 = segments
    parts = [main]
    witnesses: dict[tuple[int, int], list[float]] = {}
    for c, j, t in zip(main.capsule.tolist(), main.obstacle.tolist(), main.t.tolist(), strict=True):
        witnesses.setdefault((c, j), []).append(t)
    for end, point in ((0.0, p0), (1.0, p1)):
        pairs = pair_distances((point, point), radii, movable, obstacles, reach_m, pack, offsets)
        ends = zip(pairs.capsule.tolist(), pairs.obstacle.tolist(), strict=True)
        keep = [
            k
            for k, key in enumerate(ends)
            if key in witnesses and all(abs(t - end) > _SAME_POINT for t in witnesses[key])
        ]
        if keep:
            rows = np.array(keep)
            parts.append(
                Pairs(
                    pairs.capsule[rows],
                    pairs.obstacle[rows],
                    pairs.distance[rows],
                    np.full(rows.size, end),
                    pairs.normal[rows],
                )
            )
    if len(parts) == 1:
        return main
    fields = ((p.capsule, p.obstacle, p.distance, p.t, p.normal) for p in parts)
    return Pairs(*(np.concatenate(cols) for cols in zip(*fields, strict=True)))


def _mixed_velocity_sets(obstacles: Sequence, used: np.ndarray) -> list[int]:
    """Indices among ``used`` of sets whose parts move differently (``velocity_at``)."""
    out = []
    for j in set(used.tolist()):
        if getattr(obstacles[j], "mixed_velocities", False):
            out.append(j)
    return out


def _bounding_ball(obstacle: object) -> tuple[np.ndarray, float]:
    ball = getattr(obstacle, "bounding_ball", None)
    if callable(ball):
        return ball()
    return obstacle.center, float(obstacle.bounding_radius)  # type: ignore[attr-defined]


def distance_rows(
    robot: RobotModel,
    segments: tuple[np.ndarray, np.ndarray],
    pairs: Pairs,
    obstacles: Sequence,
    safety_m: float,
    influence_m: float,
    gain_mps: float,
    dt: float,
) -> DistanceRows:
    r"""Velocity-damper rows of the given pairs (see module docstring).

    With a robot that offers ``capsule_jacobians(capsules)`` (the Panda does), all rows
    come from one batched expression: for witness w on the body with origin o,
    :math:`n^T J_p(w) = n^T J_v - (n \times (w - o))^T J_\omega`.

    Args:
        robot: kinematics already evaluated at the current q.
        segments: world capsule end points, as passed to :func:`pair_distances`.
        pairs: output of :func:`pair_distances`.
        obstacles: the sets the pairs index.
        safety_m: d_s, m (may be negative: inside the inflation layer).
        influence_m: d_i, the damper acts from d_s + d_i down to d_s, m.
        gain_mps: xi, m/s.
        dt: the period the command is held, s: a relaxed row outside the safety
            distance may reach it within the tick, no further (``slack_cap``).
    """
    p0, p1 = segments
    k = len(pairs)
    if k == 0:
        return DistanceRows.empty(robot.nv)
    cap = pairs.capsule
    n = pairs.normal
    start = p0[cap]
    witness = start + pairs.t[:, None] * (p1[cap] - start)
    batched = getattr(robot, "capsule_jacobians", None)
    if callable(batched):  # per row, from the Jacobians of the rows' bodies
        origins, jv, jw = batched(cap)
        lever = np.cross(n, witness - origins)
        matrix = np.einsum("kd,kdj->kj", n, jv) - np.einsum("kd,kdj->kj", lever, jw)
    else:
        matrix = np.empty((k, robot.nv))
        for row in range(k):
            matrix[row] = n[row] @ robot.point_jacobian(int(cap[row]), witness[row])
    excess = pairs.distance - safety_m
    damper = -gain_mps * excess / influence_m
    # a relaxed row inside d_s keeps its distance (slack up to the damper's push), one
    # outside may close at most its excess within the tick
    slack_cap = damper + np.maximum(excess, 0.0) / dt
    rhs = damper
    sets = pairs.obstacle.tolist()
    # + n^T v_obs, zero unless a set of the rows moves (checked once per set)
    if any(getattr(obstacles[j], "is_moving", True) for j in set(sets)):
        velocities = np.array([obstacles[j].velocity for j in sets])
        for j in _mixed_velocity_sets(obstacles, pairs.obstacle):
            # a proxy of members with different velocities: each row moves with
            # the member nearest to its witness point
            rows = pairs.obstacle == j
            velocities[rows] = obstacles[j].velocity_at(witness[rows])
        if velocities.any():
            rhs = rhs + np.einsum("kd,kd->k", n, velocities)
    return DistanceRows(matrix, rhs, pairs.distance, slack_cap, cap, pairs.obstacle)
