r"""Link-to-obstacle distances as velocity dampers.

For every (capsule, set) pair closer than the influence distance beyond the safety
distance, the QP gets the row

.. math::

    n^T (J_p(w)\,\dot q - v_{obs}) \ge -\xi \frac{d - d_s}{d_i}

with d the distance from the capsule's surface to the set, w the witness point on the
capsule's axis, n the unit normal from the set toward w, d_s the safety distance and
d_i the influence distance. Both sides are velocities (m/s), unlike mink's
``CollisionAvoidanceLimit``, whose bound is 1/dt too loose. The angular part of the
capsule's motion does not change the distance to first order (the surface point lies
on n through w), so the axis point's Jacobian is the right one.

The sets are star-world proxies (:class:`~swqp.starworld.hull.Proxy`): a hull gives a
row per piece within reach (a union is at least d away exactly when every piece is;
a row for the nearest piece only let two near-tied pieces take turns while a link
crept in), an exact proxy the exact distance to its obstacle grown by its margin.

A capsule nearly parallel to a face or an edge has a witness that jumps from one end
to the other as the capsule turns: a row at one end lets the other end come nearer,
and a command that meets every row can leave the real distance where it is, tick
after tick (seen: a forearm 1.8 cm under a table edge, its planned rate +7 mm/s, its
real rate 0). :func:`link_pairs` therefore also gives a row at each end of the
capsule's axis that is within reach and is not the witness itself.

A set moving toward a link also gives the row's way out of its path
(:class:`~swqp.qp.problem.Sidestep`, the objective's
:class:`~swqp.qp.tasks.LinkSidestep`): the damper asks only for motion along n, and
for a link straight ahead of the set n is its direction of travel, so the cheapest
command that meets the row pushes the link ahead of the set at its speed until the
arm runs out of room (seen: a ball sweeping past a shelf pushed the hand 35 cm
sideways into a joint limit, then hit it).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swqp._validation import plain
from swqp.qp._kernels import damper_matrix
from swqp.qp.problem import DistanceRows, Sidestep
from swqp.robots.base import RobotModel
from swqp.sets import SetPack
from swqp.starworld._hull_distance import hull_capsule_pairs
from swqp.starworld.hull import MAX_CUTS, SEGMENT_GAP_M, Proxy

#: a witness closer than this to a moving set's line of travel has no side, m
SIDESTEP_EPS_M = 1e-6


@dataclass(frozen=True)
class Pairs:
    """(capsule, set) pairs within reach, as parallel arrays of length k.

    Attributes:
        capsule, obstacle: (k,) capsule and set indices.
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

    @staticmethod
    def concatenate(parts: list[Pairs]) -> Pairs:
        if len(parts) == 1:
            return parts[0]
        fields = ((p.capsule, p.obstacle, p.distance, p.t, p.normal) for p in parts)
        return Pairs(*(np.concatenate(cols) for cols in zip(*fields, strict=True)))


_NO_PAIRS = Pairs(np.zeros(0, int), np.zeros(0, int), np.zeros(0), np.zeros(0), np.zeros((0, 3)))


def pair_distances(
    segments: tuple[np.ndarray, np.ndarray],
    radii: np.ndarray,
    movable: np.ndarray,
    sets: Sequence[Proxy] | SetPack,
    reach_m: float,
    ends: bool = False,
) -> Pairs:
    """Every (capsule, set) pair whose surface distance is below ``reach_m``.

    With ``ends``, also the pairs of both ends of each capsule's axis that are within
    reach and are not the witness itself (t = 0 or 1; module docstring).

    Args:
        segments: world end points (c, 3), (c, 3) of the capsule axes.
        radii: (c,) capsule radii, m.
        movable: (c,) False for capsules the joints cannot move.
        sets: the proxies (or their :class:`swqp.sets.SetPack`, kept between calls).
        reach_m: keep pairs closer than this, m.
    """
    pack = sets if isinstance(sets, SetPack) else SetPack(sets)
    if not len(pack):
        return _NO_PAIRS
    p0, p1 = segments
    idx = movable.nonzero()[0]
    a, b, r = p0[idx], p1[idx], radii[idx]
    parts = []
    if pack.table is not None:
        ci, si, dist, t, normal = pack.table.capsule_pairs(a, b, r, reach_m, ends)
        if ci.size:
            parts.append(Pairs(idx[ci], pack.exact[si], dist, t, normal))
    if pack.hulls.size:
        ci, hi, dist, t, normal = hull_capsule_pairs(
            a, b - a, r, pack.faces, pack.offsets, pack.starts, pack.owner, pack.piece_center,
            pack.piece_radius, reach_m, SEGMENT_GAP_M, MAX_CUTS, ends,
        )  # fmt: skip
        if ci.size:
            parts.append(Pairs(idx[ci], pack.hulls[hi], dist, t, normal))
    return Pairs.concatenate(parts) if parts else _NO_PAIRS


def link_pairs(
    segments: tuple[np.ndarray, np.ndarray],
    radii: np.ndarray,
    movable: np.ndarray,
    sets: Sequence[Proxy] | SetPack,
    reach_m: float,
) -> Pairs:
    """The pairs of the link rows: :func:`pair_distances` with the ends of the axes."""
    return pair_distances(segments, radii, movable, sets, reach_m, ends=True)


def distance_rows(
    robot: RobotModel,
    segments: tuple[np.ndarray, np.ndarray],
    pairs: Pairs,
    sets: Sequence[Proxy] | SetPack,
    safety_m: float,
    influence_m: float,
    gain_mps: float,
    dt: float,
) -> DistanceRows:
    r"""Velocity-damper rows of the given pairs (module docstring).

    With a robot that offers ``capsule_jacobians(capsules)`` (the Panda does), the rows
    come from one batched expression: for witness w on the body with origin o,
    :math:`n^T J_p(w) = n^T J_v - (n \times (w - o))^T J_\omega`.

    Args:
        robot: kinematics already evaluated at the current q.
        segments: world capsule end points, as passed to :func:`pair_distances`.
        pairs: output of :func:`pair_distances` or :func:`link_pairs`.
        sets: the sets the pairs index.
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
    if callable(batched):
        origins, jv, jw = batched(cap)
        matrix = damper_matrix(witness, n, plain(origins), plain(jv), plain(jw))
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
    if isinstance(sets, SetPack):
        sets = sets.sets
    used = set(pairs.obstacle.tolist())
    sidestep = None
    if any(sets[j].is_moving for j in used):  # + n^T v_obs
        velocities = np.zeros((k, 3))
        centers = np.zeros((k, 3))
        for j in used:
            s = sets[j]
            if not s.is_moving:
                continue
            rows = pairs.obstacle == j
            if s.mixed_velocities:  # each row moves with the member nearest its witness
                velocities[rows, : s.dim] = s.velocity_at(witness[rows, : s.dim])
            else:
                velocities[rows, : s.dim] = s.velocity
            centers[rows, : s.dim] = s.reference_point
        approach = np.einsum("kd,kd->k", n, velocities)
        rhs = rhs + approach
        sidestep = _sidestep(robot, cap, witness, n, velocities, centers, approach, pairs.distance)
    return DistanceRows(matrix, rhs, pairs.distance, slack_cap, cap, pairs.obstacle, sidestep)


def _sidestep(
    robot: RobotModel,
    cap: np.ndarray,
    witness: np.ndarray,
    normal: np.ndarray,
    velocity: np.ndarray,
    center: np.ndarray,
    approach: np.ndarray,
    distance: np.ndarray,
) -> Sidestep | None:
    r"""The way out of the path of each approaching set (``approach`` = :math:`n^T v > 0`):
    t, the tangent of the normal n that points away from the set's line of travel
    through its reference point (straight on that line: the tangent part of the
    vertical, or of x if n is vertical), and the rows :math:`t^T J_p(w)`. The damper
    alone asks a link only to move along n, so a link straight ahead of a moving set is
    pushed ahead of it (docs/design.md §5.3)."""
    sel = (approach > 0.0).nonzero()[0]
    if sel.size == 0:
        return None
    n, v, w = normal[sel], velocity[sel], witness[sel]
    v_hat = v / np.linalg.norm(v, axis=1, keepdims=True)
    off = w - center[sel]
    side = off - np.einsum("kd,kd->k", off, v_hat)[:, None] * v_hat
    side -= np.einsum("kd,kd->k", side, n)[:, None] * n
    length = np.linalg.norm(side, axis=1)
    flat = length <= SIDESTEP_EPS_M
    if flat.any():
        up = np.where(np.abs(n[flat, 2:3]) < 0.99, np.array([[0.0, 0.0, 1.0]]),
                      np.array([[1.0, 0.0, 0.0]]))  # fmt: skip
        side[flat] = up - np.einsum("kd,kd->k", up, n[flat])[:, None] * n[flat]
        length[flat] = np.linalg.norm(side[flat], axis=1)
    side /= length[:, None]
    cs = cap[sel]
    batched = getattr(robot, "capsule_jacobians", None)
    if callable(batched):
        origins, jv, jw = batched(cs)
        matrix = damper_matrix(w, side, plain(origins), plain(jv), plain(jw))
    else:
        matrix = np.empty((sel.size, robot.nv))
        for row in range(sel.size):
            matrix[row] = side[row] @ robot.point_jacobian(int(cs[row]), w[row])
    return Sidestep(matrix, approach[sel], distance[sel])
