r"""Algorithm 2 of Dahlin & Karayiannidis: a disjoint star world from overlapping obstacles.

:meth:`StarWorld.build` runs, for one set of (already inflated) obstacles, excluded
points (robot points and goal) and optional memory of the previous tick:

1. **Gap-aware reduced inflation.** For every pair of inflated obstacles that
   touch, the passage between the *uninflated* shapes is bounded below by
   ``gap = sep + 2 margin`` (sep: separating-axis lower bound of the distance of the
   inflated shapes, exact for spheres). If ``gap >= robot_cross_section_m`` the pair
   must stay apart: both members are represented with the reduced inflation
   ``min(margin, gap/2 - gap_epsilon_m)`` (support values lowered by
   ``shrink = margin - that``, see :mod:`swqp.starworld.hull`), which makes them
   disjoint while every uninflated obstacle stays inside its reduced shape and the
   passage keeps at least ``robot_cross_section_m / 2`` of clearance on each side of
   its midline. The modulation therefore sees two disjoint proxies with the
   passage between them, and ``Proxy.shrink`` tells the QP how much inflation
   was given up (its link-distance safety margin must add it back).
2. **Clusters** are the connected components of the intersection graph of the
   represented obstacles.
3. For each cluster, an **admissible kernel** ball is selected and certified
   (:mod:`swqp.starworld.kernel`) and the **star hull** is built
   (:mod:`swqp.starworld.hull`). An isolated obstacle is kept exact.
4. Proxies that intersect (separating-axis test on the shared directions, then an
   exact LP for the undecided pairs) are merged by union-find and rebuilt; repeat
   until none intersect or ``max_iterations``.

Fallbacks, all reported in :attr:`StarWorld.status` (never an exception):

* a cluster with an empty admissible kernel (e.g. the robot in a pocket of the
  cluster) is split into its members; pairs of them whose uninflated shapes are
  apart get a reduced inflation as in step 1, the rest stay overlapping
  (``"overlap"`` in the status);
* a merge of proxies whose union has no admissible kernel, or that would close a
  passage wider than the robot, is first retried with *restricted* kernels
  (minimum hull growth, no off-axis preference); if the proxies still intersect
  they are left overlapping (status ``"overlap"``) rather than merged without a
  certified kernel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from functools import lru_cache, partial

import numpy as np
from scipy.optimize import linprog

from swqp._kernels import free_point_certificate
from swqp._validation import as_points, as_vector
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.starworld import _build_kernels as _bk
from swqp.starworld import _shadow_kernels, _sphere_search, _table_kernels
from swqp.starworld.cache import CachedProxy, ProxyCache
from swqp.starworld.directions import DirectionSet, direction_set
from swqp.starworld.hull import Proxy
from swqp.starworld.kernel import (
    _SIMPLEX,
    CappedClearance,
    capped_clearance,
    kernel_points,
    regular_simplex,
    shadow_clearance,
    sphere_clearance,
)
from swqp.starworld.scene import BOX, ELLIPSOID, OTHER, SPHERE, ObstacleTable


@dataclass(frozen=True)
class StarWorldParams:
    """Parameters of the reshaper.

    Attributes:
        margin: inflation the caller applied to the obstacles, m (used to reason
            about the uninflated passages; DESIGN: 0.10).
        robot_cross_section_m: width of the narrowest passage the end effector can
            use, m; touching inflated obstacles with at least this uninflated gap
            are never merged (gap-aware merging).
        gap_epsilon_m: extra clearance between the reduced shapes of such a pair, m.
        kernel_radius_m: largest radius of the kernel ball B(k, rho) ⊇ CH(K), m.
        min_kernel_radius_m: smallest radius accepted for a certified kernel, m.
        max_iterations: cap on the re-clustering loop of Algorithm 2.
        axis_clearance: the kernel should sit at least this fraction of the
            cluster radius away from the robot-goal segment (near-equilibria).
        axis_weight: cost of a kernel on that segment, in cluster radii.
        side_weight: cost of a kernel on the wrong side (flip of circumvention
            side, or the side that gives the longer detour), in cluster radii.
        preferred_side: (n,) tie-break for the circumvention side, or ``None``.
        direction_count: size of the shared direction set (``None``: 64 in 2-D,
            200 in 3-D).
        sphere_path: search and certify the kernels of all-sphere clusters with the
            closed-form vectorised path (same candidates, scores and exact
            certificates as the generic path, fewer array operations).
    """

    margin: float = 0.10
    robot_cross_section_m: float = 0.10
    gap_epsilon_m: float = 0.005
    kernel_radius_m: float = 0.01
    min_kernel_radius_m: float = 1e-4
    max_iterations: int = 10
    axis_clearance: float = 0.3
    axis_weight: float = 2.0
    side_weight: float = 0.25
    preferred_side: tuple[float, ...] | None = None
    direction_count: int | None = None
    sphere_path: bool = True

    def __post_init__(self) -> None:
        for name in ("margin", "robot_cross_section_m", "gap_epsilon_m", "axis_clearance"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidInputError(
                    f"StarWorldParams.{name} must be finite and >= 0, got {value!r}"
                )
        if not 0 < self.min_kernel_radius_m <= self.kernel_radius_m:
            raise InvalidInputError(
                "StarWorldParams needs 0 < min_kernel_radius_m <= kernel_radius_m"
            )
        if self.max_iterations < 1:
            raise InvalidInputError("StarWorldParams.max_iterations must be >= 1")


_DEFAULT_PARAMS = StarWorldParams()


@lru_cache(maxsize=32)
def _params_with(p: StarWorldParams, items: tuple[tuple[str, object], ...]) -> StarWorldParams:
    return replace(p, **dict(items))  # type: ignore[arg-type]


def _overridden(p: StarWorldParams, items: tuple[tuple[str, object], ...]) -> StarWorldParams:
    """``replace(p, **items)``, memoised for hashable values (params are immutable)."""
    try:
        try:
            return _params_with(p, items)
        except TypeError as exc:
            if "unhashable" not in str(exc):
                raise
            return replace(p, **dict(items))  # type: ignore[arg-type]
    except TypeError as exc:
        raise InvalidInputError(f"unknown StarWorld parameter: {exc}") from exc


@dataclass
class KernelMemory:
    """What the updater remembers of one cluster between ticks.

    Attributes:
        center: (n,) previous kernel centre, m, or ``None`` when the next build must
            search again (after :meth:`StarWorldUpdater.turn_sides`).
        side: (n,) unit direction from the robot-goal axis to the kernel (the side
            the kernel sits on; the robot goes around the other side), or zeros.
    """

    center: np.ndarray | None
    side: np.ndarray


@dataclass(frozen=True)
class StarWorld:
    """A disjoint star world: the proxies that replace the obstacles.

    Attributes:
        proxies: one :class:`Proxy` per cluster.
        status: ``"ok"``, or ``"; "``-joined notes of the fallbacks that happened.
        iterations: re-clustering iterations of Algorithm 2 that were run.
        notes: the individual status notes.
        shrink: (N,) per obstacle, the inflation given up by gap-aware merging, m.
        excluded: (q, n) the excluded points (robot points, then the goal), m.
        memory: per cluster (members) the kernel memory, for temporal coherence.
    """

    proxies: list[Proxy]
    status: str
    iterations: int
    notes: tuple[str, ...] = ()
    shrink: np.ndarray = field(default_factory=lambda: np.zeros(0))
    excluded: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    memory: dict[frozenset[int], KernelMemory] = field(default_factory=dict)

    @classmethod
    def build(
        cls,
        obstacles: Sequence[Obstacle],
        robot: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        params: StarWorldParams | None = None,
        memory: dict[frozenset[int], KernelMemory] | None = None,
        cache: ProxyCache | None = None,
        tool: np.ndarray | None = None,
        **kwargs: object,
    ) -> StarWorld:
        """Reshape ``obstacles`` (already inflated) into a disjoint star world.

        Args:
            obstacles: convex obstacles, all of dimension n (2 or 3).
            robot: (n,) end-effector point, or (k, n) robot points with the end
                effector first (e.g. samples along the link capsules), m.
            goal: (n,) goal, m.
            params: :class:`StarWorldParams`; keyword arguments override fields.
            memory: the previous world's :attr:`memory` (temporal coherence).
            cache: proxies of the previous build to reuse where still certified
                (:mod:`swqp.starworld.cache`); it is updated in place.
            tool: (n,) vector from the end effector to the far end of the tool it
                carries, m (a Panda hand pointing down: about 0.2 m up), or
                ``None``. A new cluster's circumvention side s is scored
                ``reach(s) - s . tool``: the end effector passes on the side its
                tool points to, so the tool trails outside the cluster instead of
                sweeping through it (a hand above an end effector that passes
                under a cluster hits it).
        """
        p = params or _DEFAULT_PARAMS
        if kwargs:
            p = _overridden(p, tuple(kwargs.items()))
        world = _Builder(list(obstacles), robot, goal, p, memory or {}, cache, tool).run()
        if cache is not None:
            cache.advance()
        return world

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points inside any proxy."""
        pts = np.asarray(points, dtype=float)
        out = np.zeros(pts.reshape(-1, pts.shape[-1]).shape[0], dtype=bool)
        for proxy in self.proxies:
            out |= proxy.contains(pts)
        return out


class StarWorldUpdater:
    """Stateful reshaper: rebuilds the star world every tick with temporal coherence.

    Each cluster remembers its kernel centre and circumvention side (keyed by its
    member set); the next build keeps that centre while it is still admissible and
    penalises kernels on the other side, so the robot does not switch the side it
    goes around an obstacle mid-motion. A cluster whose members did not change
    keeps its whole proxy while the excluded points stay outside it
    (:class:`~swqp.starworld.cache.ProxyCache`).

    Args:
        params: :class:`StarWorldParams`; keyword arguments override fields (e.g.
            ``margin=0.1``).
    """

    def __init__(self, params: StarWorldParams | None = None, **kwargs: object) -> None:
        p = params or StarWorldParams()
        self.params = replace(p, **kwargs) if kwargs else p  # type: ignore[arg-type]
        self._memory: dict[frozenset[int], KernelMemory] = {}
        self.cache = ProxyCache()
        self.world: StarWorld | None = None
        self._last: _LastBuild | None = None
        #: excluded points of the last full re-certification, and how far every point
        #: may move from them before the certificate must be checked again, m
        self._anchor: tuple[np.ndarray, float] | None = None
        #: updates that returned the previous world re-certified (:meth:`update`)
        self.world_reuses = 0
        #: of those, the ones whose points stayed within the margin of the last
        #: re-certification, so that no certificate was evaluated
        self.certificate_skips = 0

    def reset(self) -> None:
        """Forget the previous star world."""
        self._memory = {}
        self.cache.clear()
        self.world = None
        self._last = None
        self._anchor = None

    def turn_sides(self, axis: np.ndarray, angle_rad: float = np.pi) -> int:
        """Send the robot around every remembered cluster on another side (deadlock recovery).

        Each cluster's side is turned by ``angle_rad`` about ``axis`` (in 2-D only
        a half turn exists: the side is reversed), its kernel centre and cached
        proxy are dropped, so the next :meth:`update` searches a kernel on the new
        side and keeps it from then on (temporal coherence as usual).

        Args:
            axis: (n,) robot-goal direction (the end effector toward the goal).
            angle_rad: turn about the axis, rad (3-D); pi reverses the side.

        Returns:
            the number of clusters turned.
        """
        turned: dict[frozenset[int], KernelMemory] = {}
        count = 0
        u = as_vector(axis, "axis")
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        for key, mem in self._memory.items():
            side = np.asarray(mem.side, dtype=float)
            if side.shape[0] == 3 and float(side @ side) > 0.0:
                side = side - u * float(side @ u)
                side = np.cos(angle_rad) * side + np.sin(angle_rad) * np.cross(u, side)
                count += 1
            elif float(side @ side) > 0.0:
                side = -side
                count += 1
            turned[key] = KernelMemory(None, side)
        self._memory = turned
        self.cache.clear()
        self.world = None
        self._last = None
        self._anchor = None
        return count

    def update(
        self,
        obstacles: Sequence[Obstacle],
        robot: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        tool: np.ndarray | None = None,
    ) -> StarWorld:
        """Build the star world of this tick (see :meth:`StarWorld.build`).

        Clusters whose members did not change keep their previous proxy while every
        excluded point stays outside it (:mod:`swqp.starworld.cache`). When the
        obstacles are the very objects of the previous build (a static scene: the
        controller hands the same inflated obstacles every tick) and every proxy and
        failed search of that build is still certified for the new excluded points,
        the build would take the same decisions and reuse every proxy, so the
        previous world is returned with the new excluded points (no clustering,
        no pair tests; :attr:`world_reuses` counts these).
        """
        table = None
        verdicts: dict[int, bool] = {}
        last = self._last
        if (
            last is not None
            and len(obstacles) == len(last.obstacles)
            and all(a is b for a, b in zip(obstacles, last.obstacles, strict=True))
        ):
            table = last.table
            excluded, _, _ = _excluded_points(robot, goal, table.dim)
            world = self._near_anchor(excluded)
            if world is None:
                table.bind_excluded(excluded)
                world = self._reused(table, excluded, verdicts)
            if world is not None:
                self.world_reuses += 1
                self.world = world
                return world
            table.shrink = np.zeros(len(obstacles))  # the same obstacles: a fresh build state
        builder = _Builder(
            list(obstacles),
            robot,
            goal,
            self.params,
            self._memory,
            self.cache,
            tool,
            table,
            verdicts,
        )
        world = builder.run()
        self.cache.advance()
        self._memory = dict(world.memory)
        self.world = world
        self._last = _LastBuild(tuple(builder.table.obstacles), builder.table, world)
        self._anchor = None
        return world

    def _near_anchor(self, excluded: np.ndarray) -> StarWorld | None:
        """The previous world without re-certification, if no point moved far enough.

        After a full re-certification, :func:`_certificate` gives a distance mu such
        that any point within mu of a point of that tick passes every certificate it
        passed (the bounds used are 1-Lipschitz or scaled to be). If every new excluded
        point is within mu of the anchor point of its index -- any pairing would do --
        the certificates hold without evaluating them.
        """
        anchor = self._anchor
        if anchor is None or anchor[0].shape != excluded.shape:
            return None
        points, margin = anchor
        moved = excluded - points
        if float(np.einsum("qn,qn->q", moved, moved).max()) >= margin * margin:
            return None
        last = self._last
        assert last is not None
        self.cache.hits += len(self.cache.entries())
        self.certificate_skips += 1
        return _with_excluded(last.world, excluded)

    def _reused(
        self, table: ObstacleTable, excluded: np.ndarray, verdicts: dict[int, bool]
    ) -> StarWorld | None:
        """The previous world if it stands for these excluded points (:meth:`update`).

        ``table`` is the previous build's, bound to ``excluded``. The certificate of
        every entry tested is left in ``verdicts`` (by entry id) for the build that
        follows a failure.
        """
        last = self._last
        assert last is not None
        if excluded.shape[0] == 0:
            return None
        cache = self.cache
        entries = cache.entries()
        failed = 0
        margin = np.inf
        for entry in entries:
            if entry.proxy is None:
                if not cache.failure_holds(entry, excluded):
                    return None
                failed += 1
                continue
            ok, entry_margin = _certificate(table, excluded, np.array(entry.proxy.members), entry)
            verdicts[id(entry)] = ok
            if not ok:
                return None
            margin = min(margin, entry_margin)
        cache.hits += len(entries) - failed
        cache.failure_hits += failed
        margin = 0.0 if failed else max(margin - _MARGIN_ROUNDING_M, 0.0)
        self._anchor = (excluded.copy(), margin) if np.isfinite(margin) and margin > 0.0 else None
        return _with_excluded(last.world, excluded)


# ---------------------------------------------------------------------- internals
@dataclass(frozen=True)
class _LastBuild:
    """What :meth:`StarWorldUpdater.update` keeps of its last full build."""

    obstacles: tuple[Obstacle, ...]
    table: ObstacleTable
    world: StarWorld


def _excluded_points(
    robot: np.ndarray | None, goal: np.ndarray | None, dim: int
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(q, n) excluded points (robot points, then the goal), end effector and goal."""
    if (
        type(robot) is np.ndarray
        and type(goal) is np.ndarray
        and robot.dtype == np.float64
        and goal.dtype == np.float64
        and robot.ndim == 2
        and robot.shape[1] == dim
        and goal.shape == (dim,)
    ):
        # the arrays as_points and as_vector would return, checked finite in one pass
        pts = np.concatenate((robot, goal[None, :]))
        if np.count_nonzero(np.isfinite(pts)) == pts.size:
            return pts, robot[0], goal
    pts = []
    ee = None
    if robot is not None:
        r = as_points(robot, "robot", dim)
        ee = r[0]
        pts.append(r)
    g = None
    if goal is not None:
        g = as_vector(goal, "goal", dim)
        pts.append(g[None, :])
    return (np.concatenate(pts) if pts else np.zeros((0, dim))), ee, g


class _UnionFind:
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
class _Kernel:
    center: np.ndarray
    radius: float
    separators: np.ndarray  # (P, q, n) face normals (= -u) per member and excluded point
    valid: np.ndarray  # (P, q)
    side: np.ndarray


class _Builder:
    """One run of Algorithm 2 (see the module docstring)."""

    def __init__(
        self,
        obstacles: list[Obstacle],
        robot: np.ndarray | None,
        goal: np.ndarray | None,
        params: StarWorldParams,
        memory: dict[frozenset[int], KernelMemory],
        reuse: ProxyCache | None = None,
        tool: np.ndarray | None = None,
        table: ObstacleTable | None = None,
        verdicts: dict[int, bool] | None = None,
    ) -> None:
        # table: of these very obstacles, bound to the excluded points, no inflation
        # reduced (StarWorldUpdater reuses its last one); verdicts: reuse certificates
        # already decided this tick, by cache entry id
        # one subclass test per type (an ABC instance check per obstacle costs more)
        if not all(issubclass(k, Obstacle) for k in {type(o) for o in obstacles}):
            raise InvalidInputError("StarWorld.build expects swqp obstacles (Sphere, Box, ...)")
        dims = {o.dim for o in obstacles}
        if len(dims) > 1:
            raise InvalidInputError(f"obstacles mix dimensions {sorted(dims)}; use one of 2 or 3")
        self.params = params
        self.memory = memory
        self.reuse = reuse
        dim = dims.pop() if dims else None
        if dim is None:
            ref = robot if robot is not None else goal
            dim = 3 if ref is None else int(np.asarray(ref).shape[-1])
        self.dim = dim
        self.excluded, self.ee, self.goal = _excluded_points(robot, goal, dim)
        self.tool = None if tool is None else as_vector(tool, "tool", dim)
        self.dirs: DirectionSet = direction_set(dim, params.direction_count)
        if table is None:
            table = ObstacleTable(obstacles, self.dirs)
            table.bind_excluded(self.excluded)
        self.table = table
        self.verdicts = verdicts if verdicts is not None else {}
        self.notes: list[str] = []
        self._cache: dict[tuple[frozenset[int], bool], Proxy | None] = {}
        self._kernels: dict[frozenset[int], _Kernel] = {}
        self._sep: dict[tuple[int, int], float] = {}
        self._inside = self.table.inside
        self._perps: np.ndarray | None = None
        self._side_h: np.ndarray | None = None  # _side_support
        self._frame: tuple[np.ndarray, np.ndarray] | None | bool = False  # False: not yet made
        self._seg_len: float | None = None
        self._sphere_args: tuple[object, ...] | None = None  # _sphere_constants
        # pair tests of this build, by proxy identity (the proxies live in self._cache)
        self._pairs: dict[tuple[int, int], bool] = {}
        # the same tests by the proxies' contents (_test_key)
        self._pair_values: dict[tuple[tuple[object, ...], tuple[object, ...]], bool] = {}

    # ----------------------------------------------------------- obstacle pairs
    def _candidate_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        """(k,) rows i < j (row-major) of the obstacles whose bounding balls touch (1e-9 m)."""
        c, r = self.table.centers, self.table.radii
        n = len(self.table)
        if n < 2:
            return _NO_PAIRS
        if _table_kernels.COMPILED:
            return _table_kernels.touching_pairs(c, r, 1e-9)
        a, b = _pairs_of(n)  # row-major i < j, the order of np.nonzero(np.triu(...))
        d = np.sqrt(np.sum((c[a] - c[b]) ** 2, axis=1))
        close = d <= r[a] + r[b] + 1e-9
        return a[close], b[close]

    def _raw_separation(self, i: int, j: int) -> float:
        key = (i, j)
        if key not in self._sep:
            shrink = self.table.shrink
            self._sep[key] = self.table.separation(i, j) - shrink[i] - shrink[j]
        return self._sep[key]

    def _reduce_inflation(self, i: int, j: int) -> bool:
        """Give i and j the reduced inflation that separates them; False if impossible."""
        p = self.params
        gap = self._raw_separation(i, j) + 2.0 * p.margin
        keep = 0.5 * gap - p.gap_epsilon_m
        if keep <= 0.0:
            return False
        need = max(0.0, p.margin - keep)
        shrink = self.table.shrink
        shrink[i] = max(shrink[i], need)
        shrink[j] = max(shrink[j], need)
        return True

    def _intersecting(self, i: int, j: int) -> bool:
        shrink = self.table.shrink
        return self._raw_separation(i, j) + shrink[i] + shrink[j] <= 0.0

    # ---------------------------------------------------------------------- run
    def run(self) -> StarWorld:
        p = self.params
        n = len(self.table)
        close = self.table.close_pairs(1e-9)  # as _candidate_pairs, with the bounds
        a, b = self._candidate_pairs() if close is None else close[:2]
        pairs = list(zip(a.tolist(), b.tolist(), strict=True))
        if pairs:  # the separation bounds of all close pairs in one batch (no shrink yet)
            seps = self.table.separations(a, b) if close is None else close[2]
            self._sep.update(zip(pairs, seps.tolist(), strict=True))
        # gap-aware merging: touching pairs with a wide uninflated passage are kept apart,
        # unless narrow contacts put them in one cluster anyway
        wide = []
        narrow = _UnionFind(n)
        for i, j in pairs:
            sep = self._raw_separation(i, j)
            if sep <= 0.0:
                if sep + 2.0 * p.margin >= p.robot_cross_section_m:
                    wide.append((i, j))
                else:
                    narrow.union(i, j)
        reduced = False
        for i, j in wide:
            if narrow.find(i) != narrow.find(j):
                self._reduce_inflation(i, j)
                reduced = True
        # the table's reductions start at zero (StarWorldUpdater resets a reused one)
        if reduced and np.count_nonzero(self.table.shrink > 0):
            self.notes.append(
                f"gap-aware: {int(np.count_nonzero(self.table.shrink))} obstacles"
                " with reduced inflation"
            )
        uf = _UnionFind(n)
        for i, j in pairs:
            if self._intersecting(i, j):
                uf.union(i, j)
        groups = uf.groups()
        clusters = [frozenset(g) for g in groups]
        if self.excluded.shape[0]:
            # the polar-cone starts of every reshaped non-sphere obstacle, in one batch
            t = self.table
            if t.uniform_kind != SPHERE:
                grouped = [i for g in groups if len(g) > 1 for i in g if not t.is_sphere[i]]
                if grouped:
                    t.polar_starts(np.array(grouped))
        restricted: set[frozenset[int]] = set()
        forbidden: set[frozenset[frozenset[int]]] = set()
        clusters = self._ensure_kernels(clusters)
        iterations = 1
        while True:
            proxies = {c: self._proxy(c, c in restricted) for c in clusters}
            edges = self._proxy_edges(clusters, proxies, forbidden)
            if not edges:
                final = proxies  # these clusters and restrictions: the final proxies
                break
            if iterations >= p.max_iterations:
                self.notes.append(f"max_iterations={p.max_iterations} reached, proxies overlap")
                final = proxies
                break
            iterations += 1
            uf = _UnionFind(len(clusters))
            for a, b in edges:
                uf.union(a, b)
            new_clusters: list[frozenset[int]] = []
            for group in uf.groups():
                parts = [clusters[g] for g in group]
                if len(parts) == 1:
                    new_clusters.append(parts[0])
                    continue
                merged = frozenset().union(*parts)
                wide = self._wide_between(parts, edges, group)
                if not wide and self._proxy(merged, False) is not None:
                    new_clusters.append(merged)
                    continue
                if not all(c in restricted for c in parts):
                    restricted.update(parts)
                    new_clusters.extend(parts)
                    continue
                if not wide and self._proxy(merged, True) is not None:
                    restricted.add(merged)
                    new_clusters.append(merged)
                    continue
                for a, b in edges:
                    if a in group and b in group:
                        forbidden.add(frozenset((clusters[a], clusters[b])))
                why = "would close a passage" if wide else "has no admissible kernel"
                self.notes.append(f"overlap: merging {sorted(sorted(c) for c in parts)} {why}")
                new_clusters.extend(parts)
            clusters = sorted(set(new_clusters), key=lambda c: min(c))
        out = [final[c] for c in sorted(clusters, key=lambda c: min(c))]
        memory = {}
        for c in clusters:
            k = self._kernels.get(c)
            if k is not None:
                memory[c] = KernelMemory(k.center.copy(), k.side.copy())
        status = "ok" if not self.notes else "; ".join(self.notes)
        return StarWorld(
            proxies=[q for q in out if q is not None],
            status=status,
            iterations=iterations,
            notes=tuple(self.notes),
            shrink=self.table.shrink.copy(),
            excluded=self.excluded,
            memory=memory,
        )

    def _wide_between(
        self, parts: list[frozenset[int]], edges: list[tuple[int, int]], group: list[int]
    ) -> bool:
        """True if two of ``parts`` are separated by a passage wider than the robot."""
        p = self.params
        for a in range(len(parts)):
            for b in range(a + 1, len(parts)):
                gaps = [
                    self._raw_separation(min(i, j), max(i, j)) + 2.0 * p.margin
                    for i in parts[a]
                    for j in parts[b]
                ]
                if gaps and min(gaps) >= p.robot_cross_section_m:
                    return True
        return False

    def _ensure_kernels(self, clusters: list[frozenset[int]]) -> list[frozenset[int]]:
        """Split clusters without an admissible kernel into members (fallback)."""
        self._exact_spheres(clusters)
        out: list[frozenset[int]] = []
        changed = False
        for c in clusters:
            if self._proxy(c, False) is not None:
                out.append(c)
                continue
            members = sorted(c)
            changed = True
            overlap = False
            for a in range(len(members)):
                for b in range(a + 1, len(members)):
                    i, j = members[a], members[b]
                    if self._intersecting(i, j) and not self._reduce_inflation(i, j):
                        overlap = True
            note = f"kernel empty for {members}: split"
            self.notes.append(note + (" (overlap)" if overlap else " with reduced inflation"))
            out.extend(frozenset((m,)) for m in members)
        if changed:
            self._cache.clear()
            self._pairs.clear()
            self._kernels.clear()
        return sorted(out, key=lambda c: min(c))

    # -------------------------------------------------------- proxy intersection
    def _proxy_edges(
        self,
        clusters: list[frozenset[int]],
        proxies: dict[frozenset[int], Proxy | None],
        forbidden: set[frozenset[frozenset[int]]],
    ) -> list[tuple[int, int]]:
        edges: list[tuple[int, int]] = []
        items = [proxies[c] for c in clusters]
        live = [a for a, pa in enumerate(items) if pa is not None]
        if len(live) < 2:
            return edges
        balls = [items[a].bounding_ball() for a in live]  # type: ignore[union-attr]
        centers = np.array([bc for bc, _ in balls])
        radii = np.array([br for _, br in balls])
        if _table_kernels.COMPILED:
            near_a, near_b = _table_kernels.touching_pairs(centers, radii, 0.0)
        else:
            pa_idx, pb_idx = _pairs_of(len(live))  # row-major, as np.nonzero(np.triu(...))
            d = np.sqrt(np.sum((centers[pa_idx] - centers[pb_idx]) ** 2, axis=1))
            near = d <= radii[pa_idx] + radii[pb_idx]
            near_a, near_b = pa_idx[near], pb_idx[near]
        tests: list[tuple[int, int, Proxy, Proxy]] = []
        for ia, ib in zip(near_a.tolist(), near_b.tolist(), strict=True):
            a, b = live[ia], live[ib]
            pa, pb = items[a], items[b]
            assert pa is not None and pb is not None
            if forbidden and frozenset((clusters[a], clusters[b])) in forbidden:
                continue
            if pa.is_exact and pb.is_exact:
                i, j = pa.members[0], pb.members[0]
                if self._intersecting(min(i, j), max(i, j)):
                    edges.append((a, b))
                continue
            tests.append((a, b, pa, pb))
        self._base_separated([(pa, pb) for _, _, pa, pb in tests])
        for a, b, pa, pb in tests:
            if self._pair_intersects(pa, pb):
                edges.append((a, b))
        edges.sort()
        return edges

    def _base_separated(self, pairs: list[tuple[Proxy, Proxy]]) -> None:
        """Record as disjoint the untested pairs that the shared directions separate.

        The first test of :func:`_proxies_intersect` (every pair of pieces separated on
        a shared direction, ``b_p[j] + b_q[opposite[j]] < 0``) for all pairs at once;
        the other pairs are left to :meth:`_pair_intersects`.
        """
        if len(pairs) < 8:  # fewer to test (see below): _pair_intersects looks them up
            return
        todo = []
        for pa, pb in pairs:
            key = (id(pa), id(pb))
            if key in self._pairs:
                continue
            if self.reuse is not None:
                hit = self.reuse.pair(pa, pb)
                if hit is not None:
                    self._pairs[key] = hit
                    continue
            todo.append((pa, pb))
        if len(todo) < 8:  # a batch costs more than a few separate tests
            return
        proxies: dict[int, int] = {}
        blocks = []
        offset = 0
        starts: list[int] = []  # per pair: first row of pa, of pb; piece counts of pa, pb
        for pa, pb in todo:
            for proxy in (pa, pb):
                pos = proxies.get(id(proxy))
                if pos is None:
                    pos = proxies[id(proxy)] = offset
                    blocks.append(proxy.base_support)
                    offset += proxy.base_support.shape[0]
                starts.append(pos)
            starts += (pa.base_support.shape[0], pb.base_support.shape[0])
        sa, sb, na, nb = np.array(starts).reshape(-1, 4).T
        # the piece pairs (r, c) of every proxy pair, row-major, in one batch
        count = na * nb
        owner = np.repeat(np.arange(len(todo)), count)
        local = np.arange(owner.size) - np.repeat(np.cumsum(count) - count, count)
        width = nb[owner]
        ia = sa[owner] + local // width
        ib = sb[owner] + local % width
        base = np.concatenate(blocks)
        opp = self.dirs.opposite
        # probe first the shared direction nearest to the line between the reference
        # points (it separates most pairs); a probe below the threshold is an entry of
        # the full test, so only the pairs it leaves need all directions
        line = np.array([pb.reference_point - pa.reference_point for pa, pb in todo])
        j = (line @ self.dirs.directions.T).argmax(axis=1)[owner]
        apart = base[ia, j] + base[ib, opp[j]] < -1e-9
        rest = (~apart).nonzero()[0]
        if rest.size:
            s = base[ia[rest]] + base[ib[rest]][:, opp]
            apart[rest] = np.minimum.reduce(s, axis=1) < -1e-9  # as _proxies_intersect
        undecided = np.bincount(owner[~apart], minlength=len(todo))
        for k in (undecided == 0).nonzero()[0].tolist():
            pa, pb = todo[k]
            self._pairs[(id(pa), id(pb))] = False
            if self.reuse is not None:
                self.reuse.store_pair(pa, pb, False)

    def _pair_intersects(self, pa: Proxy, pb: Proxy) -> bool:
        key = (id(pa), id(pb))
        hit = self._pairs.get(key)
        if hit is not None:
            return hit
        if self.reuse is not None:
            hit = self.reuse.pair(pa, pb)
        if hit is None:
            # the first, cheap step of _proxies_intersect: a shared direction separates
            # every pair of pieces (the matrix of pairs is made only when one is not)
            if _COMPILED_SEARCH:
                ba, bb, opposite = pa.base_support, pb.base_support, self.dirs.opposite
                apart = _bk.all_pieces_separated(ba, bb, opposite)
                separated = None if apart else _bk.pieces_separated(ba, bb, opposite)
            else:
                separated = _pieces_separated(pa, pb, self.dirs)
                apart = bool(separated.all())
            if apart:
                hit = False
            else:
                # proxies rebuilt with the same contents (e.g. a restricted search that
                # picks the unrestricted kernel) are tested once: the key is all the test
                # reads
                content = (_test_key(pa), _test_key(pb))
                hit = self._pair_values.get(content)
                if hit is None:
                    hit = _proxies_intersect(pa, pb, self.dirs, separated)
                    self._pair_values[content] = hit
            if self.reuse is not None:
                self.reuse.store_pair(pa, pb, hit)
        self._pairs[key] = hit
        return hit

    # ------------------------------------------------------------ proxy building
    def _proxy(self, cluster: frozenset[int], restricted: bool) -> Proxy | None:
        key = (cluster, restricted)
        if key not in self._cache:
            self._cache[key] = self._build_proxy(cluster, restricted)
        return self._cache[key]

    def _build_proxy(self, cluster: frozenset[int], restricted: bool) -> Proxy | None:
        ordered = sorted(cluster)
        reduced = self.table.shrink
        shrink = tuple([reduced.item(m) for m in ordered])  # Python floats
        reuse = self.reuse
        if reuse is None:
            return self._fresh_proxy(ordered, shrink, cluster, restricted)
        # made only when compared with a retained entry's (never in a first build)
        keys = partial(_member_keys, self.table, ordered)
        entry = reuse.lookup(cluster, restricted, keys, shrink)
        if entry is not None and entry.proxy is None:
            # a failed search (the fallback needs no certificate): not retried until
            # an excluded point moved beyond the tolerance
            if reuse.failure_holds(entry, self.excluded):
                reuse.failure_hits += 1
                reuse.store(cluster, restricted, entry)
                return None
        elif entry is not None and self._still_certified(np.array(ordered, dtype=int), entry):
            reuse.hits += 1
            reuse.store(cluster, restricted, entry)
            self._kernels[cluster] = entry.kernel  # type: ignore[assignment]
            return entry.proxy
        reuse.misses += 1
        proxy = self._fresh_proxy(ordered, shrink, cluster, restricted)
        if proxy is not None:
            reuse.store(
                cluster, restricted, CachedProxy(keys, shrink, proxy, self._kernels[cluster])
            )
        else:
            failed = CachedProxy(keys, shrink, None, None, self.excluded.copy())
            reuse.store(cluster, restricted, failed)
        return proxy

    def _still_certified(self, members: np.ndarray, entry: CachedProxy) -> bool:
        """Whether a previous proxy of the same member values is valid for these points.

        Excluded points outside every member must be strictly outside the stored
        polytopes (this implies that the kernel is admissible for them, see
        :mod:`swqp.starworld.cache`); points inside some members only are certified
        again by the shadow clearance of the kernel ball, as in :meth:`_select_kernel`.
        """
        verdict = self.verdicts.get(id(entry))
        if verdict is None:
            verdict = _certified(self.table, self.excluded, members, entry)
        return verdict

    def _fresh_proxy(
        self,
        ordered: list[int],
        shrink: tuple[float, ...],
        cluster: frozenset[int],
        restricted: bool,
    ) -> Proxy | None:
        """A new proxy of ``cluster``: members ``ordered`` ascending, reductions ``shrink``."""
        t = self.table
        if len(ordered) == 1:
            i, reduced = ordered[0], shrink[0]
            if reduced == 0.0 or (t.is_sphere[i] and t.sphere_radius[i] > reduced):
                return self._exact_proxy(i, cluster, reduced)
        members = np.array(ordered, dtype=int)
        if (
            _FUSED_SPHERE_PROXY
            and _sphere_search._COMPILED
            and _COMPILED_SEARCH
            and self.params.sphere_path
            and self.excluded.shape[0]
            and (t.uniform_kind == SPHERE or t.is_sphere[members].all())
        ):
            return self._sphere_proxy(members, ordered, shrink, cluster, restricted)
        kernel = self._select_kernel(members, cluster, restricted)
        if kernel is None:
            return None
        self._kernels[cluster] = kernel
        proxy = self._star_hull(members, kernel)
        # safety net: the stored polytopes must exclude every excluded point outside
        # the members (points inside some members are not constrained)
        free = ~self._inside[members].any(axis=0)
        if free.any() and not self._separated(proxy, kernel, free):
            if proxy.contains(self.excluded[free]).any():
                return None
        return proxy

    def _exact_proxy(self, i: int, cluster: frozenset[int], shrink: float = 0.0) -> Proxy:
        """The isolated obstacle ``i`` itself, with a kernel ball about its centre.

        An isolated sphere whose inflation gap-aware merging reduced by ``shrink`` is
        exactly the smaller sphere (no hull of it is needed: it is star-shaped about
        any point of it, and it excludes more than any hull would).
        """
        t = self.table
        obstacle = t.obstacles[i]
        support = t.support[i]
        center = np.array(obstacle.center, dtype=float)
        if t.is_sphere[i]:
            depth = t.sphere_radius.item(i) - shrink
            if shrink:
                obstacle = obstacle.deflated(shrink)  # type: ignore[attr-defined]
                support = support - shrink  # the directions are unit vectors
        elif t.kind[i] in (BOX, ELLIPSOID):
            # the centre's depth: the smallest half-extent (semi-axis), in closed form
            depth = float(t.size[i].min())
        else:
            depth = -float(t.signed_distance([i], center[None, :])[0, 0])
        radius = min(self.params.kernel_radius_m, 0.5 * max(depth, 0.0))
        kernel = center + max(radius, 1e-9) * _SIMPLEX[self.dim]  # kernel_points, inlined
        empty_seps, empty_valid, no_side = _EMPTY[self.dim]
        self._kernels[cluster] = _Kernel(center, radius, empty_seps, empty_valid, no_side)
        return Proxy.exact(i, obstacle, support, kernel, shrink)

    def _exact_spheres(self, clusters: list[frozenset[int]]) -> None:
        """The proxies of the isolated spheres among ``clusters``, made at once.

        They are what :meth:`_proxy` makes of them one by one (:meth:`_exact_proxy`:
        the same values, kernel records and cache entries), for the spheres that no
        retained cache entry stands for (those take the cached path: a sphere of the
        same value).
        """
        t = self.table
        if not _BATCH_EXACT_SPHERES or (t.uniform_kind != SPHERE and not t.is_sphere.any()):
            return
        reuse = self.reuse
        reduced, radii, is_sphere = t.shrink, t.sphere_radius, t.is_sphere
        cache = self._cache
        picked: list[tuple[frozenset[int], int, float]] = []
        for c in clusters:
            if len(c) != 1 or (c, False) in cache:
                continue
            (i,) = c
            s = reduced.item(i)
            if not is_sphere[i] or (s and radii.item(i) <= s):
                continue  # a box, ...; or a sphere reduced to nothing: the search
            if reuse is not None and self._cached_sphere(reuse, c, i, s):
                continue  # the same sphere: the cached proxy (:meth:`_build_proxy`)
            picked.append((c, i, s))
        if len(picked) < 2:
            return
        idx = np.array([i for _, i, _ in picked])
        shrink = np.array([s for _, _, s in picked])
        centers = t.centers[idx]
        centers.setflags(write=False)
        radius = np.minimum(self.params.kernel_radius_m, 0.5 * np.maximum(radii[idx] - shrink, 0.0))
        kernels = centers[:, None, :] + np.maximum(radius, 1e-9)[:, None, None] * _SIMPLEX[self.dim]
        obstacles = [t.obstacles[i].deflated(s) if s else t.obstacles[i] for _, i, s in picked]
        proxies = Proxy.exact_many(
            idx.tolist(),
            obstacles,
            t.support[idx] - shrink[:, None],  # the directions are unit vectors
            kernels,
            t.velocities[idx],
            shrink.tolist(),
        )
        empty_seps, empty_valid, no_side = _EMPTY[self.dim]
        rows = zip(picked, proxies, radius.tolist(), strict=True)
        for k, ((c, i, s), proxy, r) in enumerate(rows):
            kernel = _Kernel(centers[k], r, empty_seps, empty_valid, no_side)
            self._kernels[c] = kernel
            cache[(c, False)] = proxy
            if reuse is not None:
                reuse.misses += 1
                keys = partial(_member_keys, t, [i])
                reuse.store(c, False, CachedProxy(keys, (s,), proxy, kernel))

    def _cached_sphere(self, reuse: ProxyCache, c: frozenset[int], i: int, s: float) -> bool:
        """Whether a retained entry stands for the isolated sphere ``i`` (reduced by ``s``):
        :meth:`ProxyCache.lookup`, after a test without value keys that an exact entry
        at another centre (a moved sphere) fails."""
        entry = reuse.retained(c, False, (s,))
        if entry is None:
            return False
        old = entry.proxy
        if old is not None and old.is_exact:
            if old.reference_point.tobytes() != self.table.centers[i].tobytes():
                return False
        return reuse.lookup(c, False, partial(_member_keys, self.table, [i]), (s,)) is not None

    def _sphere_proxy(
        self,
        members: np.ndarray,
        ordered: list[int],
        shrink: tuple[float, ...],
        cluster: frozenset[int],
        restricted: bool,
    ) -> Proxy | None:
        """:meth:`_fresh_proxy` of a cluster of spheres in one compiled call.

        :meth:`_select_sphere_kernel`, :meth:`_sphere_star_hull` and the safety net's
        cheap test (:meth:`_separated`) with their compiled steps, run together by
        :func:`~swqp.starworld._sphere_search.sphere_cluster_proxy`, which also
        derives what :meth:`Proxy.star_hull` would: the same kernel record and proxy
        (:data:`_FUSED_SPHERE_PROXY` False: those calls one by one).
        """
        t = self.table
        mem, prev_side = self._remembered(cluster)
        (with_frame, origin, axis, perps, pref, has_pref, tool, has_tool, scalars, directions,
         simplex, simplex_support, no_vector) = self._sphere_constants()  # fmt: skip
        prev = None if mem is None else mem.center
        (found, center, radius, seps, valid, side, K, A, b, ref, base_b, ball_radius, separated,
         velocities, moving, mixed, slack) = _sphere_search.sphere_cluster_proxy(
            members, t.centers, t.sphere_radius, t.radii, t.shrink, t.outside, t.inside,
            t.excluded, t.support, t.velocities, directions, simplex, simplex_support,
            no_vector if prev is None else prev, prev is not None,
            no_vector if prev_side is None else prev_side, prev_side is not None,
            with_frame and not restricted, origin, axis, perps, pref, has_pref, tool, has_tool,
            _PUSHES, _E0, scalars,
        )  # fmt: skip
        if not found:
            return None
        self._kernels[cluster] = _Kernel(center, radius, seps, valid, side)
        proxy = Proxy.from_pieces(
            tuple(ordered),
            A,
            b,
            base_b,
            K,
            ref,
            ball_radius,
            velocities,
            moving,
            mixed,
            shrink,
            slack,
        )
        if not separated:  # the full test of the safety net (_fresh_proxy)
            free = ~self._inside[members].any(axis=0)
            if proxy.contains(self.excluded[free]).any():
                return None
        return proxy

    def _sphere_constants(self) -> tuple:
        """The arguments of :meth:`_sphere_proxy` that are the same for every cluster of
        the build: whether there is a robot-goal frame, its origin, axis and side
        directions, the preferred side and the tool (each with whether it is given),
        the scalars of the search, the directions, the unit simplex and its support
        values and the stand-in of an absent vector."""
        if self._sphere_args is None:
            p = self.params
            no_vector = _sphere_search.NO_VECTOR[self.dim]
            frame = self._axis_frame()
            if frame is None:
                origin = axis = no_vector
                perps, seg_len = _sphere_search.NO_PERPS[self.dim], 0.0
            else:
                origin, axis = frame
                perps = self._perpendiculars(axis)
                seg_len = self._segment_length()
            pref = p.preferred_side
            tol, face_margin = _sphere_search.GROWTH_BOUNDS
            scalars = np.array(
                [
                    tol, face_margin, seg_len, p.kernel_radius_m, p.min_kernel_radius_m,
                    p.axis_clearance, p.axis_weight, p.side_weight, _K_PAD,
                    math.cos(self.dirs.covering_angle),
                ],
                dtype=float,
            )  # fmt: skip
            self._sphere_args = (
                frame is not None,
                origin,
                axis,
                perps,
                no_vector if pref is None else np.asarray(pref, dtype=float),
                pref is not None,
                no_vector if self.tool is None else self.tool,
                self.tool is not None,
                scalars,
                self.dirs.directions,
                _SIMPLEX[self.dim],
                _simplex_support(self.dirs, self.dim),
                no_vector,
            )
        return self._sphere_args

    def _separated(self, proxy: Proxy, kernel: _Kernel, free: np.ndarray) -> bool:
        """True if every piece's own separating face puts each ``free`` point strictly outside.

        A cheap sufficient test of the safety net (one face per piece and point instead
        of all of them); ``False`` only means that the full containment test decides.
        """
        pieces = proxy.pieces
        q = self.excluded.shape[0]
        if pieces is None or kernel.valid.shape != (len(proxy.members), q):
            return False
        A, b = pieces
        if _COMPILED_SEARCH:
            return _bk.points_separated(A, b, self.excluded, free, kernel.valid)
        x = self.excluded[free]
        excess = np.einsum("pqn,qn->pq", A[:, -q:][:, free], x) - b[:, -q:][:, free]
        # 1e-12 m: far above the rounding of Proxy.distance, far below the certificates'
        # clearance of the separating faces (>= the polar tolerance, 1e-9 m)
        return bool(((excess > 1e-12) & kernel.valid[:, free]).all())

    def _star_hull(self, members: np.ndarray, kernel: _Kernel) -> Proxy:
        t = self.table
        dim = self.dim
        base = self.dirs.directions
        K = kernel_points(kernel.center, kernel.radius)
        if t.uniform_kind in (BOX, ELLIPSOID):
            return self._convex_star_hull(members, kernel, K)
        kinds = t.kind[members]
        if self.params.sphere_path and bool(np.all(kinds == SPHERE)):
            return self._sphere_star_hull(members, kernel, K)
        if bool(np.all((kinds == BOX) | (kinds == ELLIPSOID))):
            return self._convex_star_hull(members, kernel, K)
        # per piece: body axes (boxes get their own faces), the cap toward the kernel
        # and one separating face per excluded point (the kernel certificates)
        axes = np.transpose(t.frame[members], (0, 2, 1))  # rows: body axes of boxes, ellipsoids
        other = (t.kind[members] == OTHER).nonzero()[0]
        if other.size:
            axes = axes.copy()
            for row in other.tolist():
                rot = getattr(t.obstacles[int(members[row])], "rotation", None)
                if rot is not None and np.shape(rot) == (dim, dim):
                    axes[row] = np.asarray(rot, dtype=float).T
        A, nk = self._piece_faces(members, kernel, axes)
        extra = A[:, base.shape[0] :]  # (P, E, n)
        h_extra = np.empty(extra.shape[:2])
        sph = t.is_sphere[members]
        if sph.any():
            idx = members[sph]
            h_extra[sph] = (
                np.einsum("pen,pn->pe", extra[sph], t.centers[idx]) + t.sphere_radius[idx][:, None]
            )
        if not sph.all():
            h_extra[~sph] = t.support_many(members[~sph], extra[~sph])
        shrink = t.shrink[members][:, None]
        # b = max(h_O - shrink, max_k a.k): the support values of CH(O_i ∪ K) (hull.py);
        # the kernel term is padded by 1e-12 m so that K is inside despite rounding
        b_base = np.maximum(t.support[members] - shrink, _max_last(base @ K.T)[None, :] + _K_PAD)
        b_extra = np.maximum(h_extra - shrink, _max_last(extra @ K.T) + _K_PAD)
        b = np.concatenate([b_base, b_extra], axis=1)
        return self._hull_proxy(members, kernel, K, A, b, nk, t.shrink[members])

    def _piece_faces(
        self, members: np.ndarray, kernel: _Kernel, axes: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(P, F, n) face normals of the pieces and (P,) member-centre-to-kernel distances.

        Per piece: the shared directions, the body axes ``axes`` ((P, n, n) or (n, n)
        rows) and their opposites, the tip toward the kernel, one separating face per
        excluded point (the kernel certificates; a shared direction where invalid).
        """
        dim = self.dim
        base = self.dirs.directions
        N = base.shape[0]
        q = kernel.separators.shape[1]
        to_kernel = kernel.center - self.table.centers[members]  # (P, n)
        nk = _row_norm(to_kernel)
        A = np.empty((members.size, N + 2 * dim + 1 + q, dim))
        A[:, :N] = base
        A[:, N : N + dim] = axes
        np.negative(A[:, N : N + dim], out=A[:, N + dim : N + 2 * dim])
        far = nk > 1e-12
        A[:, N + 2 * dim] = np.where(
            far[:, None], to_kernel / np.where(far, nk, 1.0)[:, None], base[0]
        )
        A[:, N + 2 * dim + 1 :] = np.where(kernel.valid[..., None], kernel.separators, base[0])
        return A, nk

    def _convex_star_hull(self, members: np.ndarray, kernel: _Kernel, K: np.ndarray) -> Proxy:
        """:meth:`_star_hull` for a cluster of boxes and ellipsoids (same faces and offsets).

        The same arithmetic as the general case without its per-kind masks, the faces
        written into preallocated arrays: shared directions, body axes and opposites,
        the tip toward the kernel, one separating face per excluded point.
        """
        t = self.table
        if _COMPILED_SEARCH:
            A, b, nk = _bk.hull_faces(
                self.dirs.directions, t.support, t.shrink, t.kind, t.centers, t.frame, t.size,
                members, kernel.center, K, kernel.separators, kernel.valid, _K_PAD,
            )  # fmt: skip
            return self._hull_proxy(members, kernel, K, A, b, nk, t.shrink[members])
        base = self.dirs.directions
        N = base.shape[0]
        # rows of the body axes: the frames' columns
        A, nk = self._piece_faces(members, kernel, np.transpose(t.frame[members], (0, 2, 1)))
        extra = A[:, N:]
        h_extra = t.support_many(members, extra)
        shrink = t.shrink[members]
        b = np.empty(A.shape[:2])
        # b = max(h_O - shrink, max_k a.k), as in _star_hull
        k_base = _max_last(base @ K.T) + _K_PAD
        np.maximum(t.support[members] - shrink[:, None], k_base, out=b[:, :N])
        k_extra = _max_last(extra @ K.T) + _K_PAD
        np.maximum(h_extra - shrink[:, None], k_extra, out=b[:, N:])
        return self._hull_proxy(members, kernel, K, A, b, nk, shrink)

    def _sphere_star_hull(self, members: np.ndarray, kernel: _Kernel, K: np.ndarray) -> Proxy:
        """:meth:`_star_hull` for a cluster of spheres (same faces and offsets).

        The faces are written into one preallocated (P, F, n) array: shared
        directions, body axes and opposites, the tip toward the kernel, one
        separating face per excluded point.
        """
        t = self.table
        dim = self.dim
        if _COMPILED_SEARCH:
            A, b, nk = _sphere_search.sphere_hull_faces(
                self.dirs.directions, t.support, t.shrink, t.sphere_radius, t.centers,
                members, kernel.center, kernel.radius,
                _simplex_support(self.dirs, dim), K, kernel.separators, kernel.valid, _K_PAD,
            )  # fmt: skip
            return self._hull_proxy(members, kernel, K, A, b, nk, t.shrink[members])
        base = self.dirs.directions
        N = base.shape[0]
        centers = t.centers[members]
        A, nk = self._piece_faces(members, kernel, _EYE[dim])
        extra = A[:, N:]
        shrink = t.shrink[members]
        b = np.empty(A.shape[:2])
        # support of K on the shared directions: a.c + rho max_k a.s_k (s: unit simplex);
        # its rounding (~1e-16 m) is covered by the padding _K_PAD
        k_base = base @ kernel.center + kernel.radius * _simplex_support(self.dirs, dim)
        np.maximum(t.support[members] - shrink[:, None], k_base + _K_PAD, out=b[:, :N])
        h_extra = (
            np.einsum("pen,pn->pe", extra, centers) + (t.sphere_radius[members] - shrink)[:, None]
        )
        np.maximum(h_extra, _max_last(extra @ K.T) + _K_PAD, out=b[:, N:])
        return self._hull_proxy(members, kernel, K, A, b, nk, shrink)

    def _hull_proxy(
        self,
        members: np.ndarray,
        kernel: _Kernel,
        K: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        nk: np.ndarray,
        shrink: np.ndarray,
    ) -> Proxy:
        """The proxy of the pieces ``{y : A_i y <= b_i}`` that the ``_star_hull`` paths made.

        ``nk`` (P,): distances from the members' centres to the kernel centre, m; the
        exact pieces lie within ``max_i (nk_i + R_i) + rho`` of it (R_i the bounding
        radius of member i, rho the kernel radius). ``shrink`` (P,): the members'
        inflation reductions, m.
        """
        t = self.table
        exact_radius = max(kernel.radius, float((nk + t.radii[members] + kernel.radius).max()))
        return Proxy.star_hull(
            members=tuple(members.tolist()),
            A=A,
            b=b,
            base_count=self.dirs.size,
            kernel=K,
            member_velocities=t.velocities[members],
            shrink=tuple(shrink.tolist()),
            exact_radius=exact_radius,
            dirs=self.dirs,
        )

    # ---------------------------------------------------------- kernel selection
    def _member_depth(self, members: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(P, m) signed distance of points to the represented (reduced) members.

        Exact for spheres; for other shapes the signed distance of the support
        polytope on the shared directions, ``max_j (a_j.y - h(a_j))``, which is never
        larger than the exact one. It only places and scores candidate kernels (the
        certificates use the exact shapes), and costs no closest-point search.
        """
        t = self.table
        if self._without_balls(members):  # no masks: the polytope depth of all members
            if _COMPILED_SEARCH:
                a = self.dirs.directions
                return _bk.polytope_depth(a, t.support, t.shrink, members, points)
            return (
                _polytope_depth(points @ self.dirs.directions.T, t.support[members])
                + t.shrink[members][:, None]
            )
        sph = t.is_sphere[members]
        out = np.empty((members.size, points.shape[0]))
        if sph.any():
            idx = members[sph]
            diff = points[None, :, :] - t.centers[idx][:, None, :]
            dist = np.sqrt(np.einsum("kmn,kmn->km", diff, diff))
            out[sph] = dist - t.sphere_radius[idx][:, None]
        if not sph.all():
            gen = members[~sph]
            excess = (points @ self.dirs.directions.T)[None, :, :] - t.support[gen][:, None, :]
            out[~sph] = excess.max(axis=2)
        return out + t.shrink[members][:, None]

    def _deepest_point(self, members: np.ndarray, y: np.ndarray, depth: float) -> np.ndarray:
        """Averaged projections of y onto the members eroded by ``depth`` (12 steps at most).

        Each step moves y by the mean of ``(d_i + depth) n_i`` over the members i with
        ``d_i + depth > 0``, d_i and n_i the depth (:meth:`_member_depth`) and normal
        (:meth:`_member_normals`) of member i at y, computed together here.
        """
        t = self.table
        a = self.dirs.directions
        shrink = t.shrink[members]
        if self._without_balls(members):
            return _polytope_deepest_point(a, t.support[members] - shrink[:, None], y, depth)
        sph = t.is_sphere[members]
        gen = ~sph
        any_sph, all_sph = bool(sph.any()), not gen.any()
        if not all_sph:
            s_gen = t.support[members[gen]] - shrink[gen][:, None]  # (G, D)
            rows = np.arange(s_gen.shape[0])
        if any_sph:
            c_sph = t.centers[members[sph]]
            r_sph = t.sphere_radius[members[sph]] - shrink[sph]
        e0 = np.eye(self.dim)[0]
        depth_all = np.empty(members.size)
        normal_all = np.empty((members.size, self.dim))
        for _ in range(12):
            if not all_sph:
                excess = a @ y - s_gen
                face = excess.argmax(axis=1)
                d_gen, n_gen = excess[rows, face], a[face]
            if any_sph:
                diff = y - c_sph
                dist = np.sqrt(np.einsum("kn,kn->k", diff, diff))
                d_sph = dist - r_sph
                n_sph = np.where(
                    (dist > 1e-15)[:, None], diff / np.where(dist > 1e-15, dist, 1.0)[:, None], e0
                )
            if not any_sph:
                dep, nrm = d_gen, n_gen
            else:
                dep, nrm = depth_all, normal_all
                dep[sph], nrm[sph] = d_sph, n_sph
                if not all_sph:
                    dep[gen], nrm[gen] = d_gen, n_gen
            viol = dep + depth > 0.0
            if not viol.any():
                break
            steps = (dep[viol] + depth)[:, None] * nrm[viol]
            y = y - np.add.reduce(steps, axis=0) / steps.shape[0]
        return y

    def _axis_frame(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self._frame is False:
            self._frame = self._make_axis_frame()
        return self._frame  # type: ignore[return-value]

    def _make_axis_frame(self) -> tuple[np.ndarray, np.ndarray] | None:
        if self.ee is None or self.goal is None:
            return None
        a = self.goal - self.ee
        length = math.sqrt(a.dot(a))  # np.linalg.norm(a): the root of a.dot(a)
        self._seg_len = length  # _segment_length
        if length < 1e-9:
            return None
        return self.ee, a / length

    def _perpendiculars(self, axis: np.ndarray) -> np.ndarray:
        if self._perps is not None:
            return self._perps  # one robot-goal axis per build
        if self.dim == 2:
            e = np.array([-axis[1], axis[0]])
            self._perps = np.stack([e, -e])
        else:
            # e1 = axis x (the basis vector of its smallest component), e2 = axis x e1
            ax, ay, az = axis.tolist()
            sx, sy, sz = abs(ax), abs(ay), abs(az)
            if sx <= sy and sx <= sz:  # the first smallest, as argmin
                e1 = np.array([0.0, az, -ay])
            elif sy <= sz:
                e1 = np.array([-az, 0.0, ax])
            else:
                e1 = np.array([ay, -ax, 0.0])
            norm = math.sqrt(e1.dot(e1))  # numpy's dot (BLAS), as e1 @ e1
            if _COMPILED_SEARCH:  # the rest in one call (a few numpy calls cost more)
                self._perps = _bk.ring_perpendiculars(axis, e1, norm, _RING_COS_1D, _RING_SIN_1D)
                return self._perps
            e1 /= norm
            x1, y1, z1 = e1.tolist()
            e2 = np.array([ay * z1 - az * y1, az * x1 - ax * z1, ax * y1 - ay * x1])
            self._perps = _RING_COS * e1 + _RING_SIN * e2
        return self._perps

    def _lens_points(self, members: np.ndarray) -> np.ndarray:
        """(k, n) points between intersecting members: middle of the overlap on the centre line."""
        t = self.table
        if members.size < 2:
            return np.zeros((0, self.dim))
        a, b = _pairs_of(members.size)
        i, j = members[a], members[b]
        d = t.centers[j] - t.centers[i]
        nd = _row_norm(d)
        e = d / np.where(nd > 1e-12, nd, 1.0)[:, None]
        # along the centre line from c_i: O_i reaches h_i(e) and O_j starts at -h_j(-e)
        if self._without_balls(members):  # no masks
            h = t.support_rows(np.concatenate([i, j]), np.concatenate([e, -e]))
            far_i = h[: i.size] - t.shrink[i]
            near_j = -h[i.size :] + t.shrink[j]
            keep = (near_j <= far_i) & (nd > 1e-12)
            base = t.centers[i] - np.einsum("kn,kn->k", e, t.centers[i])[:, None] * e
            pts = base + (0.5 * (far_i + near_j))[:, None] * e
            if keep.all():
                return pts
            return np.concatenate([pts[keep], t.centers[i[nd <= 1e-12]]])
        far_i = np.empty(i.size)
        near_j = np.empty(i.size)
        both = t.is_sphere[i] & t.is_sphere[j]
        far_i[both] = np.einsum("kn,kn->k", e[both], t.centers[i[both]]) + t.sphere_radius[i[both]]
        near_j[both] = np.einsum("kn,kn->k", e[both], t.centers[j[both]]) - t.sphere_radius[j[both]]
        if not both.all():
            gen = ~both
            eg = e[gen]
            h = t.support_rows(np.concatenate([i[gen], j[gen]]), np.concatenate([eg, -eg]))
            far_i[gen] = h[: eg.shape[0]]
            near_j[gen] = -h[eg.shape[0] :]
        far_i -= t.shrink[i]
        near_j += t.shrink[j]
        keep = (near_j <= far_i) & (nd > 1e-12)
        base = t.centers[i] - np.einsum("kn,kn->k", e, t.centers[i])[:, None] * e
        pts = base + (0.5 * (far_i + near_j))[:, None] * e
        return np.concatenate([pts[keep], t.centers[i[nd <= 1e-12]]])

    def _ray_depth_exit(
        self, members: np.ndarray, origin: np.ndarray, dirs: np.ndarray, depth: float
    ) -> np.ndarray:
        """(d,) s >= 0 with origin + s e about ``depth`` inside every member.

        Exact for spheres; for other shapes the exit of the members' support
        polytopes on the shared directions (an outer bound). The result only places
        candidate kernels, which are certified afterwards.
        """
        t = self.table
        s_max = np.full(dirs.shape[0], np.inf)
        gen = members
        if not self._without_balls(members):
            sph = t.is_sphere[members]
            if sph.any():
                idx = members[sph]
                r = t.sphere_radius[idx] - t.shrink[idx] - depth  # (S,)
                w = t.centers[idx] - origin  # (S, n)
                proj = dirs @ w.T  # (d, S)
                disc = proj**2 - np.sum(w**2, axis=1)[None, :] + r[None, :] ** 2
                s_sph = np.where(disc >= 0.0, proj + np.sqrt(np.maximum(disc, 0.0)), 0.0)
                s_max = np.minimum(s_max, s_sph.min(axis=1))
            gen = members[~sph]
        if gen.size:
            a = self.dirs.directions
            # the tightest member per face first: min_g (s_g / ae) = (min_g s_g) / ae for
            # ae > 0, in floating point too (rounding is monotone)
            slack = np.minimum.reduce(t.support[gen] - t.shrink[gen][:, None] - depth, axis=0) - (
                a @ origin
            )
            ae = dirs @ a.T  # (d, D)
            pos = ae > 1e-12
            ratio = np.where(pos, slack[None, :] / np.where(pos, ae, 1.0), np.inf)
            s_max = np.minimum(s_max, np.minimum.reduce(ratio, axis=1))
        return np.maximum(s_max, 0.0)

    def _cluster_side(
        self,
        members: np.ndarray,
        centroid: np.ndarray,
        prev_side: np.ndarray | None,
        frame: tuple[np.ndarray, np.ndarray],
    ) -> np.ndarray:
        """Unit side of the robot-goal axis the kernel goes to (paper, Sec. V)."""
        t = self.table
        origin, axis = frame
        perps = self._perpendiculars(axis)
        kept = _kept_side(prev_side, axis)
        if kept is not None:
            return kept
        if _COMPILED_SEARCH and t.boxes_or_ellipsoids(members):
            pref = self.params.preferred_side
            zero = _ZEROS[perps.shape[0]]
            w = _bk.cluster_side(
                t.kind, t.centers, t.frame, t.size, t.shrink, members, perps, origin, axis,
                centroid, zero if pref is None else 1e-6 * (perps @ np.asarray(pref, dtype=float)),
                zero if self.tool is None else perps @ self.tool,
            )  # fmt: skip
            return perps[w]
        # how far the cluster reaches to each side of the axis: the kernel goes to
        # the far side, so that the robot takes the short detour
        foot = origin + axis * float((centroid - origin) @ axis)
        if self._without_balls(members):  # no masks
            if t.uniform_kind in (BOX, ELLIPSOID):
                h_side = self._side_support(perps)[members]
            else:
                h_side = t.support_many(
                    members, np.broadcast_to(perps, (members.size,) + perps.shape)
                )
            extent = np.maximum.reduce(h_side - t.shrink[members][:, None], axis=0) - perps @ foot
            return self._best_side(perps, extent)
        centers = t.centers[members]
        sph = t.is_sphere[members]
        h_side = np.empty((members.size, perps.shape[0]))
        h_side[sph] = centers[sph] @ perps.T + t.sphere_radius[members[sph]][:, None]
        if not sph.all():
            gen = members[~sph]
            h_side[~sph] = t.support_many(gen, np.broadcast_to(perps, (gen.size,) + perps.shape))
        extent = (h_side - t.shrink[members][:, None]).max(axis=0) - perps @ foot
        return self._best_side(perps, extent)

    def _side_support(self, perps: np.ndarray) -> np.ndarray:
        """(N, s) support values of every obstacle on the side directions ``perps`` (s, n).

        One batch per build for a table of boxes or of ellipsoids (the robot-goal axis,
        hence ``perps``, is that of the build): the values
        :meth:`ObstacleTable.support_many` gives for any subset.
        """
        if self._side_h is None:
            t = self.table
            every = np.arange(len(t))
            self._side_h = t.support_many(
                every, np.broadcast_to(perps, (every.size,) + perps.shape)
            )
        return self._side_h

    def _best_side(self, perps: np.ndarray, extent: np.ndarray) -> np.ndarray:
        """The side of ``perps`` with the largest reach ``extent``, biased by the tool.

        Score ``reach(s) - s . tool`` (:meth:`StarWorld.build`), then the
        ``preferred_side`` tie-break and a deterministic one (the first side).
        """
        pref = self.params.preferred_side
        if pref is not None:
            extent = extent + 1e-6 * (perps @ np.asarray(pref, dtype=float))
        if self.tool is not None:
            extent = extent - perps @ self.tool
        return perps[int((extent - 1e-9 * np.arange(perps.shape[0])).argmax())]

    def _kernel_radii(
        self, members: np.ndarray, cand: np.ndarray, with_directions: bool
    ) -> tuple[np.ndarray, np.ndarray, object]:
        """Certified radii rho (c,), member depths (P, c) and the shadow certificates.

        Clusters without balls use :func:`~swqp.starworld.kernel.capped_clearance`: the
        same radii, with the walks made only where they can limit a radius and the
        certificates made for the chosen candidate only (``with_directions`` is then
        moot).
        """
        p = self.params
        rho_t = p.kernel_radius_m
        sc: object = None
        if self._without_balls(members):
            # only the clearances that can limit the radius, certificates of the winner
            clearance, sc = self._capped_clearance(members, cand)
        elif self.excluded.shape[0]:
            sc = shadow_clearance(self.table, members, self.excluded, cand, with_directions)
            clearance = sc.clearance.min(axis=(0, 1))
        else:
            clearance = np.full(cand.shape[0], np.inf)
        depth = self._member_depth(members, cand)
        worst = depth.max(axis=0)
        rho = np.minimum(rho_t, 0.5 * clearance)
        rho = np.where(worst < 0.0, np.minimum(rho, np.maximum(-worst, 0.25 * rho_t)), rho)
        return rho, depth, sc

    def _capped_clearance(
        self, members: np.ndarray, cand: np.ndarray
    ) -> tuple[np.ndarray, CappedClearance | None]:
        """(c,) clearances of :func:`~swqp.starworld.kernel.capped_clearance` of a cluster
        without balls, and the certificates' source (``inf`` and None without points)."""
        if not self.excluded.shape[0]:
            return np.full(cand.shape[0], np.inf), None
        sc = capped_clearance(self.table, members, cand, self.params.kernel_radius_m)
        return sc.clearance, sc

    def _kernel_at(
        self, members: np.ndarray, cand: np.ndarray, w: int, rho: np.ndarray, sc: object
    ) -> _Kernel:
        q = self.excluded.shape[0]
        if sc is None:
            seps = np.zeros((members.size, q, self.dim))
            valid = np.zeros((members.size, q), dtype=bool)
        elif isinstance(sc, CappedClearance):
            seps = -sc.direction(w)
            valid = sc.valid
        else:
            seps = -sc.direction[:, :, w, :]  # type: ignore[attr-defined]
            valid = sc.valid  # type: ignore[attr-defined]
        return _Kernel(cand[w].copy(), float(rho[w]), seps, valid, np.zeros(self.dim))

    def _select_kernel(
        self, members: np.ndarray, cluster: frozenset[int], restricted: bool
    ) -> _Kernel | None:
        """Candidate search of DESIGN 3.1, scored; the winner's ball is certified.

        A remembered kernel centre that is still admissible is kept without a search
        (it would win any search: temporal coherence). When the first candidate, the
        common point, would score 0 it is returned without scoring the others
        (:meth:`_common_kernel`).
        """
        p = self.params
        t = self.table
        centers = t.centers[members]
        centroid = np.add.reduce(centers, axis=0) / centers.shape[0]  # the mean, cheaper
        rho_t = p.kernel_radius_m
        mem, prev_side = self._remembered(cluster)
        frame = self._axis_frame()
        if p.sphere_path and self.excluded.shape[0] and t.is_sphere[members].all():
            return self._select_sphere_kernel(members, centroid, mem, prev_side, frame, restricted)
        side = None
        if frame is not None and not restricted:
            side = self._cluster_side(members, centroid, prev_side, frame)
        side_vec = side if side is not None else np.zeros(self.dim)

        if mem is not None and mem.center is not None:
            prev = mem.center[None, :]
            rho, _, sc = self._kernel_radii(members, prev, True)
            if rho[0] >= p.min_kernel_radius_m:
                kernel = self._kernel_at(members, prev, 0, rho, sc)
                kernel.side = side_vec
                return kernel

        radius_c = float((_row_norm(centers - centroid) + t.radii[members]).max())
        # clusters of support polytopes: the compiled steps (_build_kernels)
        compiled = _COMPILED_SEARCH and self._without_balls(members)
        depth_c: float | None = None
        if compiled and t.boxes_or_ellipsoids(members):
            common, lens, depth_c = _bk.common_point(
                self.dirs.directions, t.support, t.shrink, t.kind, t.centers, t.frame, t.size,
                members, centroid, rho_t,
            )  # fmt: skip
        else:
            lens = self._lens_points(members)
            # deepest common point: averaged projections onto the members eroded by rho_t
            y = np.add.reduce(lens, axis=0) / lens.shape[0] if lens.size else centroid.copy()
            common = self._deepest_point(members, y, rho_t) if members.size > 1 else y

        side_dirs = _NO_ROWS[self.dim]
        if side is not None:
            if depth_c is None:
                depth_c = float(self._member_depth(members, common[None, :]).max())
            kernel = self._common_kernel(members, common, side, frame, radius_c, depth_c)  # type: ignore[arg-type]
            if kernel is not None:
                kernel.side = side_vec
                return kernel
            # pushes inside the common intersection, then outside it (hull growth)
            side_dirs = np.concatenate([side[None, :], self._perpendiculars(frame[1])])  # type: ignore[index]
        if compiled:
            cand, depth = _bk.candidates(
                self.dirs.directions, t.support, t.shrink, t.centers, t.radii, members, common,
                lens, side_dirs, _PUSH_STEPS, radius_c, 0.0 if depth_c is None else depth_c,
                rho_t, p.min_kernel_radius_m,
            )  # fmt: skip
            clearance, sc = self._capped_clearance(members, cand)
            origin, axis = frame if frame is not None else (common, common)
            w, rho = _bk.score(
                cand, depth, clearance, common, origin, axis, side_vec, side is not None,
                self._segment_length() if side is not None else 0.0, radius_c, rho_t,
                p.min_kernel_radius_m, p.axis_clearance, p.axis_weight, p.side_weight,
            )  # fmt: skip
            if w < 0:
                return None
            kernel = self._kernel_at(members, cand, w, rho, sc)
            kernel.side = side_vec
            return kernel
        cands = [common[None, :], lens, centers]
        if side is not None:
            assert depth_c is not None
            if depth_c < -p.min_kernel_radius_m:
                reach = self._ray_depth_exit(members, common, side_dirs, rho_t)
                cands.append(common + 0.85 * reach[:, None] * side_dirs)
            cands.append(common + _PUSHES * radius_c * side)
            cands.append(centers + 0.5 * t.radii[members][:, None] * side)
        cand = np.concatenate(cands)

        # certification: clearance from every (member, excluded point) shadow
        rho, depth, sc = self._kernel_radii(members, cand, True)
        ok = rho >= p.min_kernel_radius_m
        if not ok.any():
            return None
        cost = np.add.reduce(np.maximum(depth + rho[None, :], 0.0), axis=0)  # hull growth, m
        if side is not None:
            origin, axis = frame  # type: ignore[misc]
            rel = cand - origin
            along_raw = rel @ axis
            along = np.minimum(np.maximum(along_raw, 0.0), self._segment_length())  # np.clip
            d_axis = _row_norm(rel - along[:, None] * axis)
            off = max(p.axis_clearance * radius_c, 1e-9)
            cost += p.axis_weight * radius_c * np.maximum(0.0, 1.0 - d_axis / off)
            lateral = rel - along_raw[:, None] * axis
            cost += p.side_weight * np.maximum(0.0, -(lateral @ side))
        cost += 1e-6 * _row_norm(cand - common)  # deterministic tie-break
        cost = np.where(ok, cost, np.inf)
        w = int(cost.argmin())
        kernel = self._kernel_at(members, cand, w, rho, sc)
        kernel.side = side_vec
        return kernel

    def _remembered(self, cluster: frozenset[int]) -> tuple[KernelMemory | None, np.ndarray | None]:
        """The memory of ``cluster`` and the side it remembers: its own, else that of
        the remembered cluster sharing most members with it (or ``None``)."""
        mem = self.memory.get(cluster)
        if mem is not None:
            return mem, mem.side
        prev_side = None
        best_overlap = 0
        for key, value in self.memory.items():
            overlap = len(key & cluster)
            if overlap > best_overlap:
                best_overlap, prev_side = overlap, value.side
        return None, prev_side

    def _common_kernel(
        self,
        members: np.ndarray,
        common: np.ndarray,
        side: np.ndarray,
        frame: tuple[np.ndarray, np.ndarray],
        radius_c: float,
        depth_c: float,
    ) -> _Kernel | None:
        """The kernel of :meth:`_select_kernel`'s search when its first candidate wins, or ``None``.

        Every score of the search is >= 0 (non-negative weights), and the first
        candidate, the common point, scores exactly 0 when it is deeper than the
        largest kernel radius in every member (``depth_c``: its member depth, m; no
        hull growth, and its radius is not limited by the depth), at least the axis
        clearance away from the robot-goal segment and not on the wrong side (the
        tie-break is its distance to itself): the search then picks it (the first of
        equal scores), with the radius and certificates it would compute (per
        candidate, see :func:`~swqp.starworld.kernel.capped_clearance`). The tests
        keep a margin of :data:`_WIN_MARGIN` over the search's rounding; clusters
        with balls and other cases are left to the search.
        """
        p = self.params
        if (
            not depth_c < -(p.kernel_radius_m + _WIN_MARGIN)
            or not 0.0 <= p.axis_weight < np.inf
            or not 0.0 <= p.side_weight < np.inf
            or not self._without_balls(members)
        ):
            return None
        origin, axis = frame
        rel = common - origin
        along_raw = float(rel @ axis)
        along = min(max(along_raw, 0.0), self._segment_length())
        off = max(p.axis_clearance * radius_c, 1e-9)
        gap = rel - along * axis
        if not float(np.sqrt(gap @ gap)) > off + _WIN_MARGIN:
            return None  # an axis penalty
        if not float((rel - along_raw * axis) @ side) > _WIN_MARGIN:
            return None  # a side penalty
        # the radius of _kernel_radii: min(cap, clearance / 2), which the depth (below
        # -cap) does not limit
        cand = common[None, :]
        clearance, sc = self._capped_clearance(members, cand)
        rho = np.minimum(p.kernel_radius_m, 0.5 * clearance)
        if not rho[0] >= p.min_kernel_radius_m:
            return None
        return self._kernel_at(members, cand, 0, rho, sc)

    def _select_sphere_kernel(
        self,
        members: np.ndarray,
        centroid: np.ndarray,
        mem: KernelMemory | None,
        prev_side: np.ndarray | None,
        frame: tuple[np.ndarray, np.ndarray] | None,
        restricted: bool,
    ) -> _Kernel | None:
        """:meth:`_select_kernel` for a cluster of spheres, in closed form throughout.

        The same side, candidates, radii, scores and certificates as the generic
        search (the member depth of a ball is exact, the shadow clearance is the
        exact distance to a circular cone, :func:`~swqp.starworld.kernel.sphere_clearance`),
        computed on arrays gathered once per cluster, with few array operations; the
        certificate directions are made for the winning candidate only.

        With :data:`swqp.starworld._sphere_search._COMPILED` the whole search is one
        compiled call (:func:`~swqp.starworld._sphere_search.sphere_kernel_search`);
        the numpy code below is its reference.
        """
        p = self.params
        t = self.table
        rho_t = p.kernel_radius_m
        if _sphere_search._COMPILED:
            dim = self.dim
            no_vector = _sphere_search.NO_VECTOR[dim]
            with_side = frame is not None and not restricted
            if frame is None:
                origin = axis = no_vector
                perps, seg_len = _sphere_search.NO_PERPS[dim], 0.0
            else:
                origin, axis = frame
                perps = self._perpendiculars(axis)
                seg_len = self._segment_length()
            prev = None if mem is None else mem.center
            pref = p.preferred_side
            tol, face_margin = _sphere_search.GROWTH_BOUNDS
            found, center, radius_k, seps, valid, side_k = _sphere_search.sphere_kernel_search(
                members,
                t.centers,
                t.sphere_radius,
                t.radii,
                t.shrink,
                t.outside,
                t.excluded,
                tol,
                face_margin,
                centroid,
                no_vector if prev is None else prev,
                prev is not None,
                no_vector if prev_side is None else prev_side,
                prev_side is not None,
                with_side,
                origin,
                axis,
                perps,
                seg_len,
                no_vector if pref is None else np.asarray(pref, dtype=float),
                pref is not None,
                no_vector if self.tool is None else self.tool,
                self.tool is not None,
                rho_t,
                p.min_kernel_radius_m,
                p.axis_clearance,
                p.axis_weight,
                p.side_weight,
                _PUSHES,
                _E0,
            )
            return _Kernel(center, radius_k, seps, valid, side_k) if found else None
        centers = t.centers[members]  # (P, n)
        radius = t.sphere_radius[members]
        shrink = t.shrink[members]
        P = members.size

        side = None
        if frame is not None and not restricted:
            side = self._sphere_side(centers, radius, shrink, centroid, prev_side, frame)
        side_vec = side if side is not None else np.zeros(self.dim)

        def depth_of(points: np.ndarray) -> np.ndarray:  # (P, m), as _member_depth
            diff = points[None, :, :] - centers[:, None, :]
            dist = np.sqrt(np.einsum("kmn,kmn->km", diff, diff))
            return (dist - radius[:, None]) + shrink[:, None]

        def radii_of(cand: np.ndarray) -> tuple[np.ndarray, np.ndarray, object]:
            sc = sphere_clearance(t, members, cand)
            depth = depth_of(cand)
            worst = np.maximum.reduce(depth, axis=0)
            rho = np.minimum(rho_t, 0.5 * sc.clearance)
            rho = np.where(worst < 0.0, np.minimum(rho, np.maximum(-worst, 0.25 * rho_t)), rho)
            return rho, depth, sc

        def kernel_at(cand: np.ndarray, w: int, rho: np.ndarray, sc: object) -> _Kernel:
            seps = -sc.direction(w)  # type: ignore[attr-defined]
            valid = sc.valid  # type: ignore[attr-defined]
            return _Kernel(cand[w].copy(), float(rho[w]), seps, valid, side_vec)

        if mem is not None and mem.center is not None:
            prev = mem.center[None, :]
            rho, _, sc = radii_of(prev)
            if rho[0] >= p.min_kernel_radius_m:
                return kernel_at(prev, 0, rho, sc)

        radius_c = float((_row_norm(centers - centroid) + t.radii[members]).max())
        # lens points (as _lens_points, closed form for balls)
        if P > 1:
            a, b = _pairs_of(P)
            ca = centers[a]
            d = centers[b] - ca
            nd = _row_norm(d)
            e = d / np.where(nd > 1e-12, nd, 1.0)[:, None]
            ec_a = np.einsum("kn,kn->k", e, ca)
            far_i = (ec_a + radius[a]) - shrink[a]
            near_j = (np.einsum("kn,kn->k", e, centers[b]) - radius[b]) + shrink[b]
            pts = (ca - ec_a[:, None] * e) + (0.5 * (far_i + near_j))[:, None] * e
            apart = nd > 1e-12
            if apart.all():
                lens = pts[near_j <= far_i]
            else:
                lens = np.concatenate([pts[(near_j <= far_i) & apart], ca[~apart]])
        else:
            lens = centers[:0]
        # deepest common point: averaged projections onto the members eroded by rho_t
        y = np.add.reduce(lens, axis=0) / lens.shape[0] if lens.size else centroid.copy()
        e0 = _E0[: self.dim]
        for _ in range(12 if P > 1 else 0):
            diff = y - centers
            dist = _row_norm(diff)
            depth = (dist - radius) + shrink
            viol = depth + rho_t > 0.0
            if not viol.any():
                break
            norm = dist[viol][:, None]
            unit = np.where(norm > 1e-15, diff[viol] / np.where(norm > 1e-15, norm, 1.0), e0)
            steps = (depth[viol] + rho_t)[:, None] * unit
            y = y - np.add.reduce(steps, axis=0) / steps.shape[0]
        common = y

        cands = [common[None, :], lens, centers]
        if side is not None:
            assert frame is not None
            dirs = np.concatenate([side[None, :], self._perpendiculars(frame[1])])
            diff = common - centers
            if float(((_row_norm(diff) - radius) + shrink).max()) < -p.min_kernel_radius_m:
                # as _ray_depth_exit: exit of common + s e from every ball eroded by rho_t
                r = radius - shrink - rho_t
                proj = dirs @ (-diff).T  # (d, P)
                disc = proj**2 - np.einsum("pn,pn->p", diff, diff)[None, :] + (r * r)[None, :]
                s_sph = np.where(disc >= 0.0, proj + np.sqrt(np.maximum(disc, 0.0)), 0.0)
                reach = np.maximum(np.minimum.reduce(s_sph, axis=1), 0.0)
                cands.append(common + 0.85 * reach[:, None] * dirs)
            cands.append(common + _PUSHES * radius_c * side)
            cands.append(centers + 0.5 * t.radii[members][:, None] * side)
        cand = np.concatenate(cands)

        rho, depth, sc = radii_of(cand)
        ok = rho >= p.min_kernel_radius_m
        if not ok.any():
            return None
        cost = np.add.reduce(np.maximum(depth + rho[None, :], 0.0), axis=0)  # hull growth, m
        rel = cand - frame[0] if frame is not None else None
        if side is not None:
            origin, axis = frame  # type: ignore[misc]
            along_raw = rel @ axis
            along = np.clip(along_raw, 0.0, self._segment_length())
            d_axis = _row_norm(rel - along[:, None] * axis)
            off = max(p.axis_clearance * radius_c, 1e-9)
            cost += p.axis_weight * radius_c * np.maximum(0.0, 1.0 - d_axis / off)
            lateral = rel - along_raw[:, None] * axis
            cost += p.side_weight * np.maximum(0.0, -(lateral @ side))
        cost += 1e-6 * _row_norm(cand - common)  # deterministic tie-break
        cost = np.where(ok, cost, np.inf)
        return kernel_at(cand, int(cost.argmin()), rho, sc)

    def _sphere_side(
        self,
        centers: np.ndarray,
        radius: np.ndarray,
        shrink: np.ndarray,
        centroid: np.ndarray,
        prev_side: np.ndarray | None,
        frame: tuple[np.ndarray, np.ndarray],
    ) -> np.ndarray:
        """:meth:`_cluster_side` for a cluster of spheres (same formulas)."""
        origin, axis = frame
        perps = self._perpendiculars(axis)
        kept = _kept_side(prev_side, axis)
        if kept is not None:
            return kept
        foot = origin + axis * float((centroid - origin) @ axis)
        h_side = centers @ perps.T + radius[:, None]
        extent = np.maximum.reduce(h_side - shrink[:, None], axis=0) - perps @ foot
        return self._best_side(perps, extent)

    def _without_balls(self, members: np.ndarray) -> bool:
        """True if no member is a :class:`~swqp.Sphere` (a one-kind table needs no array test)."""
        kind = self.table.uniform_kind
        if kind != -1:
            return kind != SPHERE
        return not self.table.is_sphere[members].any()

    def _segment_length(self) -> float:
        """|goal - end effector|, m (one robot-goal segment per build)."""
        if self._seg_len is None:
            assert self.goal is not None and self.ee is not None
            self._seg_len = float(np.linalg.norm(self.goal - self.ee))
        return self._seg_len

    def _member_normals(self, members: np.ndarray, y: np.ndarray) -> np.ndarray:
        """(k, n) outward normals of the members at the point y (n,)."""
        t = self.table
        out = np.empty((members.size, self.dim))
        sph = t.is_sphere[members]
        if sph.any():
            diff = y - t.centers[members[sph]]
            norm = _row_norm(diff)[:, None]
            unit = diff / np.where(norm > 1e-15, norm, 1.0)
            unit[norm[:, 0] <= 1e-15] = np.eye(self.dim)[0]
            out[sph] = unit
        if not sph.all():
            # the face of the support polytope that defines the depth (_member_depth)
            gen = members[~sph]
            a = self.dirs.directions
            face = (a @ y - t.support[gen]).argmax(axis=1)
            out[~sph] = a[face]
        return out


#: the compiled steps of the kernel search and the star hull (_build_kernels) for
#: clusters without balls; False: their numpy reference, here
_COMPILED_SEARCH = True
#: the kernel search and star hull of a cluster of spheres in one compiled call
#: (_Builder._sphere_proxy); False: the compiled steps one by one
_FUSED_SPHERE_PROXY = True
#: the exact proxies of a build's isolated spheres made at once (_Builder._exact_spheres);
#: False: one by one (_Builder._exact_proxy)
_BATCH_EXACT_SPHERES = True
#: zero side terms, per number of sides (2-D: 2, 3-D: 8)
_ZEROS = {k: np.zeros(k) for k in (2, 8)}
#: no side directions (a search without a side), per dimension
_NO_ROWS = {n: np.zeros((0, n)) for n in (2, 3)}
#: margin of the tests of _Builder._common_kernel over the search's rounding, m
_WIN_MARGIN = 1e-12
#: outward padding of the kernel points' support values in the hull pieces, m
_K_PAD = 1e-12
#: the 8 side directions about the robot-goal axis (3-D), cosines and sines
_RING_COS = np.cos(2 * np.pi * np.arange(8) / 8)[:, None]
_RING_SIN = np.sin(2 * np.pi * np.arange(8) / 8)[:, None]
_RING_COS_1D, _RING_SIN_1D = _RING_COS[:, 0].copy(), _RING_SIN[:, 0].copy()
for _ring in (_RING_COS_1D, _RING_SIN_1D):
    _ring.setflags(write=False)
#: certificates and side of an exact (isolated) proxy's kernel record, read-only
_EMPTY = {n: (np.zeros((1, 0, n)), np.zeros((1, 0), bool), np.zeros(n)) for n in (2, 3)}
for _arrays in _EMPTY.values():
    for _arr in _arrays:
        _arr.setflags(write=False)
#: the body axes of a ball (the first extra faces of a piece, then their opposites)
_EYE = {n: np.eye(n) for n in (2, 3)}
#: candidate kernels pushed from the common point toward the side, in cluster radii
_PUSHES = np.array([0.25, 0.5, 0.75])[:, None]
_PUSH_STEPS = np.ascontiguousarray(_PUSHES[:, 0])
#: first basis vector (the normal used at a ball's centre)
_E0 = np.array([1.0, 0.0, 0.0])
_PAIRS: dict[int, tuple[np.ndarray, np.ndarray]] = {}
#: no pairs (_Builder._candidate_pairs of fewer than two obstacles)
_NO_PAIRS = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))


_SIMPLEX_SUPPORT: dict[tuple[int, int], np.ndarray] = {}


def _member_keys(table: ObstacleTable, ordered: list[int]) -> tuple[object, ...]:
    """The value keys of the members ``ordered`` (:meth:`ObstacleTable.value_keys`)."""
    value_keys = table.value_keys()
    return tuple([value_keys[m] for m in ordered])


def _certified(
    table: ObstacleTable, excluded: np.ndarray, members: np.ndarray, entry: CachedProxy
) -> bool:
    """:meth:`_Builder._still_certified` on a table bound to ``excluded`` (:func:`_certificate`)."""
    return _certificate(table, excluded, members, entry, with_margin=False)[0]


#: safety subtracted from a reuse margin, m: covers the rounding of the bounds
_MARGIN_ROUNDING_M = 1e-9


def _certificate(
    table: ObstacleTable,
    excluded: np.ndarray,
    members: np.ndarray,
    entry: CachedProxy,
    with_margin: bool = True,
) -> tuple[bool, float]:
    """Whether a proxy stands for these excluded points, and how far they may move.

    Free points (outside every member) beyond the proxy's bounding ball are outside
    its stored polytopes without evaluating them; the others must be outside by more
    than 1e-12 m (:func:`swqp._kernels.free_point_certificate`, which also gives the
    reuse margin). Points inside some members only are certified by the shadow
    clearance of the kernel ball.

    The margin (m; 0: none) is how far every point may move and still pass: beyond
    the ball a point stays beyond while it moves less than its gap to the ball;
    inside it, ``min over pieces of max over faces (a.x - b) > 1e-12`` moves by at
    most ``max |a|`` per metre. Both bound the distance to the proxy, hence to its
    members, which it contains, so the points also stay free. Members held with
    reduced inflation (``shrink``) may reach out of the proxy: then also the signed
    distance to each (1-Lipschitz; bounded below by the gap to the member's
    bounding ball, evaluated exactly only where that gap is not positive). Points
    inside members give no margin. Without ``with_margin`` the members' distances are
    not evaluated (the margin returned is then only the proxy's).
    """
    proxy = entry.proxy
    assert proxy is not None
    if proxy.is_exact or not excluded.shape[0]:
        return True, np.inf
    inside = table.inside[members]
    some = np.logical_or.reduce(inside, axis=0)
    center, radius = proxy.bounding_ball()
    A, b = proxy.pieces  # type: ignore[misc]
    ok, margin = free_point_certificate(excluded, some, center, radius, A, b, entry.face_scale)
    if not ok:
        return False, 0.0
    if some.any():
        partial = some & ~np.logical_and.reduce(inside, axis=0)
        if partial.any():
            kernel = entry.kernel
            assert isinstance(kernel, _Kernel)
            sc = shadow_clearance(table, members, excluded[partial], kernel.center[None, :], False)
            if float(sc.clearance.min()) < 2.0 * kernel.radius:
                return False, 0.0
        return True, 0.0
    if with_margin and any(entry.shrink):
        gaps = table.ball_gap[members]
        low = gaps.min(axis=1)
        for row in (low <= 0.0).nonzero()[0]:
            low[row] = table.obstacles[proxy.members[row]]._signed_distance(excluded).min()
        margin = min(margin, float(low.min()))
    return True, margin


def _with_excluded(world: StarWorld, excluded: np.ndarray) -> StarWorld:
    """``world`` with other excluded points (``dataclasses.replace`` costs ~15 us more)."""
    copy = object.__new__(StarWorld)
    copy.__dict__.update(world.__dict__)
    object.__setattr__(copy, "excluded", excluded)
    return copy


def _simplex_support(dirs: DirectionSet, dim: int) -> np.ndarray:
    """(N,) ``max_k a_j . s_k`` over the unit regular simplex s (kernel_points), memoised."""
    key = (dim, dirs.size)  # direction_set is deterministic in (dim, size)
    hit = _SIMPLEX_SUPPORT.get(key)
    if hit is None:
        hit = (dirs.directions @ regular_simplex(dim).T).max(axis=1)
        hit.setflags(write=False)
        _SIMPLEX_SUPPORT[key] = hit
    return hit


def _polytope_depth(heights: np.ndarray, support: np.ndarray) -> np.ndarray:
    """(P, m) ``max_j (heights[m, j] - support[p, j])``: the support-polytope depth of m points.

    ``heights`` (m, D) are the points' values ``a_j . y`` on the directions and
    ``support`` (P, D) the members' support values. The (P, m, D) differences of a
    large cluster are reduced a few members at a time, in a reused buffer that stays
    in cache (the same values as one broadcast, about 25 % faster there).
    """
    P = support.shape[0]
    chunk = max(1, _DEPTH_BLOCK // max(heights.size, 1))
    if chunk >= P:
        return np.maximum.reduce(heights[None, :, :] - support[:, None, :], axis=2)
    out = np.empty((P, heights.shape[0]))
    buf = np.empty((chunk,) + heights.shape)
    for s in range(0, P, chunk):
        e = min(s + chunk, P)
        part = buf[: e - s]
        np.subtract(heights[None, :, :], support[s:e, None, :], out=part)
        np.maximum.reduce(part, axis=2, out=out[s:e])
    return out


#: elements of the (members, points, directions) block that _polytope_depth reduces at once
_DEPTH_BLOCK = 1 << 17


def _polytope_deepest_point(
    a: np.ndarray, support: np.ndarray, y: np.ndarray, depth: float
) -> np.ndarray:
    """:meth:`_Builder._deepest_point` of members that are all support polytopes (no ball).

    ``support`` (P, D) holds the reduced support values on the directions ``a`` (D, n);
    the same steps with fewer array operations (the faces of all violated members).
    """
    rows = np.arange(support.shape[0])
    for _ in range(12):
        excess = a @ y - support
        face = excess.argmax(axis=1)
        push = excess[rows, face] + depth
        viol = push > 0.0
        if not viol.any():
            break
        if viol.all():
            steps = push[:, None] * a[face]
        else:
            steps = push[viol][:, None] * a[face[viol]]
        y = y - np.add.reduce(steps, axis=0) / steps.shape[0]
    return y


def _pairs_of(count: int) -> tuple[np.ndarray, np.ndarray]:
    """``np.triu_indices(count, 1)``, memoised (read-only; it is slow for small counts)."""
    hit = _PAIRS.get(count)
    if hit is None:
        hit = np.triu_indices(count, 1)
        for arr in hit:
            arr.setflags(write=False)
        if count <= 256:
            _PAIRS[count] = hit
    return hit


def _max_last(v: np.ndarray) -> np.ndarray:
    """``v.max(axis=-1)`` for a short last axis (the n + 1 kernel points).

    One elementwise maximum per entry: a reduction over a short last axis is slow.
    """
    out = np.maximum(v[..., 0], v[..., 1])
    for k in range(2, v.shape[-1]):
        np.maximum(out, v[..., k], out=out)
    return out


def _row_norm(v: np.ndarray) -> np.ndarray:
    """(m,) Euclidean norms of the rows of (m, n) v."""
    return np.sqrt(np.einsum("mn,mn->m", v, v))


def _pieces_separated(pa: Proxy, pb: Proxy, dirs: DirectionSet) -> np.ndarray:
    """(Pa, Pb) True for the pairs of pieces that a shared direction separates."""
    s = pa.base_support[:, None, :] + pb.base_support[:, dirs.opposite][None, :, :]
    return s.min(axis=2) < -1e-9


def _proxies_intersect(
    pa: Proxy, pb: Proxy, dirs: DirectionSet, separated: np.ndarray | None = None
) -> bool:
    """Conservative: False only when the stored representations are certainly disjoint.

    ``separated``: :func:`_pieces_separated` of the pair, when the caller has it.
    """
    if separated is None:
        separated = _pieces_separated(pa, pb, dirs)
    if separated.all():
        return False
    ba, bb = pa.base_support, pb.base_support
    a_pieces = _pieces_for_lp(pa, dirs)
    b_pieces = _pieces_for_lp(pb, dirs)
    base = dirs.size
    ca, ra = pa.bounding_ball()
    cb, rb = pb.bounding_ball()
    for ia, ib in zip(*np.nonzero(~separated), strict=True):
        if _extra_axis_separates(
            (a_pieces[0][ia][base:], a_pieces[1][ia][base:]),
            ba[ia],
            float(np.sqrt(ca @ ca)) + ra,
            (b_pieces[0][ib][base:], b_pieces[1][ib][base:]),
            bb[ib],
            float(np.sqrt(cb @ cb)) + rb,
            dirs,
        ):
            continue
        A = np.vstack([a_pieces[0][ia], b_pieces[0][ib]])
        b = np.concatenate([a_pieces[1][ia], b_pieces[1][ib]]) + 1e-9
        if _common_point(A, b, 0.5 * (pa.reference_point + pb.reference_point)):
            return True  # a witness point of both pieces: intersecting, no LP needed
        res = linprog(
            np.zeros(A.shape[1]), A_ub=A, b_ub=b, bounds=[(None, None)] * A.shape[1], method="highs"
        )
        if res.status != 2:  # feasible (or undecided): report intersecting
            return True
    return False


def _support_bound(
    dirs: DirectionSet, base_b: np.ndarray, e: np.ndarray, reach: float
) -> np.ndarray:
    """(m,) upper bounds of the support of ``{y : a_j.y <= base_b_j}`` in directions e (m, n).

    Writes ``e = sum_k lam_k a_k + r`` with lam >= 0 on the n directions of a facet
    cone of the direction set (:attr:`DirectionSet.cone_inverse`); then for every y of
    the polytope with ``|y| <= reach``, ``e.y <= lam.b + |r| reach`` (weak duality,
    the residual r covers rounding). ``inf`` where no cone was found.
    """
    assert dirs.cone_inverse is not None and dirs.cone_index is not None
    count, dim = dirs.cone_inverse.shape[0], e.shape[1]
    # one matmul for all facet cones (einsum and np.all over (m, T, n) cost ~10x more)
    lam = (dirs.cone_inverse.reshape(count * dim, dim) @ e.T).reshape(count, dim, -1)
    ok = np.minimum.reduce(lam, axis=1) >= -1e-12  # (T, m)
    found = ok.any(axis=0)
    t = ok.argmax(axis=0)
    rows = np.arange(e.shape[0])
    lam_t = np.maximum(lam[t, :, rows], 0.0)  # (m, n)
    idx = dirs.cone_index[t]  # (m, n)
    resid = e - np.einsum("mk,mkn->mn", lam_t, dirs.directions[idx])
    bound = np.einsum("mk,mk->m", lam_t, base_b[idx]) + _row_norm(resid) * reach
    return np.where(found, bound, np.inf)


def _extra_axis_separates(
    a: tuple[np.ndarray, np.ndarray],
    a_base: np.ndarray,
    a_reach: float,
    b: tuple[np.ndarray, np.ndarray],
    b_base: np.ndarray,
    b_reach: float,
    dirs: DirectionSet,
) -> bool:
    """Separating-axis test of two pieces on their extra faces (axes, tip, certificates).

    For a face ``a_i.y <= c_i`` of one piece, the other piece's support in ``-a_i`` is
    bounded from its base faces (:func:`_support_bound`), or is its own offset when
    it has the face ``-a_i`` exactly (e.g. the shared axes of two spheres). The pieces
    are disjoint when ``c_i + h_other(-a_i) < 0`` for some face: a certificate, so
    True is always right; False only means undecided.
    """
    (a_rows, a_off), (b_rows, b_off) = a, b
    if a_rows.shape[0]:
        h = _support_bound(dirs, b_base, -a_rows, b_reach)
        if b_rows.shape[0]:
            same = np.all(b_rows[None, :, :] == -a_rows[:, None, :], axis=2)  # (ma, mb)
            exact = np.where(same, b_off[None, :], np.inf).min(axis=1)
            h = np.minimum(h, exact)
        if (a_off + h < -1e-9).any():
            return True
    if b_rows.shape[0]:
        h = _support_bound(dirs, a_base, -b_rows, a_reach)
        if (b_off + h < -1e-9).any():
            return True
    return False


def _common_point(A: np.ndarray, b: np.ndarray, start: np.ndarray, steps: int = 32) -> bool:
    """True if a point with ``A y <= b`` is found (over-relaxed most-violated projections).

    Each step reflects y past the most violated face by the factor ``_RELAX``
    (Agmon-Motzkin relaxation): on the thin intersections of hull pieces it finds a
    point in ~10 steps where plain projections zigzag (of 73 intersecting piece pairs
    left to this search in the benchmark scenes, 9 found in 24 plain steps, 72 in 32
    relaxed ones). A point found
    (checked on ``A y - b`` itself) proves the pieces intersect, exactly as a
    feasible LP would; ``False`` only means that the LP has to decide.
    """
    y = start.copy()
    for _ in range(steps):
        excess = A @ y - b
        j = int(excess.argmax())
        if excess[j] <= 0.0:
            return True
        y = y - (_RELAX * excess[j] + 1e-12) * A[j]  # unit rows: past that face
    return bool((A @ y - b).max() <= 0.0)


#: over-relaxation of the witness search's projections (in (1, 2): still convergent)
_RELAX = 1.8


def _test_key(p: Proxy) -> tuple[object, ...]:
    """Everything :func:`_proxies_intersect` reads of a proxy, as hashable values."""
    center, radius = p.bounding_ball()
    parts: list[object] = [p.base_support.shape, p.base_support.tobytes()]
    pieces = p.pieces
    if pieces is not None:
        parts += [pieces[0].shape, pieces[0].tobytes(), pieces[1].tobytes()]
    parts += [p.reference_point.tobytes(), center.tobytes(), radius]
    return tuple(parts)


def _pieces_for_lp(p: Proxy, dirs: DirectionSet) -> tuple[np.ndarray, np.ndarray]:
    pieces = p.pieces
    if pieces is not None:
        return pieces
    return dirs.directions[None, :, :], p.base_support


def warm_up() -> None:
    """Load (or compile, the first time on this machine) every compiled kernel of a build."""
    _bk.warm_up()
    _sphere_search.warm_up()
    _shadow_kernels.warm_up()
    _table_kernels.warm_up()


__all__ = ["KernelMemory", "StarWorld", "StarWorldParams", "StarWorldUpdater", "warm_up"]


def _kept_side(prev_side: np.ndarray | None, axis: np.ndarray) -> np.ndarray | None:
    """The previous circumvention side made perpendicular to the current robot-goal
    axis (temporal coherence), or ``None`` when there is none or it is now on the axis."""
    if prev_side is None or not np.linalg.norm(prev_side) > 0:
        return None
    ps = prev_side - axis * float(prev_side @ axis)
    nps = float(np.linalg.norm(ps))
    return ps / nps if nps > 1e-9 else None
