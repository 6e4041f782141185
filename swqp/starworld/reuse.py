r"""Temporal coherence: a star world rebuilt every tick, reusing what still holds.

A hull proxy depends on the excluded points only through its kernel's certificates,
whose separating faces it stores: while every excluded point outside the members is
strictly outside the stored pieces, the pieces
:math:`P_i \supseteq \mathrm{CH}(O_i \cup K)` keep every such point out of the exact
pieces too, which *is* the admissibility of the kernel. So:

* when the obstacles have the values of the last build's (the same objects, or equal
  ones handed anew) and every hull of it still excludes the new points, the last world
  stands (:attr:`world_reuses`), unless the build had fallbacks (splits, forbidden
  merges), which depend on the points: it then stands while no point moved more than
  :data:`FALLBACK_TOLERANCE_M`, and beyond that, when its only fallbacks were clusters
  split for want of a kernel (:attr:`StarWorld.retry`), while a search of those
  clusters alone still finds none;
* otherwise the world is built again, and a cluster whose members are the same values
  as in a build of the last :data:`KEEP_BUILDS` reuses that proxy if it still excludes
  the points (:attr:`hits`); a rebuilt cluster starts its kernel search from its last
  kernel centre and keeps its side (:class:`~swqp.starworld.kernel.Memory`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from swqp.geometry.base import Obstacle
from swqp.geometry.table import ShapeTable, embed_point
from swqp.starworld._kernels import outside_pieces
from swqp.starworld.hull import Proxy
from swqp.starworld.kernel import Kernel, Memory
from swqp.starworld.world import (
    OUTSIDE_M,
    Builder,
    Scene,
    StarWorld,
    StarWorldParams,
    excluded_points,
    goal_room,
    scene_dim,
)

#: builds a cached proxy is kept for after its last use
KEEP_BUILDS = 8
#: a world with fallbacks stands while no excluded point moved more than this, m
FALLBACK_TOLERANCE_M = 0.01


def same_value(a: Obstacle, b: Obstacle) -> bool:
    """Whether two obstacles are the same set (the same object, or equal fields)."""
    if a is b:
        return True
    if type(a) is not type(b):
        return False
    for name in type(a).__slots__:
        x, y = getattr(a, name), getattr(b, name)
        if name in ("velocity", "name"):
            continue
        if isinstance(x, np.ndarray):
            if x.shape != y.shape or not np.array_equal(x, y):
                return False
        elif x != y:
            return False
    return True


def holds(proxy: Proxy, points: np.ndarray, free: np.ndarray) -> bool:
    """Whether a hull still excludes every ``free`` point (exact proxies always hold)."""
    pieces = proxy.pieces
    if pieces is None or not free.any():
        return True
    centers, radii = proxy.piece_balls
    return outside_pieces(pieces[0], pieces[1], centers, radii, points, free, OUTSIDE_M)


@dataclass
class _Entry:
    members: tuple[Obstacle, ...]
    shrink: tuple[float, ...]
    proxy: Proxy
    kernel: Kernel
    used: int


class StarWorldUpdater:
    """Stateful reshaper: the star world of every tick, with temporal coherence.

    Args:
        params: :class:`~swqp.starworld.world.StarWorldParams`; keyword arguments
            override fields (e.g. ``margin=0.1``).

    Attributes:
        world: the last world built or reused.
        world_reuses: updates that returned the last world as it was.
        hits, misses: proxies reused from the cache, and made anew.
    """

    def __init__(self, params: StarWorldParams | None = None, **kwargs: object) -> None:
        p = params or StarWorldParams()
        self.params = replace(p, **kwargs) if kwargs else p  # type: ignore[arg-type]
        self.world_reuses = 0
        self.hits = 0
        self.misses = 0
        self.reset()

    def reset(self) -> None:
        """Forget every earlier build."""
        self._memory: dict[frozenset[int], Memory] = {}
        self._cache: dict[tuple[frozenset[int], bool], _Entry] = {}
        #: which pairs of proxies of the cache intersect (:class:`Builder`'s ``meets``)
        self._meets: dict[tuple[Proxy, Proxy], bool] = {}
        self._builds = 0
        self._scene: Scene | None = None
        self._built_at: np.ndarray | None = None  # excluded points of the last full build
        #: the members grown as in the last world: (scene, its reductions, table)
        self._grown: tuple[Scene, bytes, ShapeTable] | None = None
        #: the goal's room of the last check: (shape table, goal bytes, room)
        self._room: tuple[ShapeTable, bytes, np.ndarray] | None = None
        self.world: StarWorld | None = None

    def turn_sides(self, axis: np.ndarray, angle_rad: float = np.pi) -> int:
        """Send the robot around every remembered cluster on another side (deadlock recovery).

        Each cluster's side is turned by ``angle_rad`` about ``axis`` (the robot-goal
        direction; in 2-D the side is reversed), and its kernel centre and cached proxy
        are dropped, so the next :meth:`update` searches a kernel on the new side.

        Returns:
            the number of clusters turned.
        """
        u = embed_point(np.asarray(axis, dtype=float))
        u = u / max(float(np.linalg.norm(u)), 1e-12)
        planar = self._scene is not None and self._scene.raw.dim == 2
        turned: dict[frozenset[int], Memory] = {}
        count = 0
        for key, mem in self._memory.items():
            side = mem.side
            if float(side @ side) > 0.0:
                if planar:
                    side = -side
                else:
                    side = side - u * float(side @ u)
                    side = np.cos(angle_rad) * side + np.sin(angle_rad) * np.cross(u, side)
                count += 1
            turned[key] = Memory(None, side)
        self._memory = turned
        self._cache.clear()
        self.world = None
        return count

    def update(
        self,
        obstacles: Sequence[Obstacle],
        robot: np.ndarray | None = None,
        goal: np.ndarray | None = None,
        tool: np.ndarray | None = None,
    ) -> StarWorld:
        """The star world of this tick (:meth:`StarWorld.build`, with the reuse above)."""
        dim = scene_dim(obstacles, robot, goal)
        last = self._scene
        scene = self._scene = Scene.of(obstacles, dim, self.params, last)
        same = last is not None and scene.raw is last.raw  # the same values
        if same and self.world is not None:
            excluded = excluded_points(robot, goal, dim)[0]
            if self._world_holds(scene, self.world, excluded, (robot, goal, tool)):
                self.world_reuses += 1
                self.world = replace(self.world, excluded=excluded)
                return self.world
        builder = Builder(
            scene, robot, goal, self.params, self._memory, tool, self._lookup, self._meets
        )
        self._builder = builder
        world = builder.run()
        self._builds += 1
        for (cluster, restricted), (proxy, kernel) in builder.made.items():
            if proxy.is_exact:
                continue  # made again at once
            members = tuple(scene.obstacles[m] for m in sorted(cluster))
            entry = _Entry(members, proxy.shrink, proxy, kernel, self._builds)
            self._cache[(cluster, restricted)] = entry
        self._cache = {k: e for k, e in self._cache.items() if self._builds - e.used < KEEP_BUILDS}
        live = {id(e.proxy) for e in self._cache.values()}
        live.update(id(v[0]) for k, v in scene.memo.items() if k[0] == "exact")
        self._meets = {
            k: v for k, v in self._meets.items() if id(k[0]) in live and id(k[1]) in live
        }
        self._memory = dict(world.memory)
        self._built_at = embed_point(world.excluded).copy()
        self.world = world
        return world

    def _lookup(
        self, cluster: frozenset[int], restricted: bool, shrink: tuple[float, ...]
    ) -> tuple[Proxy, Kernel] | None:
        entry = self._cache.get((cluster, restricted))
        builder = self._builder
        if entry is None or entry.shrink != shrink:
            self.misses += 1
            return None
        members = sorted(cluster)
        if not all(
            same_value(a, builder.obstacles[m]) for a, m in zip(entry.members, members, strict=True)
        ):
            self.misses += 1
            return None
        free = ~(builder.search.distance[np.array(members)] <= 0.0).any(axis=0)
        if not holds(entry.proxy, builder.points, free):
            self.misses += 1
            return None
        self.hits += 1
        entry.used = self._builds + 1
        return entry.proxy, entry.kernel

    def _goal_room(self, raw: ShapeTable, goal: np.ndarray | None) -> np.ndarray:
        """:func:`goal_room`, kept while the table and the goal are the same."""
        key = b"" if goal is None else np.asarray(goal, dtype=float).tobytes()
        last = self._room
        if last is None or last[0] is not raw or last[1] != key:
            last = self._room = (raw, key, goal_room(raw, goal, self.params))
        return last[2]

    def _world_holds(
        self, scene: Scene, world: StarWorld, excluded: np.ndarray, inputs: tuple
    ) -> bool:
        """Whether the last world stands for these excluded points (module docstring)."""
        points = embed_point(excluded)
        room = self._goal_room(scene.raw, None if inputs[1] is None else excluded[-1])
        if not np.array_equal(room, world.goal_room):
            return False  # the goal moved: its room in the inflation is another
        if world.notes:
            before = self._built_at
            if before is None or before.shape != points.shape:
                return False
            if float(np.abs(points - before).max(initial=0.0)) <= FALLBACK_TOLERANCE_M:
                return True
            if world.retry is None:
                return False
            # only clusters without a kernel fell back: search those again alone
            robot, goal, tool = inputs
            builder = Builder(scene, robot, goal, self.params, self._memory, tool)
            if any(builder.finds_kernel(c) for c in world.retry):
                return False
            self._built_at = points.copy()
        hulls = [p for p in world.proxies if p.pieces is not None]
        if not hulls:
            return True
        key = world.shrink.tobytes()
        if self._grown is None or self._grown[0] is not scene.raw or self._grown[1] != key:
            grown = scene.raw.with_margin(self.params.margin - world.shrink)
            self._grown = (scene.raw, key, grown)
        table = self._grown[2]
        for proxy in hulls:
            inside = table.inside(np.array(proxy.members), points)
            if not holds(proxy, points, ~inside.any(axis=0)):
                return False
        return True
