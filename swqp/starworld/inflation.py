"""Gap-aware inflation and clustering (Algorithm 2, steps 1-2).

Every obstacle is grown by the safety margin m (the exact Minkowski sum with a ball).
Two grown obstacles that touch while the passage between the *uninflated* shapes is at
least the robot's cross-section wide must not be merged (the paper's merging closed
such corridors): both keep the reduced inflation ``gap / 2 - gap_epsilon_m``, which
makes them disjoint while each still holds its uninflated shape, and the passage
keeps half the cross-section on each side of its midline. Narrow contacts (less than
the cross-section) merge as in the paper. The clusters are the connected components
of the intersection graph of the grown (or reduced) obstacles.

The gap is the separating-axis lower bound of the distance between the uninflated
shapes (:func:`swqp.starworld._kernels.pair_separations`): never larger than the
true distance, so a passage is never reported wider than it is.
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swqp.geometry.table import ShapeTable, embed_point
from swqp.starworld._kernels import pair_separations


class UnionFind:
    """Disjoint sets of 0..n-1 (path halving, union by smaller root)."""

    def __init__(self, n: int) -> None:
        self.parent = list(range(n))

    def find(self, i: int) -> int:
        while self.parent[i] != i:
            self.parent[i] = self.parent[self.parent[i]]
            i = self.parent[i]
        return i

    def union(self, i: int, j: int) -> None:
        a, b = self.find(i), self.find(j)
        if a != b:
            self.parent[max(a, b)] = min(a, b)

    def groups(self) -> list[list[int]]:
        out: dict[int, list[int]] = {}
        for i in range(len(self.parent)):
            out.setdefault(self.find(i), []).append(i)
        return list(out.values())


@dataclass
class Gaps:
    """Lower bounds of the uninflated distance of the pairs that may touch once grown.

    Attributes:
        first, second: (k,) the pairs, first < second.
        gap: (k,) the bounds, m (negative: the shapes may intersect).
        count: the number of shapes.
    """

    first: np.ndarray
    second: np.ndarray
    gap: np.ndarray
    count: int

    @functools.cached_property
    def dense(self) -> np.ndarray:
        """(count, count) every listed pair's bound, in both orders; +inf for the pairs
        too far apart to be listed."""
        out = np.full((self.count, self.count), np.inf)
        out[self.first, self.second] = self.gap
        out[self.second, self.first] = self.gap
        return out

    def least(self, first: Sequence[int], second: Sequence[int]) -> float:
        """The least bound over the pairs (i, j), i in ``first``, j in ``second`` (both
        non-empty)."""
        return float(self.dense[np.ix_(first, second)].min())


@functools.lru_cache(maxsize=16)
def pairs(n: int) -> tuple[np.ndarray, np.ndarray]:
    """The pairs (i < j) of n shapes, read-only."""
    a, b = np.triu_indices(n, 1)
    a.setflags(write=False)
    b.setflags(write=False)
    return a, b


def candidate_gaps(
    raw: ShapeTable,
    support: np.ndarray,
    opposite: np.ndarray,
    margin: float,
    known: tuple[Gaps, np.ndarray] | None = None,
) -> Gaps:
    """The gaps of the pairs whose bounding balls, grown by ``margin``, touch.

    Args:
        raw: the uninflated shapes (margins 0).
        support: (N, D) their support values on the shared directions.
        opposite: (D,) index of each direction's opposite.
        margin: the inflation, m.
        known: the gaps of the same shapes before some moved, with the rows that
            moved: the pairs of two unmoved shapes keep their gap.
    """
    n = len(raw)
    if n < 2:
        empty = np.zeros(0, dtype=np.int64)
        return Gaps(empty, empty, np.zeros(0), n)
    a, b = pairs(n)
    reach = raw.bound[a] + raw.bound[b] + 2.0 * margin + 1e-9
    close = np.einsum("kn,kn->k", raw.center[a] - raw.center[b], raw.center[a] - raw.center[b])
    keep = close <= reach * reach
    a, b = a[keep], b[keep]
    planar = raw.dim == 2
    if known is None:
        return Gaps(a, b, pair_separations(raw.arrays, support, opposite, a, b, planar), n)
    before, moved_rows = known
    moved = np.zeros(n, dtype=bool)
    moved[moved_rows] = True
    fresh = moved[a] | moved[b]
    gap = before.dense[a, b]  # a pair of unmoved shapes was listed before, with this gap
    gap[fresh] = pair_separations(raw.arrays, support, opposite, a[fresh], b[fresh], planar)
    return Gaps(a, b, gap, n)


def reduced_inflation(
    gaps: Gaps, n: int, margin: float, cross_section: float, epsilon: float
) -> np.ndarray:
    """(N,) per obstacle how much of the margin gap-aware merging gives up, m.

    A touching pair (gap up to 2 m, and 1e-9 m more: grown shapes that touch exactly at
    the midline close the passage too) with a gap of at least ``cross_section`` is kept
    apart, unless narrow contacts join its members anyway.
    """
    shrink = np.zeros(n)
    touching = gaps.gap <= 2.0 * margin + 1e-9
    wide = touching & (gaps.gap >= cross_section)
    narrow = UnionFind(n)
    for i, j in zip(
        gaps.first[touching & ~wide].tolist(), gaps.second[touching & ~wide].tolist(), strict=True
    ):
        narrow.union(i, j)
    for i, j, gap in zip(
        gaps.first[wide].tolist(), gaps.second[wide].tolist(), gaps.gap[wide].tolist(), strict=True
    ):
        if narrow.find(i) != narrow.find(j):
            reduce_pair(shrink, i, j, gap, margin, epsilon)
    return shrink


def goal_reduced_inflation(
    raw: ShapeTable, goal: np.ndarray, margin: float, room: float
) -> np.ndarray:
    """(N,) per obstacle the inflation given up so that ``goal`` lies ``room`` outside
    its grown shape, m (goal-aware inflation, docs/design.md §3.1).

    An obstacle whose real shape is at distance d < margin + room from the goal grows by
    max(d - room, 0) instead of the margin; the others keep it. The link rows keep
    their clearance from the real shapes: only the end effector's field and the star
    world see the reduction.

    A moving obstacle keeps its margin: it is in the goal's way only while it passes,
    and the arm is to wait out of its way (shrunk, it let the field lead the tool into
    the path of a ball sweeping past the goal, and the ball pushed the hand ahead of it).
    """
    if len(raw) == 0:
        return np.zeros(0)
    d = raw.point_distance(np.arange(len(raw)), embed_point(goal)[None, :])[0][:, 0]
    moving = np.any(raw.velocity != 0.0, axis=1)
    return np.where(moving, 0.0, np.clip(margin + room - d, 0.0, margin))


def reduce_pair(
    shrink: np.ndarray, i: int, j: int, gap: float, margin: float, epsilon: float
) -> bool:
    """Give i and j the reduced inflation that separates them; False if impossible."""
    keep = 0.5 * gap - epsilon
    if keep <= 0.0:
        return False
    need = max(0.0, margin - keep)
    shrink[i] = max(shrink[i], need)
    shrink[j] = max(shrink[j], need)
    return True


def intersecting(gaps: Gaps, margin: float, shrink: np.ndarray) -> np.ndarray:
    """(k,) which listed pairs intersect once grown by their (reduced) inflations."""
    return gaps.gap < (margin - shrink[gaps.first]) + (margin - shrink[gaps.second])


def clusters(gaps: Gaps, n: int, margin: float, shrink: np.ndarray) -> list[frozenset[int]]:
    """The connected components of the intersection graph, ordered by smallest member."""
    uf = UnionFind(n)
    hit = intersecting(gaps, margin, shrink)
    for i, j in zip(gaps.first[hit].tolist(), gaps.second[hit].tolist(), strict=True):
        uf.union(i, j)
    return sorted((frozenset(g) for g in uf.groups()), key=min)
