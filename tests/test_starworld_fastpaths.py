"""The shortcuts of the star-world builder for boxes and ellipsoids give the generic results.

Each fast path (capped shadow clearances, blocked polytope depths, mask-free table
queries, the probed separating-axis batch, ...) is compared with the general
formula it replaces, bit for bit where the arithmetic is the same.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_starworld_scenes import check_invariants, random_scene

import swqp
from swqp.starworld import StarWorld, StarWorldParams, shadow_clearance
from swqp.starworld.directions import direction_set
from swqp.starworld.kernel import capped_clearance
from swqp.starworld.scene import SPHERE, ObstacleTable
from swqp.starworld.world import _Builder, _polytope_deepest_point, _polytope_depth

M = 0.1
SETTINGS = settings(
    max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
#: (dimension, shape kinds): the benchmark families and mixed non-ball scenes
FAMILIES = [(3, ["box"]), (2, ["ellipsoid"]), (3, ["ellipsoid"]), (3, ["box", "ellipsoid"])]
#: with shapes that have no closed-form arc (cylinders: bisection), one kind and mixed
ALL_FAMILIES = [*FAMILIES, (3, ["cylinder"]), (3, ["box", "cylinder"])]


def _bound_table(
    dim: int, kinds: list[str], seed: int, count: int
) -> tuple[ObstacleTable, list[swqp.Obstacle]]:
    obstacles, robot, goal = random_scene(seed, dim, count, kinds, robot_points=10)
    table = ObstacleTable(obstacles, direction_set(dim))
    table.bind_excluded(np.vstack([robot, goal[None, :]]))
    return table, obstacles


@pytest.mark.parametrize(("dim", "kinds"), ALL_FAMILIES)
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(1, 8))
def test_capped_clearance_gives_the_generic_radii_and_certificates(
    dim: int, kinds: list[str], seed: int, count: int
) -> None:
    """Same kernel radii min(cap, clearance / 2) and the same certificates of any candidate.

    Candidates near the excluded points make the walks that limit a radius happen.
    """
    table, _ = _bound_table(dim, kinds, seed, count)
    rng = np.random.default_rng(seed)
    members = np.flatnonzero(table.kind != SPHERE)
    x = table.excluded
    near = x[rng.integers(x.shape[0], size=20)] + rng.normal(scale=0.02, size=(20, dim))
    cand = np.vstack([near, table.centers[members], rng.uniform(-1.5, 1.5, size=(20, dim))])
    cap = 0.01
    fast = capped_clearance(table, members, cand, cap)
    ref = shadow_clearance(table, members, x, cand, True)
    mu = np.min(ref.clearance.reshape(-1, cand.shape[0]), axis=0)
    np.testing.assert_array_equal(np.minimum(cap, 0.5 * fast.clearance), np.minimum(cap, 0.5 * mu))
    np.testing.assert_array_equal(fast.valid, ref.valid)
    for w in range(0, cand.shape[0], 7):
        np.testing.assert_array_equal(fast.direction(w), ref.direction[:, :, w, :])


def test_polytope_depth_blocks_give_one_broadcast() -> None:
    """The blocked reduction of a large cluster equals the single broadcast, bit for bit."""
    rng = np.random.default_rng(3)
    for members, points in ((1, 5), (3, 40), (25, 300)):
        heights = rng.normal(size=(points, 200))
        support = rng.normal(size=(members, 200))
        ref = np.max(heights[None, :, :] - support[:, None, :], axis=2)
        np.testing.assert_array_equal(_polytope_depth(heights, support), ref)


def _deepest_reference(a: np.ndarray, s: np.ndarray, y: np.ndarray, depth: float) -> np.ndarray:
    """The averaged projections of _Builder._deepest_point, written plainly."""
    for _ in range(12):
        excess = a @ y - s
        face = np.argmax(excess, axis=1)
        dep = excess[np.arange(s.shape[0]), face]
        viol = dep + depth > 0.0
        if not viol.any():
            break
        steps = (dep[viol] + depth)[:, None] * a[face][viol]
        y = y - np.add.reduce(steps, axis=0) / steps.shape[0]
    return y


@pytest.mark.parametrize(("dim", "kinds"), FAMILIES)
def test_polytope_deepest_point_takes_the_same_steps(dim: int, kinds: list[str]) -> None:
    """The step of all violated members at once is the step of the masks, bit for bit."""
    for seed in range(20):
        table, _ = _bound_table(dim, kinds, seed, 6)
        a = table.dirs.directions
        s = table.support - 0.01 * (seed % 3)
        y = table.centers.mean(axis=0)
        np.testing.assert_array_equal(
            _polytope_deepest_point(a, s, y, 0.01), _deepest_reference(a, s, y, 0.01)
        )


@pytest.mark.parametrize(("dim", "kind"), [(3, "box"), (2, "ellipsoid"), (3, "ellipsoid")])
def test_one_kind_table_answers_as_a_mixed_one(dim: int, kind: str) -> None:
    """Support values, normals and polar starts of a one-kind table equal the masked ones.

    The mixed table holds the same obstacles and a far ball, so its queries of them
    go through the per-kind masks.
    """
    obstacles, robot, goal = random_scene(5, dim, 8, [kind], robot_points=10)
    ball = swqp.Sphere(np.full(dim, 50.0), 0.1)
    dirs = direction_set(dim)
    one = ObstacleTable(obstacles, dirs)
    mixed = ObstacleTable([*obstacles, ball], dirs)
    x = np.vstack([robot, goal[None, :]])
    one.bind_excluded(x)
    mixed.bind_excluded(x)
    idx = np.arange(len(obstacles))
    rng = np.random.default_rng(1)
    d = rng.normal(size=(idx.size, 9, dim))
    np.testing.assert_array_equal(one.support_many(idx, d), mixed.support_many(idx, d))
    rows = np.repeat(idx, x.shape[0])
    pts = np.tile(x, (idx.size, 1))
    outside = one.outside[rows, np.tile(np.arange(x.shape[0]), idx.size)]
    np.testing.assert_array_equal(
        one.normals_rows(rows[outside], pts[outside]),
        mixed.normals_rows(rows[outside], pts[outside]),
    )
    for a, b in zip(one.polar_starts(idx), mixed.polar_starts(idx), strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize(("dim", "kinds"), FAMILIES[:2])
def test_probed_base_test_records_exactly_the_separated_pairs(dim: int, kinds: list[str]) -> None:
    """A pair is recorded disjoint iff every piece pair is apart on a shared direction."""
    for seed in range(4):
        obstacles, robot, goal = random_scene(seed, dim, 40, kinds, robot_points=10)
        builder = _Builder(obstacles, robot, goal, StarWorldParams(margin=M), {})
        builder.run()
        proxies = [p for p in builder._cache.values() if p is not None]
        pairs = [(pa, pb) for i, pa in enumerate(proxies) for pb in proxies[i + 1 :]]
        builder._pairs.clear()
        builder._base_separated(pairs)
        assert len(pairs) >= 8
        opp = builder.dirs.opposite
        for pa, pb in pairs:
            s = pa.base_support[:, None, :] + pb.base_support[:, opp][None, :, :]
            apart = bool(np.all(np.min(s, axis=2) < -1e-9))
            assert ((id(pa), id(pb)) in builder._pairs) == apart


@pytest.mark.parametrize(("dim", "kinds"), ALL_FAMILIES)
@settings(SETTINGS, max_examples=5)
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(2, 25))
def test_box_and_ellipsoid_worlds_keep_their_invariants(
    dim: int, kinds: list[str], seed: int, count: int
) -> None:
    """Members inside, proxies disjoint, excluded points outside, star-shaped, deterministic."""
    obstacles, robot, goal = random_scene(seed, dim, count, kinds, robot_points=10)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    again = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    assert [p.members for p in world.proxies] == [p.members for p in again.proxies]
    for pw, pa in zip(world.proxies, again.proxies, strict=True):
        np.testing.assert_array_equal(pw.kernel_points, pa.kernel_points)
    check_invariants(world, obstacles, robot, goal, seed)
