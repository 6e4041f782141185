r"""Algorithm 2 of Dahlin & Karayiannidis: a disjoint star world from overlapping obstacles.

:meth:`StarWorld.build` runs, for the obstacles (uninflated, grown here by the margin),
the excluded points (robot points and the goal) and the memory of earlier builds:

1. **gap-aware inflation** and **clusters** (:mod:`swqp.starworld.inflation`);
2. per cluster an **admissible kernel** (:mod:`swqp.starworld.kernel`) and the **star
   hull** (:mod:`swqp.starworld.hull`); an obstacle alone in its cluster is kept exact;
3. proxies that intersect (:mod:`swqp.starworld.merge`) are merged and rebuilt, until
   none intersect or ``max_iterations``.

Fallbacks, all reported in :attr:`StarWorld.status` (never an exception):

* a cluster with no admissible kernel (e.g. the robot in a pocket of it) is split into
  its members, with the reduced inflation where their uninflated shapes are apart, the
  rest left overlapping (``"overlap"``);
* a merge whose union has no admissible kernel, or that would close a passage wider
  than the robot, is retried with *restricted* kernels (no side preference), and left
  overlapping if the proxies still intersect.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from swqp._validation import as_points, as_vector
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.geometry.table import ShapeTable, embed_point
from swqp.starworld import inflation
from swqp.starworld._kernels import outside_pieces
from swqp.starworld.directions import DirectionSet, direction_set
from swqp.starworld.hull import Proxy, hull_offsets, star_hull_faces
from swqp.starworld.kernel import (
    Kernel,
    Memory,
    Search,
    exact_kernel,
    select_kernel,
    side_directions,
)
from swqp.starworld.merge import proxies_intersect

#: an excluded point must be this far outside a stored piece, m
OUTSIDE_M = 1e-12


@dataclass(frozen=True)
class StarWorldParams:
    """Parameters of the reshaper.

    Attributes:
        margin: safety inflation of every obstacle, m (the paper: 0.10).
        robot_cross_section_m: width of the narrowest passage the end effector uses, m;
            touching grown obstacles with at least this uninflated gap are never merged.
        gap_epsilon_m: extra clearance between the reduced shapes of such a pair, m.
        kernel_radius_m: largest radius of the kernel ball B(k, rho), m.
        min_kernel_radius_m: smallest radius of a certified kernel ball, m.
        max_iterations: cap on the re-clustering loop of Algorithm 2.
        axis_clearance: a kernel should sit this fraction of the cluster radius away
            from the robot-goal segment (near-equilibria of the field).
        axis_weight: cost of a kernel on that segment, in cluster radii.
        side_weight: cost of a kernel on the wrong side, in cluster radii.
        direction_count: size of the shared direction set (``None``: 64 in 2-D, 200 in 3-D).
        goal_room_m: goal-aware inflation: an obstacle whose grown shape would come
            within this distance of the goal grows less, so that the goal is this far
            outside it, m (``None``: every obstacle grows by the full margin).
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
    direction_count: int | None = None
    goal_room_m: float | None = 0.02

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
        if self.goal_room_m is not None and not (
            np.isfinite(self.goal_room_m) and self.goal_room_m >= 0.0
        ):
            raise InvalidInputError(
                f"StarWorldParams.goal_room_m must be None or finite and >= 0, "
                f"got {self.goal_room_m!r}"
            )


@dataclass(frozen=True)
class StarWorld:
    """A disjoint star world: the proxies that replace the obstacles.

    Attributes:
        proxies: one :class:`Proxy` per cluster.
        status: ``"ok"``, or the ``"; "``-joined notes of the fallbacks that happened.
        iterations: re-clustering iterations of Algorithm 2 that were run.
        notes: the individual notes.
        shrink: (N,) per obstacle the inflation given up by gap-aware merging or by
            goal-aware inflation, m.
        goal_reduced: the obstacles whose inflation was reduced to keep the goal
            outside (goal-aware inflation), by index; the status names them.
        goal_room: (N,) per obstacle the inflation goal-aware inflation asked to give
            up, m (what a reuse of this world must find again).
        excluded: (q, n) the excluded points (robot points, then the goal), m.
        memory: per cluster (its members) the kernel memory for the next build.
        retry: when every fallback was a cluster without an admissible kernel, those
            clusters (a later build differs only if one of them finds a kernel);
            ``None`` after any other fallback.
    """

    proxies: list[Proxy]
    status: str
    iterations: int
    notes: tuple[str, ...] = ()
    shrink: np.ndarray = field(default_factory=lambda: np.zeros(0))
    goal_reduced: tuple[int, ...] = ()
    goal_room: np.ndarray = field(default_factory=lambda: np.zeros(0))
    excluded: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    memory: dict[frozenset[int], Memory] = field(default_factory=dict)
    retry: tuple[frozenset[int], ...] | None = ()

    @classmethod
    def build(
        cls,
        obstacles: Sequence[Obstacle],
        robot: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        params: StarWorldParams | None = None,
        memory: dict[frozenset[int], Memory] | None = None,
        tool: np.ndarray | None = None,
        **kwargs: object,
    ) -> StarWorld:
        """Reshape ``obstacles`` (uninflated: each is grown by ``params.margin``).

        Args:
            obstacles: convex obstacles, all of dimension n (2 or 3).
            robot: (n,) end-effector point, or (k, n) robot points with the end effector
                first, m.
            goal: (n,) goal, m.
            params: :class:`StarWorldParams`; keyword arguments override fields (e.g.
                ``margin=0.1``).
            memory: a previous world's :attr:`memory` (temporal coherence).
            tool: (n,) from the end effector to the far end of its tool, m, or ``None``:
                a new cluster's side s is scored ``reach(s) - s . tool``.
        """
        p = params or StarWorldParams()
        if kwargs:
            try:
                p = replace(p, **kwargs)  # type: ignore[arg-type]
            except TypeError as exc:
                raise InvalidInputError(f"unknown StarWorld parameter: {exc}") from exc
        scene = Scene.of(obstacles, scene_dim(obstacles, robot, goal), p)
        return Builder(scene, robot, goal, p, memory or {}, tool).run()

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points inside any proxy."""
        pts = np.asarray(points, dtype=float)
        out = np.zeros(pts.reshape(-1, pts.shape[-1]).shape[0], dtype=bool)
        for proxy in self.proxies:
            out |= proxy.contains(pts)
        return out


def excluded_points(
    robot: np.ndarray | None, goal: np.ndarray | None, dim: int
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(q, n) excluded points (robot points, then the goal), the end effector and the goal."""
    pts = []
    ee = g = None
    if robot is not None:
        r = as_points(robot, "robot", dim)
        ee = r[0]
        pts.append(r)
    if goal is not None:
        g = as_vector(goal, "goal", dim)
        pts.append(g[None, :])
    return (np.concatenate(pts) if pts else np.zeros((0, dim))), ee, g


def goal_room(raw: ShapeTable, goal: np.ndarray | None, params: StarWorldParams) -> np.ndarray:
    """(N,) the inflation goal-aware inflation gives up for ``goal`` (zeros without a
    goal or with ``params.goal_room_m = None``)."""
    if goal is None or params.goal_room_m is None:
        return np.zeros(len(raw))
    return inflation.goal_reduced_inflation(raw, goal, params.margin, params.goal_room_m)


#: entries of a scene's memo before it is emptied
MEMO_SIZE = 4096

#: a proxy builder's cache: (cluster, restricted) -> the proxy and its kernel, or None
ProxyLookup = Callable[[frozenset[int], bool, tuple[float, ...]], tuple[Proxy, Kernel] | None]


@dataclass(frozen=True)
class Scene:
    """What a build needs of the obstacles alone (made once for the same obstacles).

    Attributes:
        obstacles: the uninflated obstacles.
        raw: their shape table (margins 0).
        support: (N, D) their support values on the shared directions.
        gaps: the pairs that may touch once grown, with their uninflated gaps.
        dirs: the shared direction set; directions: (D, 3) its rows in 3-D.
        margin: the inflation the gaps were listed for, m.
        memo: the exact proxies builds made, by member and margin; it is bounded by
            :data:`MEMO_SIZE`.
    """

    obstacles: tuple[Obstacle, ...]
    raw: ShapeTable
    support: np.ndarray
    gaps: inflation.Gaps
    dirs: DirectionSet
    directions: np.ndarray
    margin: float
    memo: dict = field(default_factory=dict, compare=False)

    @classmethod
    def of(
        cls,
        obstacles: Sequence[Obstacle],
        dim: int,
        params: StarWorldParams,
        last: Scene | None = None,
    ) -> Scene:
        """The scene of ``obstacles``; from ``last`` (a scene of the same bodies, some
        moved, at the same parameters) only the moved rows, their pairs and the exact
        proxies of the others are kept."""
        if not all(isinstance(o, Obstacle) for o in obstacles):
            raise InvalidInputError("StarWorld.build expects swqp obstacles (Sphere, Box, ...)")
        dims = {o.dim for o in obstacles}
        if len(dims) > 1:
            raise InvalidInputError(f"obstacles mix dimensions {sorted(dims)}; use one of 2 or 3")
        dirs = direction_set(dim, params.direction_count)
        directions = embed_point(dirs.directions)
        moved = None
        if last is not None and last.dirs is dirs and last.margin == params.margin:
            moved = last.raw.moved(last.obstacles, obstacles)
        if moved is None:
            raw = ShapeTable(list(obstacles))
            support = raw.support(np.arange(len(obstacles)), directions)
            gaps = inflation.candidate_gaps(raw, support, dirs.opposite, params.margin)
            return cls(tuple(obstacles), raw, support, gaps, dirs, directions, params.margin)
        raw, rows = moved
        if not rows.size:  # the same values (the same objects: the same scene)
            same = all(a is b for a, b in zip(last.obstacles, obstacles, strict=True))
            return last if same else replace(last, obstacles=tuple(obstacles))
        support = last.support.copy()
        support[rows] = raw.support(rows, directions)
        gaps = inflation.candidate_gaps(
            raw, support, dirs.opposite, params.margin, (last.gaps, rows)
        )
        kept = set(range(len(obstacles))) - set(rows.tolist())
        memo = {k: v for k, v in last.memo.items() if k[0] == "exact" and k[1] in kept}
        return cls(tuple(obstacles), raw, support, gaps, dirs, directions, params.margin, memo)


def scene_dim(obstacles: Sequence[Obstacle], robot: object, goal: object) -> int:
    """The dimension of a build: the obstacles', else the robot points' or the goal's."""
    if obstacles:
        return int(obstacles[0].dim)
    ref = robot if robot is not None else goal
    return 3 if ref is None else int(np.asarray(ref).shape[-1])


class Builder:
    """One run of Algorithm 2 (module docstring).

    ``lookup`` (optional): a cache of proxies of earlier builds; called with a cluster,
    whether its search is restricted, and its members' reductions, it returns a proxy
    of the same members that still holds for this build's excluded points, or ``None``.
    ``meets`` (optional): which pairs of proxies intersect, from earlier builds (a
    proxy's pieces never change, so the answer for the same two proxies stands).
    """

    def __init__(
        self,
        scene: Scene,
        robot: np.ndarray | None,
        goal: np.ndarray | None,
        params: StarWorldParams,
        memory: dict[frozenset[int], Memory],
        tool: np.ndarray | None = None,
        lookup: ProxyLookup | None = None,
        meets: dict[tuple[Proxy, Proxy], bool] | None = None,
    ) -> None:
        self.dim = scene_dim(scene.obstacles, robot, goal)
        self.obstacles = scene.obstacles
        self.params = params
        self.memory = memory
        self.lookup = lookup
        excluded, ee, g = excluded_points(robot, goal, self.dim)
        self.excluded = excluded
        self.dirs: DirectionSet = scene.dirs
        self.directions = scene.directions
        self.raw = scene.raw
        self.raw_support = scene.support
        self.gaps = scene.gaps
        if len(scene.memo) > MEMO_SIZE:
            scene.memo.clear()
        self.memo = scene.memo
        self.notes: list[str] = []
        n = len(self.obstacles)
        key = ("shrink", params.margin, params.robot_cross_section_m, params.gap_epsilon_m)
        if key not in self.memo:
            self.memo[key] = inflation.reduced_inflation(
                self.gaps, n, params.margin, params.robot_cross_section_m, params.gap_epsilon_m
            )
        self.shrink = self.memo[key].copy()
        self.goal_room = goal_room(self.raw, g, params)
        self.goal_reduced = tuple(np.flatnonzero(self.goal_room > self.shrink).tolist())
        np.maximum(self.shrink, self.goal_room, out=self.shrink)
        self.points = embed_point(excluded)
        self.tool = None if tool is None else embed_point(as_vector(tool, "tool", self.dim))
        self.frame = None
        if ee is not None and g is not None and np.linalg.norm(g - ee) > 1e-9:
            axis = embed_point(g - ee) / float(np.linalg.norm(g - ee))
            self.frame = (embed_point(ee), axis, float(np.linalg.norm(g - ee)))
        #: the clusters split for want of a kernel; None once another fallback happened
        self.retry: list[frozenset[int]] | None = []
        #: every proxy made, with its kernel, by (cluster, restricted)
        self.made: dict[tuple[frozenset[int], bool], tuple[Proxy, Kernel]] = {}
        self._proxies: dict[tuple[frozenset[int], bool], Proxy | None] = {}
        #: which pairs of proxies intersect, by the proxies (a proxy's pieces are fixed)
        self._meets: dict[tuple[Proxy, Proxy], bool] = {} if meets is None else meets
        self._set_inflation()

    # ------------------------------------------------------------------ state
    def _set_inflation(self) -> None:
        """The grown table and the search data for the current reductions."""
        margins = self.params.margin - self.shrink
        self.table = self.raw.with_margin(margins)
        self.support = self.raw_support + margins[:, None]  # the directions are unit vectors
        d, n = self.table.point_distance(np.arange(len(self.obstacles)), self.points)
        origin, axis, length = self.frame if self.frame is not None else (None, None, 0.0)
        perps = side_directions(axis, self.dim) if axis is not None else np.zeros((0, 3))
        self.search = Search(
            self.table, self.support, self.directions, self.points, d, n, origin, axis, length,
            perps, self.tool, self.dim,
        )  # fmt: skip
        self._proxies.clear()
        self.made.clear()

    # -------------------------------------------------------------------- run
    def run(self) -> StarWorld:
        p = self.params
        clusters = self._with_kernels(
            inflation.clusters(self.gaps, len(self.obstacles), p.margin, self.shrink)
        )
        restricted: set[frozenset[int]] = set()
        forbidden: set[frozenset[frozenset[int]]] = set()
        iterations = 1
        while True:
            proxies = {c: self._proxy(c, c in restricted) for c in clusters}
            edges = self._edges(clusters, proxies, forbidden)
            if not edges:
                break
            if iterations >= p.max_iterations:
                self.notes.append(f"max_iterations={p.max_iterations} reached, proxies overlap")
                self.retry = None
                break
            iterations += 1
            clusters = self._merged(clusters, edges, restricted, forbidden)
        out = [proxies[c] for c in clusters if proxies[c] is not None]
        memory = {}
        for c in clusters:
            made = self.made.get((c, c in restricted))
            if made is not None:
                memory[c] = Memory(made[1].center.copy(), made[1].side.copy())
        status = list(self.notes)
        if self.goal_reduced:
            status.append(f"goal-aware inflation of obstacles {list(self.goal_reduced)}")
        return StarWorld(
            proxies=out,
            status="; ".join(status) if status else "ok",
            iterations=iterations,
            notes=tuple(self.notes),
            shrink=self.shrink.copy(),
            goal_reduced=self.goal_reduced,
            goal_room=self.goal_room,
            excluded=self.excluded,
            memory=memory,
            retry=None if self.retry is None else tuple(self.retry),
        )

    def finds_kernel(self, cluster: frozenset[int]) -> bool:
        """Whether ``cluster`` (at the first reductions) now has a proxy: a build would
        then differ from one that split it."""
        return self._proxy(cluster, False) is not None

    def _merged(
        self,
        clusters: list[frozenset[int]],
        edges: list[tuple[int, int]],
        restricted: set[frozenset[int]],
        forbidden: set[frozenset[frozenset[int]]],
    ) -> list[frozenset[int]]:
        """The clusters after merging the intersecting ones (module docstring, step 3)."""
        uf = inflation.UnionFind(len(clusters))
        for a, b in edges:
            uf.union(a, b)
        out: list[frozenset[int]] = []
        for group in uf.groups():
            parts = [clusters[g] for g in group]
            if len(parts) == 1:
                out.append(parts[0])
                continue
            merged = frozenset().union(*parts)
            wide = self._wide_between(parts)
            if not wide and self._proxy(merged, False) is not None:
                out.append(merged)
            elif not all(c in restricted for c in parts):
                restricted.update(parts)
                out.extend(parts)
            elif not wide and self._proxy(merged, True) is not None:
                restricted.add(merged)
                out.append(merged)
            else:
                forbidden.update(
                    frozenset((clusters[a], clusters[b]))
                    for a, b in edges
                    if a in group and b in group
                )
                why = "would close a passage" if wide else "has no admissible kernel"
                self.notes.append(f"overlap: merging {sorted(sorted(c) for c in parts)} {why}")
                self.retry = None
                out.extend(parts)
        return sorted(set(out), key=min)

    def _wide_between(self, parts: list[frozenset[int]]) -> bool:
        """Whether two of ``parts`` are separated by a passage wider than the robot."""
        for a in range(len(parts)):
            for b in range(a + 1, len(parts)):
                least = self.gaps.least(sorted(parts[a]), sorted(parts[b]))
                if least >= self.params.robot_cross_section_m:
                    return True
        return False

    def _with_kernels(self, clusters: list[frozenset[int]]) -> list[frozenset[int]]:
        """The clusters, those without an admissible kernel split into their members."""
        out: list[frozenset[int]] = []
        before = self.shrink.copy()
        for c in clusters:
            if self._proxy(c, False) is not None:
                out.append(c)
                continue
            members = sorted(c)
            overlap = False
            g = self.gaps
            listed = np.flatnonzero(np.isin(g.first, members) & np.isin(g.second, members))
            margin = self.params.margin
            for k in listed.tolist():  # in (first, second) order; the others are far apart
                i, j, gap = int(g.first[k]), int(g.second[k]), float(g.gap[k])
                touching = gap < (margin - self.shrink[i]) + (margin - self.shrink[j])
                if touching and not inflation.reduce_pair(
                    self.shrink, i, j, gap, margin, self.params.gap_epsilon_m
                ):
                    overlap = True
            note = f"kernel empty for {members}: split"
            self.notes.append(note + (" (overlap)" if overlap else " with reduced inflation"))
            if self.retry is not None:
                self.retry.append(c)
            out.extend(frozenset((m,)) for m in members)
        if not np.array_equal(self.shrink, before):
            self._set_inflation()
        return sorted(out, key=min)

    # ---------------------------------------------------------------- proxies
    def _edges(
        self,
        clusters: list[frozenset[int]],
        proxies: dict[frozenset[int], Proxy | None],
        forbidden: set[frozenset[frozenset[int]]],
    ) -> list[tuple[int, int]]:
        """The pairs of clusters whose proxies intersect: the pairs whose bounding balls
        meet, then :func:`proxies_intersect` (remembered for proxies already compared)."""
        made = [(a, proxies[c]) for a, c in enumerate(clusters) if proxies[c] is not None]
        if len(made) < 2:
            return []
        index = np.array([a for a, _ in made])
        balls = [p.bounding_ball() for _, p in made]
        centers = np.array([embed_point(np.asarray(c)) for c, _ in balls])
        radii = np.array([r for _, r in balls])
        exact = np.array([p.is_exact for _, p in made])
        i, j = inflation.pairs(len(made))
        gap = np.linalg.norm(centers[i] - centers[j], axis=1) - radii[i] - radii[j]
        near = (gap <= 0.0) & ~(exact[i] & exact[j])  # two isolated obstacles never meet
        edges = []
        for u, v in zip(i[near].tolist(), j[near].tolist(), strict=True):
            a, b = int(index[u]), int(index[v])
            if forbidden and frozenset((clusters[a], clusters[b])) in forbidden:
                continue
            pa, pb = made[u][1], made[v][1]
            key = (pa, pb)
            hit = self._meets.get(key)
            if hit is None:
                hit = self._meets[key] = proxies_intersect(
                    pa, pb, self.directions, self.dirs.opposite,
                    self.support[pa.members[0]], self.support[pb.members[0]],
                )  # fmt: skip
            if hit:
                edges.append((a, b))
        return edges

    def _proxy(self, cluster: frozenset[int], restricted: bool) -> Proxy | None:
        key = (cluster, restricted)
        if key not in self._proxies:
            self._proxies[key] = self._build_proxy(cluster, restricted)
        return self._proxies[key]

    def _build_proxy(self, cluster: frozenset[int], restricted: bool) -> Proxy | None:
        members = np.array(sorted(cluster), dtype=np.int64)
        shrink = tuple(float(self.shrink[m]) for m in members)
        if members.size == 1:
            i = int(members[0])
            key = ("exact", i, float(self.table.margin[i]), shrink[0], self.params.kernel_radius_m)
            made = self.memo.get(key)
            if made is None:
                kernel = exact_kernel(self.table, i, self.params.kernel_radius_m, self.dim)
                proxy = Proxy.exact(
                    i, self.obstacles[i], key[2], shrink[0], kernel.points(self.dim)
                )
                made = self.memo[key] = (proxy, kernel)
            self.made[(cluster, restricted)] = made
            return made[0]
        if self.lookup is not None:
            hit = self.lookup(cluster, restricted, shrink)
            if hit is not None:
                self.made[(cluster, restricted)] = hit
                return hit[0]
        mem, prev_side = self._remembered(cluster)
        kernel = select_kernel(self.search, members, mem, prev_side, restricted, self.params)
        if kernel is None:
            return None
        proxy = self._star_hull(members, kernel, shrink)
        # every excluded point outside all members must be outside the stored pieces
        free = ~(self.search.distance[members] <= 0.0).any(axis=0)
        A, b = proxy.pieces  # type: ignore[misc]
        centers, radii = proxy.piece_balls
        if free.any() and not outside_pieces(A, b, centers, radii, self.points, free, OUTSIDE_M):
            return None
        self.made[(cluster, restricted)] = (proxy, kernel)
        return proxy

    def _star_hull(self, members: np.ndarray, kernel: Kernel, shrink: tuple[float, ...]) -> Proxy:
        t = self.table
        axes = np.transpose(t.rotation[members], (0, 2, 1))  # rows: body axes
        if self.dim == 2:  # out-of-plane axes bound nothing in the plane: a shared face instead
            axes = np.where((np.abs(axes[..., 2]) > 0.5)[..., None], self.directions[0], axes)
        to_kernel = kernel.center - t.center[members]
        norm = np.linalg.norm(to_kernel, axis=1)
        to_kernel = np.where(
            norm[:, None] > 1e-12, to_kernel / np.maximum(norm, 1e-12)[:, None], self.directions[0]
        )
        seps = np.where(kernel.valid[..., None], kernel.separators, self.directions[0])
        A = star_hull_faces(self.directions, axes, to_kernel, seps)
        K = kernel.points(self.dim)
        b = hull_offsets(t, members, A, self.support[members], K)
        cover = np.cos(self.dirs.covering_angle)  # the polytopes lie in the balls / cos
        reach = float((norm + t.bound[members]).max()) + kernel.radius
        piece_radii = np.maximum(t.bound[members], norm + kernel.radius) / cover
        balls = (t.center[members].copy(), piece_radii)
        velocities = np.array([self.obstacles[m].velocity for m in members])
        return Proxy.hull(
            tuple(members.tolist()), A, b, K, velocities, shrink, reach / cover, balls
        )

    def _remembered(self, cluster: frozenset[int]) -> tuple[Memory | None, np.ndarray | None]:
        """The memory of ``cluster``, and the side it remembers: its own, else that of the
        remembered cluster sharing most members with it."""
        mem = self.memory.get(cluster)
        if mem is not None:
            return mem, mem.side
        side, best = None, 0
        for key, value in self.memory.items():
            overlap = len(key & cluster)
            if overlap > best:
                best, side = overlap, value.side
        return None, side
