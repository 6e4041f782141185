"""The first build of a scene (no memory, no cache) through its compiled steps.

* a cluster of spheres made in one compiled call
  (:func:`swqp.starworld._sphere_search.sphere_cluster_proxy`) is, bit for bit, the
  kernel record and proxy of the compiled steps one by one
  (``world._FUSED_SPHERE_PROXY = False``): random 2-D and 3-D scenes with robot
  points outside and inside the spheres, moving members (equal and different
  velocities), a tool, a preferred side, no goal, remembered centres and sides,
  restricted searches (merges), reduced inflation, and the updater's ticks;
* the pairs of touching balls (:func:`swqp.starworld._table_kernels.touching_pairs`)
  are numpy's, also on the boundary ``|c_i - c_j| = r_i + r_j``;
* :func:`swqp.starworld._build_kernels.all_pieces_separated` is
  ``pieces_separated(...).all()``;
* the excluded points of the fast path are those of the checked one, and bad points
  are still refused;
* the table's value keys are the per-obstacle ones.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_starworld_scenes import random_scene

import swqp
from swqp.errors import InvalidInputError
from swqp.starworld import StarWorldParams, StarWorldUpdater, world
from swqp.starworld import _build_kernels as bk
from swqp.starworld import _sphere_search as search
from swqp.starworld import _table_kernels as tk
from swqp.starworld.directions import direction_set
from swqp.starworld.hull import Proxy
from swqp.starworld.scene import ObstacleTable
from swqp.starworld.world import KernelMemory, _Builder, _excluded_points

#: what a proxy holds (attribute names of Proxy's slots)
SLOTS = (
    "members", "kernel_points", "reference_point", "velocity", "shrink", "obstacle", "_A",
    "_b", "_base_b", "_member_velocities", "_moving", "_mixed", "_ball", "_slack",
)  # fmt: skip


def _same(a: object, b: object) -> bool:
    """Equal bit for bit: arrays of one dtype and shape with the same bytes, the same
    values (and types) in tuples, and obstacles of one type with the same slots (an
    exact proxy of a sphere with reduced inflation holds a new, smaller sphere)."""
    if isinstance(a, swqp.Obstacle) or isinstance(b, swqp.Obstacle):
        return type(a) is type(b) and all(
            _same(getattr(a, name), getattr(b, name)) for name in type(a).__slots__
        )
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return (
            isinstance(a, np.ndarray)
            and isinstance(b, np.ndarray)
            and a.dtype == b.dtype
            and a.shape == b.shape
            and a.tobytes() == b.tobytes()
        )
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return type(a) is type(b) and (a == b or (a != a and b != b))


def _proxy_difference(p: Proxy, q: Proxy) -> str | None:
    for name in SLOTS:
        if not _same(getattr(p, name), getattr(q, name)):
            return name
    for name in ("kernel_points", "reference_point", "velocity", "_base_b"):
        if getattr(p, name).flags.writeable != getattr(q, name).flags.writeable:
            return name + " flags"
    return None


def _scene(seed: int, dim: int) -> tuple[list[swqp.Obstacle], np.ndarray, np.ndarray]:
    """Spheres (some moving), robot points mostly outside, a few inside or on them."""
    rng = np.random.default_rng(seed)
    spheres, robot, goal = random_scene(seed, dim, 9, ["sphere"], robot_points=12)
    moving = []
    for s in spheres:
        roll = rng.random()
        velocity = None
        if roll < 0.3:
            velocity = np.full(dim, 0.1)  # a common velocity
        elif roll < 0.45:
            velocity = rng.normal(size=dim) * 0.1  # different ones
        moving.append(swqp.Sphere(s.center, s.radius, velocity=velocity))
    inside = [s.center + 0.5 * s.radius * rng.uniform(-1, 1, dim) for s in moving[:2]]
    on = moving[2].center + moving[2].radius * np.eye(dim)[0]
    robot = np.concatenate([robot, np.array(inside), on[None, :]])
    return moving, robot, goal


def _both(
    monkeypatch: pytest.MonkeyPatch, *args: object
) -> tuple[tuple[_Builder, world.StarWorld], tuple[_Builder, world.StarWorld]]:
    """The builder and world of ``_Builder(*args)``, fused, then step by step."""
    out = []
    for fused in (True, False):
        monkeypatch.setattr(world, "_FUSED_SPHERE_PROXY", fused)
        builder = _Builder(*args)  # type: ignore[arg-type]
        out.append((builder, builder.run()))
    return out[0], out[1]


def _world_difference(
    fused: tuple[_Builder, world.StarWorld], steps: tuple[_Builder, world.StarWorld]
) -> str | None:
    (bf, wf), (bs, ws) = fused, steps
    if wf.status != ws.status or wf.iterations != ws.iterations:
        return f"status {wf.status!r} vs {ws.status!r}"
    if not _same(wf.shrink, ws.shrink) or len(wf.proxies) != len(ws.proxies):
        return "shrink or proxy count"
    for p, q in zip(wf.proxies, ws.proxies, strict=True):
        diff = _proxy_difference(p, q)
        if diff is not None:
            return f"proxy {p.members}: {diff}"
    if set(bf._kernels) != set(bs._kernels):
        return "kernel clusters"
    for cluster, k in bf._kernels.items():
        r = bs._kernels[cluster]
        for name in ("center", "radius", "separators", "valid", "side"):
            if not _same(getattr(k, name), getattr(r, name)):
                return f"kernel {sorted(cluster)}: {name}"
    if set(wf.memory) != set(ws.memory):
        return "memory clusters"
    for cluster, m in wf.memory.items():
        if not (
            _same(m.center, ws.memory[cluster].center) and _same(m.side, ws.memory[cluster].side)
        ):
            return f"memory {sorted(cluster)}"
    return None


@pytest.mark.parametrize("dim", [2, 3])
def test_fused_sphere_proxy_is_the_step_by_step_one(
    dim: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    seen = {"hull": 0, "mixed": 0, "moving": 0, "restricted": 0, "inside": 0, "remembered": 0}
    mismatches: list[str] = []
    for seed in range(40):
        obstacles, robot, goal = _scene(300 + seed, dim)
        rng = np.random.default_rng(seed)
        tool = rng.normal(size=dim) * 0.2 if seed % 3 else None
        pref = tuple(rng.normal(size=dim)) if seed % 4 == 1 else None
        params = StarWorldParams(margin=0.1, preferred_side=pref)
        g = None if seed % 5 == 4 else goal
        first = _both(monkeypatch, list(obstacles), robot, g, params, {}, None, tool)
        mismatches += [f"{seed} first: {d}" for d in [_world_difference(*first)] if d]
        # the next tick remembers centres and sides (and some centres are stale)
        memory = dict(first[1][1].memory)
        for c in list(memory)[::2]:
            memory[c] = KernelMemory(rng.normal(size=dim) * 0.3, rng.normal(size=dim))
        moved = robot + 0.01 * rng.normal(size=robot.shape)
        second = _both(monkeypatch, list(obstacles), moved, g, params, memory, None, tool)
        mismatches += [f"{seed} second: {d}" for d in [_world_difference(*second)] if d]
        for builder, built in (first[0], second[0]):
            hulls = [p for p in built.proxies if not p.is_exact]
            seen["hull"] += len(hulls)
            seen["mixed"] += sum(p.mixed_velocities for p in hulls)
            seen["moving"] += sum(p.is_moving and not p.mixed_velocities for p in hulls)
            seen["restricted"] += sum(restricted for _, restricted in builder._cache)
            seen["inside"] += sum(bool(builder.table.inside[list(p.members)].any()) for p in hulls)
        seen["remembered"] += sum(c in memory for c in second[0][1].memory)
    assert not mismatches, mismatches[:5]
    assert min(seen.values()) >= 3, seen


def test_the_updater_builds_the_same_worlds(monkeypatch: pytest.MonkeyPatch) -> None:
    """Ticks of a StarWorldUpdater (cache, memory, reused tables) through either path."""
    for dim in (2, 3):
        obstacles, robot, goal = _scene(77 + dim, dim)
        copies = [o.inflated(0.0) for o in obstacles]  # equal values, other objects
        worlds = {}
        for fused in (True, False):
            monkeypatch.setattr(world, "_FUSED_SPHERE_PROXY", fused)
            updater = StarWorldUpdater(margin=0.1)
            ticks = []
            points = robot.copy()
            for tick in range(6):
                shown = obstacles if tick % 3 else copies
                ticks.append(updater.update(shown, robot=points, goal=goal))
                points = points + 0.02 * np.random.default_rng(tick).normal(size=points.shape)
            worlds[fused] = ticks
        for a, b in zip(worlds[True], worlds[False], strict=True):
            assert a.status == b.status
            assert len(a.proxies) == len(b.proxies)
            for p, q in zip(a.proxies, b.proxies, strict=True):
                assert _proxy_difference(p, q) is None


def test_touching_pairs_are_the_numpy_ones() -> None:
    rng = np.random.default_rng(5)
    touching = 0
    for trial in range(300):
        dim = 2 + trial % 2
        count = int(rng.integers(0, 12))
        centers = rng.uniform(-1, 1, (count, dim))
        radii = rng.uniform(0.05, 0.6, count)
        if count >= 2 and trial % 3 == 0:  # on the boundary: r_0 + r_1 = |c_0 - c_1|
            d = float(np.sqrt(np.sum((centers[0] - centers[1]) ** 2)))
            radii[1] = d - radii[0]
        for slack in (0.0, 1e-9):
            a, b = np.triu_indices(count, 1)
            d = np.sqrt(np.sum((centers[a] - centers[b]) ** 2, axis=1))
            close = d <= radii[a] + radii[b] + slack
            i, j = tk.touching_pairs(centers, radii, slack)
            assert i.dtype == j.dtype == np.int64
            np.testing.assert_array_equal(i, a[close])
            np.testing.assert_array_equal(j, b[close])
            touching += int(close.sum())
    assert touching > 100


def test_all_pieces_separated_is_the_matrix_all() -> None:
    rng = np.random.default_rng(9)
    dirs = direction_set(3)
    outcomes = set()
    for _ in range(400):
        # the support values of a few balls per proxy on the directions
        base_a, base_b = (
            rng.uniform(-1, 1, (k, 3)) @ dirs.directions.T + rng.uniform(0.1, 0.6, (k, 1))
            for k in rng.integers(1, 4, 2)
        )
        expected = bool(bk.pieces_separated(base_a, base_b, dirs.opposite).all())
        assert bk.all_pieces_separated(base_a, base_b, dirs.opposite) == expected
        outcomes.add(expected)
    assert outcomes == {True, False}


def test_fast_excluded_points_are_the_checked_ones() -> None:
    rng = np.random.default_rng(2)
    robot, goal = rng.normal(size=(5, 3)), rng.normal(size=3)
    pts, ee, g = _excluded_points(robot, goal, 3)
    np.testing.assert_array_equal(pts, np.concatenate([robot, goal[None, :]]))
    assert ee.base is robot and g is goal  # the caller's arrays, as the checks return them
    for pts_in in (robot.tolist(), robot[0], robot.astype(np.float32)):  # the checked path
        got, _, _ = _excluded_points(pts_in, goal, 3)
        np.testing.assert_array_equal(got[-1], goal)
    bad = robot.copy()
    bad[2, 1] = np.nan
    with pytest.raises(InvalidInputError, match="robot"):
        _excluded_points(bad, goal, 3)
    with pytest.raises(InvalidInputError, match="goal"):
        _excluded_points(robot, np.array([0.0, np.inf, 0.0]), 3)
    with pytest.raises(InvalidInputError, match="robot"):
        _excluded_points(robot[:, :2], goal, 3)


def test_value_keys_are_the_obstacles_keys() -> None:
    obstacles, _, _ = random_scene(4, 3, 6, ["sphere", "box", "ellipsoid", "cylinder"])
    table = ObstacleTable(obstacles, direction_set(3))
    keys = table.value_keys()
    assert keys is table.value_keys()  # made once
    assert keys == [table.value_key(i) for i in range(len(obstacles))]
    twin = ObstacleTable([o.inflated(0.0) for o in obstacles], direction_set(3))
    assert twin.value_keys() == keys  # equal values, other objects


def test_warm_up_compiles_the_fused_call() -> None:
    search.warm_up()
    before = {
        k: set(getattr(search, k).signatures) for k in ("sphere_cluster_proxy", "sphere_hull_faces")
    }
    assert all(before.values())
    for dim in (2, 3):
        obstacles, robot, goal = _scene(12 + dim, dim)
        updater = StarWorldUpdater()
        for tick in range(3):
            updater.update(obstacles, robot=robot + 0.01 * tick, goal=goal, tool=np.ones(dim) * 0.1)
        swqp.StarWorld.build(obstacles, robot=robot, goal=None)
    after = {k: set(getattr(search, k).signatures) for k in before}
    assert after == before


def test_isolated_spheres_made_at_once_are_the_one_by_one_ones(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """:meth:`_Builder._exact_spheres` makes the proxies, kernel records, memory and cache
    entries that :meth:`_Builder._exact_proxy` makes one by one, over updater ticks that
    reuse the world, meet equal values in new objects (cache hits) and moved spheres
    (misses), with reduced inflation, velocities and boxes among the spheres."""
    seen = {"batched": 0, "reduced": 0, "moving": 0, "hits": 0, "boxes": 0}
    mismatches: list[str] = []
    made = world._Builder._exact_spheres

    def counted(self: _Builder, clusters: list[frozenset[int]]) -> None:
        before = len(self._cache)
        made(self, clusters)
        seen["batched"] += len(self._cache) - before

    monkeypatch.setattr(world._Builder, "_exact_spheres", counted)
    for seed in range(24):
        dim = 2 + seed % 2
        if seed % 3 == 2:
            obstacles, robot, goal = random_scene(500 + seed, dim, 9, ["sphere", "box"])
        else:
            obstacles, robot, goal = _scene(500 + seed, dim)
        seen["boxes"] += sum(type(o) is swqp.Box for o in obstacles)
        rng = np.random.default_rng(seed)
        ticks = {}
        for batched in (True, False):
            monkeypatch.setattr(world, "_BATCH_EXACT_SPHERES", batched)
            updater = StarWorldUpdater(margin=0.1)
            shown, points, out = list(obstacles), robot.copy(), []
            for tick in range(6):
                built = updater.update(shown, robot=points, goal=goal)
                out.append((built, updater.cache.hits, updater.cache.misses, dict(updater._memory)))
                points = points + 0.01 * np.random.default_rng(tick).normal(size=points.shape)
                if tick == 1:
                    shown = [o.inflated(0.0) for o in shown]  # equal values, new objects
                elif tick >= 3:  # every sphere moves a little
                    shown = [
                        o.moved_to(o.center + 0.003 * rng.normal(size=dim))
                        if type(o) is swqp.Sphere
                        else o
                        for o in shown
                    ]
            ticks[batched] = out
            rng = np.random.default_rng(seed)  # the same motion for the other path
        for tick, (a, b) in enumerate(zip(ticks[True], ticks[False], strict=True)):
            (wa, hits_a, misses_a, mem_a), (wb, hits_b, misses_b, mem_b) = a, b
            where = f"seed {seed} tick {tick}"
            if (wa.status, hits_a, misses_a) != (wb.status, hits_b, misses_b):
                mismatches.append(f"{where}: status or cache counts")
                continue
            if len(wa.proxies) != len(wb.proxies) or set(mem_a) != set(mem_b):
                mismatches.append(f"{where}: proxies or memory clusters")
                continue
            for p, q in zip(wa.proxies, wb.proxies, strict=True):
                diff = _proxy_difference(p, q)
                if diff is not None:
                    mismatches.append(f"{where}: proxy {p.members}: {diff}")
            for c, m in mem_a.items():
                if not (_same(m.center, mem_b[c].center) and _same(m.side, mem_b[c].side)):
                    mismatches.append(f"{where}: memory {sorted(c)}")
            exact = [p for p in wa.proxies if p.is_exact]
            seen["reduced"] += sum(p.shrink[0] > 0.0 for p in exact)
            seen["moving"] += sum(p.is_moving for p in exact)
            seen["hits"] += hits_a
    assert not mismatches, mismatches[:5]
    assert min(seen.values()) >= 3, seen
