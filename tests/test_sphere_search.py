"""The compiled kernel search of a cluster of spheres (:mod:`swqp.starworld._sphere_search`).

* the compiled search and its numpy reference (``_COMPILED = False``) pick the same
  kernel -- centre, radius, certificates, valid pairs and side -- or both find none,
  on random sphere clusters in 2-D and 3-D: with and without a goal (robot-goal
  frame), a remembered centre and side, a restricted search, a tool and a preferred
  side, reduced inflation, and rings of spheres around the robot (no admissible
  candidate);
* whole builds are the same through either path;
* after :func:`warm_up`, production calls compile nothing more.

The deepest-point iteration decides at rounding level (module docstring of
``_sphere_search``), so the paths agree exactly only where the kernel sums as numpy
does: where numpy's einsum sums three products in another order than the kernel's
``_esum`` (a numpy version or CPU other than the one it was written for), a few
searches may take another path and the comparisons allow 4 % of them to differ.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_starworld_scenes import random_scene

import swqp
from swqp.starworld import StarWorld, StarWorldParams, StarWorldUpdater
from swqp.starworld import _sphere_search as search
from swqp.starworld.directions import direction_set
from swqp.starworld.kernel import ball_growth, sphere_clearance
from swqp.starworld.scene import ObstacleTable
from swqp.starworld.world import KernelMemory, _Builder, _Kernel

TOL = 1e-12


def _einsum_sums_like_the_kernel() -> bool:
    """Whether ``np.einsum`` sums 3 products as ``_esum``, (p0 + p2) + p1, in the
    contractions of the reference (row norms, member depths, cone cosines)."""
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 4, 50, 3))  # (q, c, n) and (P, m, n)
    u = rng.normal(size=(5, 4, 3))  # (s, q, n)

    def summed(p: np.ndarray) -> np.ndarray:
        return (p[..., 0] + p[..., 2]) + p[..., 1]

    return (
        np.array_equal(np.einsum("kmn,kmn->km", a, b), summed(a * b))
        and np.array_equal(np.einsum("mn,mn->m", a[0], b[0]), summed(a[0] * b[0]))
        and np.array_equal(
            np.einsum("qcn,sqn->sqc", a, u), summed(a[None, :, :, :] * u[:, :, None, :])
        )
    )


#: the paths take the same decisions at rounding level (see the module docstring)
EXACT = _einsum_sums_like_the_kernel()


def _assert_few(mismatches: list[str], total: int) -> None:
    allowed = 0 if EXACT else total // 25
    assert len(mismatches) <= allowed, f"{len(mismatches)} of {total}: {mismatches[:3]}"


def _both(
    builder: _Builder, cluster: frozenset[int], restricted: bool, monkeypatch: pytest.MonkeyPatch
) -> tuple[_Kernel | None, _Kernel | None]:
    """The kernel of ``cluster`` by the numpy reference, then by the compiled search."""
    members = np.array(sorted(cluster), dtype=int)
    monkeypatch.setattr(search, "_COMPILED", False)
    ref = builder._select_kernel(members, cluster, restricted)
    monkeypatch.setattr(search, "_COMPILED", True)
    got = builder._select_kernel(members, cluster, restricted)
    return ref, got


def _difference(ref: _Kernel | None, got: _Kernel | None) -> str | None:
    """What differs between two kernels beyond TOL, or None."""
    if ref is None or got is None:
        return None if ref is got else f"found: {ref is not None} vs {got is not None}"
    for name in ("center", "radius", "separators", "valid", "side"):
        a, b = np.asarray(getattr(ref, name)), np.asarray(getattr(got, name))
        if a.shape != b.shape or a.dtype != b.dtype:
            return f"{name}: {a.shape} {a.dtype} vs {b.shape} {b.dtype}"
        if np.abs(a.astype(float) - b.astype(float)).max(initial=0.0) > TOL:
            return f"{name}: {a} vs {b}"
    return None


def _memory_for(
    clusters: list[frozenset[int]], world: StarWorld, rng: np.random.Generator, dim: int
) -> dict[frozenset[int], KernelMemory]:
    """The world's memory (centres that are still admissible), plus random entries:
    centres that mostly are not, no centre (after a turn of sides), zero sides."""
    memory = dict(world.memory)
    for c in clusters:
        if rng.random() < 0.6:
            center = 0.3 * rng.normal(size=dim) if rng.random() < 0.7 else None
            side = rng.normal(size=dim) if rng.random() < 0.7 else np.zeros(dim)
            memory[c] = KernelMemory(center, side)
    return memory


@pytest.mark.parametrize("dim", [2, 3])
def test_compiled_search_matches_the_numpy_reference(
    dim: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    kinds = {"found": 0, "restricted": 0, "remembered": 0, "frameless": 0, "shrunk": 0}
    mismatches: list[str] = []
    total = 0
    for seed in range(60):
        rng = np.random.default_rng(seed)
        count = 3 + seed % 9
        obstacles, robot, goal = random_scene(
            100 * seed + dim,
            dim,
            count,
            ["sphere"],
            spread=0.25 + 0.1 * (seed % 3),
            robot_points=1 + seed % 12,
        )
        if seed % 3 == 1:  # a robot point inside a ball (its pairs are not constrained)
            inside = obstacles[0].center + 0.3 * obstacles[0].radius
            robot = np.concatenate([robot, inside[None, :]])
        if seed % 4 == 1:  # and one just outside a ball (certificates of a grown ball)
            u = rng.normal(size=dim)
            touch = obstacles[1].center + (obstacles[1].radius + 5e-10) * u / np.linalg.norm(u)
            robot = np.concatenate([robot, touch[None, :]])
        goal_or_none = goal if seed % 4 else None
        params = StarWorldParams(
            kernel_radius_m=(0.01, 0.05)[seed % 2],
            min_kernel_radius_m=(1e-4, 5e-3)[seed % 7 == 0],
            axis_clearance=(0.3, 1.0)[seed % 3 == 1],
            axis_weight=(2.0, 0.0, 10.0)[seed % 3],
            side_weight=(0.25, 2.0, 0.0)[(seed // 3) % 3],
            preferred_side=tuple(rng.normal(size=dim)) if seed % 3 == 0 else None,
        )
        tool = 0.2 * rng.normal(size=dim) if seed % 5 == 0 else None
        builder = _Builder(obstacles, robot, goal_or_none, params, {}, None, tool)
        world = builder.run()  # sets the reduced inflation of the table
        clusters = [frozenset(p.members) for p in world.proxies if len(p.members) > 1]
        for _ in range(3):  # clusters the build did not make (any members)
            k = int(rng.integers(2, count + 1))
            clusters.append(frozenset(rng.choice(count, k, replace=False).tolist()))
        for memory in ({}, _memory_for(clusters, world, rng, dim)):
            builder.memory = memory
            for cluster in clusters:
                for restricted in (False, True):
                    ref, got = _both(builder, cluster, restricted, monkeypatch)
                    total += 1
                    if (diff := _difference(ref, got)) is not None:
                        mismatches.append(f"seed {seed} {sorted(cluster)}: {diff}")
                    kinds["found"] += ref is not None
                    kinds["restricted"] += restricted
                    mem = memory.get(cluster)
                    kinds["remembered"] += mem is not None and mem.center is not None
                    kinds["frameless"] += goal_or_none is None
                    kinds["shrunk"] += bool(builder.table.shrink[sorted(cluster)].any())
    _assert_few(mismatches, total)
    assert all(v > 20 for v in kinds.values()), kinds


@pytest.mark.parametrize("dim", [2, 3])
def test_compiled_search_agrees_on_rings_without_an_admissible_kernel(
    dim: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A ring of overlapping balls around the robot: every point of the union lies in
    the shadow of a ball across the ring, so most searches find no kernel."""
    none = 0
    mismatches: list[str] = []
    for seed in range(30):
        rng = np.random.default_rng(seed)
        k = 5 + seed % 4
        ang = 2 * np.pi * np.arange(k) / k + rng.random()
        centers = np.zeros((k, dim))
        centers[:, 0], centers[:, 1] = 0.5 * np.cos(ang), 0.5 * np.sin(ang)
        r = 0.5 * np.sin(np.pi / k) * (1.1 + 0.15 * rng.random())
        obstacles = [swqp.Sphere(c, r) for c in centers]
        robot = 0.05 * rng.normal(size=(1 + seed % 3, dim))
        builder = _Builder(obstacles, robot, np.full(dim, 2.0), StarWorldParams(), {}, None)
        builder.run()
        for restricted in (False, True):
            ref, got = _both(builder, frozenset(range(k)), restricted, monkeypatch)
            if (diff := _difference(ref, got)) is not None:
                mismatches.append(f"seed {seed}: {diff}")
            none += ref is None
    _assert_few(mismatches, 60)
    assert none >= 10


@pytest.mark.parametrize("dim", [2, 3])
def test_near_ties_of_the_side_go_to_the_first_side(
    dim: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A cluster on the robot-goal axis, one centre moved by ``offset`` along y, reaches
    that much farther to that side: within the 1e-9 m tie margin the first side
    direction wins, beyond it the side of the offset."""
    for offset in (0.0, 1e-12, -1e-12, 1e-10, -1e-10, 1e-8, -1e-8):
        centers = np.array([[0.0, 0.0, 0.0], [0.25, 0.0, 0.0]])[:, :dim]
        centers[1, 1] = offset
        obstacles = [swqp.Sphere(c, 0.2) for c in centers]
        robot = np.array([-1.0, 0.0, 0.0])[:dim]
        goal = np.array([1.0, 0.0, 0.0])[:dim]
        builder = _Builder(obstacles, robot, goal, StarWorldParams(), {}, None)
        builder.run()
        ref, got = _both(builder, frozenset({0, 1}), False, monkeypatch)
        assert got is not None
        assert _difference(ref, got) is None or not EXACT
        perps = builder._perpendiculars(np.array([1.0, 0.0, 0.0])[:dim])
        if abs(offset) < 1e-9:
            expected = perps[0]
        else:
            expected = perps[int(np.argmax(perps[:, 1] * np.sign(offset)))]
        np.testing.assert_array_equal(got.side, expected)


@pytest.mark.parametrize("dim", [2, 3])
def test_certificates_match_sphere_shadows_also_along_the_cone_axis(dim: int) -> None:
    """The winner's certificates are those of SphereShadows.direction, also for a
    candidate on the axis of a polar cone behind the excluded point (z along -u0:
    the edge direction needs a perpendicular of u0) and for points inside a ball."""
    rng = np.random.default_rng(dim)
    for _ in range(20):
        centers = rng.uniform(-0.5, 0.5, (3, dim))
        obstacles = [swqp.Sphere(c, 0.15) for c in centers]
        excluded = np.concatenate([rng.uniform(-1.0, 1.0, (3, dim)), centers[:1] + 0.01])
        table = ObstacleTable(obstacles, direction_set(dim, None))
        table.bind_excluded(excluded)
        members = np.arange(3, dtype=np.int64)
        u0, cos_h, sin_h = table.sphere_polar(ball_growth)
        behind = excluded[0] - 0.3 * u0[1, 0]  # x0 - t u0: psi = pi for (ball 1, x0)
        candidates = np.concatenate([rng.uniform(-0.5, 0.5, (5, dim)), behind[None, :]])
        shadows = sphere_clearance(table, members, candidates)
        for w in range(candidates.shape[0]):
            got = search._separators(candidates[w], u0, cos_h, sin_h, table.excluded)
            np.testing.assert_allclose(got, -shadows.direction(w), rtol=0.0, atol=TOL)
            np.testing.assert_allclose(np.linalg.norm(got, axis=-1), 1.0, atol=1e-12)


@pytest.mark.parametrize("dim", [2, 3])
def test_builds_are_the_same_through_either_path(dim: int, monkeypatch: pytest.MonkeyPatch) -> None:
    rng = np.random.default_rng(dim)
    mismatches: list[str] = []
    for seed in range(15):
        obstacles, robot, goal = random_scene(900 + seed, dim, 7, ["sphere"], robot_points=6)
        moved = robot + 0.02 * rng.normal(size=robot.shape)
        worlds = []
        for compiled in (False, True):
            monkeypatch.setattr(search, "_COMPILED", compiled)
            first = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
            # the next tick, with the memory of the first (remembered centres and sides)
            second = StarWorld.build(
                obstacles, robot=moved, goal=goal, margin=0.1, memory=first.memory
            )
            worlds.append((first, second))
        probes = rng.uniform(-1.5, 1.5, (30, dim))
        for tick, (ref, got) in enumerate(zip(worlds[0], worlds[1], strict=True)):
            same = got.status == ref.status and [p.members for p in got.proxies] == [
                p.members for p in ref.proxies
            ]
            for pr, pg in zip(ref.proxies, got.proxies, strict=True) if same else ():
                same = same and np.abs(pg.kernel_points - pr.kernel_points).max() <= TOL
                same = same and np.abs(pg.gamma(probes) - pr.gamma(probes)).max() <= 1e-9
            if not same:
                mismatches.append(f"scene {seed} tick {tick}")
    _assert_few(mismatches, 30)


def test_warm_up_compiles_every_signature_production_uses() -> None:
    """After warm_up, builds of sphere clusters compile nothing: 2-D and 3-D, with and
    without a goal, memory, a tool, the updater, and a Controller's ticks."""
    search.warm_up()
    kernels = (search.sphere_kernel_search, search.sphere_cluster_proxy, search.sphere_hull_faces)
    before = [set(k.signatures) for k in kernels]
    assert all(before)
    for dim in (2, 3):
        obstacles, robot, goal = random_scene(5 + dim, dim, 7, ["sphere"], spread=0.3)
        for g in (goal, None):
            world = StarWorld.build(obstacles, robot=robot, goal=g, tool=np.ones(dim) * 0.1)
            StarWorld.build(obstacles, robot=robot, goal=g, memory=world.memory)
        updater = StarWorldUpdater()
        for _ in range(3):
            updater.update(obstacles, robot=robot, goal=goal)
        updater.turn_sides(goal - robot[0])
        updater.update(obstacles, robot=robot, goal=goal)
    panda = swqp.Panda()
    spheres = [
        swqp.Sphere([0.45, 0.0, 0.45], 0.08),
        swqp.Sphere([0.45, 0.12, 0.45], 0.08),  # overlaps the first: a sphere search
        swqp.Sphere([0.3, -0.3, 0.6], 0.05),
    ]
    ctrl = swqp.Controller(panda, mode="starworld")
    q = (panda.q_min + panda.q_max) / 2
    for _ in range(3):
        cmd = ctrl.step(q, np.array([0.45, 0.1, 0.3]), spheres, 0.01)
        q = np.clip(q + 0.01 * cmd.qdot, panda.q_min, panda.q_max)
    assert [set(k.signatures) for k in kernels] == before
