"""The star world's behaviour: certificates, clustering, gap-aware merging, fallbacks, reuse."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_starworld_scenes import (
    available_kinds,
    check_invariants,
    grown_ray_hits,
    random_obstacle,
    random_scene,
    same_world,
)

import swqp
from swqp.geometry.table import ShapeTable, embed_point
from swqp.modulation import ModulationParams, modulate
from swqp.starworld import StarWorld, StarWorldUpdater
from swqp.starworld._kernels import shadow_certificates

M = 0.1
SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def _wall_pair() -> list[swqp.Obstacle]:
    return [swqp.Sphere([0.0, 0.15], 0.22), swqp.Sphere([0.0, -0.15], 0.22)]


def _shadows(obstacle, margin, x, cand, want=True, floor=0.0, enough=0.0):
    """(c,) clearances over the points x and the (1, q, c, 3) certificates."""
    table = ShapeTable([obstacle], margin)
    xs = embed_point(x)
    d, n = table.point_distance(np.zeros(1, dtype=np.int64), xs)
    return shadow_certificates(
        table.arrays, np.zeros(1, dtype=np.int64), xs, -n, d > 0.0, embed_point(cand), want,
        floor, enough,
    )  # fmt: skip


def _certificates(obstacle, margin, x, cand):
    """(1, q, c) clearances of each point's shadow and the (1, q, c, 3) certificates."""
    per_point = [_shadows(obstacle, margin, x[q : q + 1], cand) for q in range(len(x))]
    clearance = np.stack([c for c, _ in per_point])[None]
    return clearance, np.concatenate([u for _, u in per_point], axis=1)


# ------------------------------------------------------------ shadow certificate
@pytest.mark.parametrize("dim", [2, 3])
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_shadow_certificate_is_conservative(dim: int, seed: int) -> None:
    """No point within the certified clearance of a candidate is forbidden (exact ray test
    on the grown shape), and the certificate separates: O lies in {u.(y - x) >= 0}."""
    rng = np.random.default_rng(seed)
    kinds = available_kinds(dim)
    obstacle = random_obstacle(rng, dim, kinds[seed % len(kinds)], 0.3)
    x = rng.uniform(-1.0, 1.0, size=(4, dim))
    x = x[obstacle.signed_distance(x) > M + 1e-3]
    if x.size == 0:
        return
    cand = rng.uniform(-1.0, 1.0, size=(12, dim))
    clearance, direction = _certificates(obstacle, M, x, cand)
    for q in range(x.shape[0]):
        for c in range(cand.shape[0]):
            lam = clearance[0, q, c]
            if not np.isfinite(lam) or lam <= 1e-9:
                continue
            u = rng.normal(size=(64, dim))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            ball = cand[c] + 0.999 * lam * rng.uniform(0, 1, size=(64, 1)) ** (1 / dim) * u
            assert not np.any(grown_ray_hits(obstacle, M, x[q], x[q] - ball))
            d = direction[0, q, c, :dim]
            assert np.isclose(np.linalg.norm(d), 1.0)
            assert -(obstacle.support(-d[None, :])[0] + M) >= d @ x[q] - 1e-9


@pytest.mark.parametrize("dim", [2, 3])
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_screening_certificates_agree_with_full_ones(dim: int, seed: int) -> None:
    """Without certificates, a candidate below the floor stays below it, one at or above
    ``enough`` stays there, and every clearance in between is the full one."""
    rng = np.random.default_rng(seed)
    kinds = available_kinds(dim)
    obstacle = random_obstacle(rng, dim, kinds[seed % len(kinds)], 0.3)
    x = rng.uniform(-1.0, 1.0, size=(3, dim))
    x = x[obstacle.signed_distance(x) > M + 1e-3]
    cand = rng.uniform(-1.0, 1.0, size=(40, dim))
    full = _shadows(obstacle, M, x, cand)[0]
    floor, enough = sorted(rng.uniform(0.0, 0.6, size=2))
    fast = _shadows(obstacle, M, x, cand, False, floor, enough)[0]
    low, high = full < floor, full >= enough
    assert np.all(fast[low] < floor)
    assert np.all(fast[high] >= enough)
    assert np.allclose(fast[~low & ~high], full[~low & ~high], rtol=0.0, atol=1e-12)


def test_sphere_shadow_certificate_is_exact() -> None:
    """For a sphere the certified clearance is the distance to the shadow cone."""
    sphere = swqp.Sphere([0.0, 0.0, 0.0], 0.4)
    x = np.array([[1.0, 0.0, 0.0]])
    # grown radius 0.5: the shadow is the cone with apex x, axis +x, half-angle 30 deg
    k = np.array([[1.0, 1.0, 0.0]])  # 90 deg off the axis: distance cos(30 deg)
    lam = _certificates(sphere, M, x, k)[0][0, 0, 0]
    assert lam == pytest.approx(np.cos(np.pi / 6), abs=1e-4)
    assert lam <= np.cos(np.pi / 6) + 1e-12
    assert _certificates(sphere, M, x, np.array([[2.0, 0.1, 0.0]]))[0][0, 0, 0] <= 0.0
    # toward the sphere: the apex is the closest point of the shadow
    assert _certificates(sphere, M, x, np.array([[-0.5, 0.0, 0.0]]))[0][0, 0, 0] == pytest.approx(
        1.5
    )


# ------------------------------------------------------------------- behaviour
def test_isolated_obstacles_are_left_exact() -> None:
    """Adaptive activation: an obstacle that overlaps nothing is its own proxy, grown exactly."""
    obstacles = [swqp.Sphere([0.0, 0.0, 0.5], 0.2), swqp.Box([1.0, 0.0, 0.5], [0.1, 0.1, 0.1])]
    world = StarWorld.build(
        obstacles, robot=np.array([-1.0, 0.0, 0.5]), goal=np.array([2.0, 0.0, 0.5]), margin=M
    )
    assert world.status == "ok"
    assert [p.members for p in world.proxies] == [(0,), (1,)]
    pts = np.random.default_rng(0).uniform(-1, 2, size=(50, 3))
    for p, o in zip(world.proxies, obstacles, strict=True):
        assert p.is_exact and p.obstacle is o and p.margin == M
        np.testing.assert_array_equal(p.reference_point, o.center)
        np.testing.assert_allclose(p.distance(pts), o.signed_distance(pts) - M, atol=1e-12)


def test_overlapping_pair_gets_one_proxy_with_off_axis_kernel() -> None:
    """Fig. 1: the pair across the approach axis is merged; the kernel is off the axis."""
    start, goal = np.array([-1.2, 0.0]), np.array([1.2, 0.0])
    world = StarWorld.build(_wall_pair(), robot=start, goal=goal, margin=M)
    assert world.status == "ok" and len(world.proxies) == 1
    proxy = world.proxies[0]
    assert proxy.members == (0, 1)
    assert abs(proxy.reference_point[1]) >= 0.1  # >= 0.3 x cluster radius off the axis


def test_reshaped_flow_goes_around_the_pair_raw_flow_does_not() -> None:
    """Integrating the modulated DS: raw stalls in the notch, the star world reaches the goal."""
    start, goal = np.array([-1.2, 0.0]), np.array([1.2, 0.0])
    obstacles = _wall_pair()
    raw_sets = [swqp.Proxy.exact(i, o, M, 0.0, np.zeros((3, 2))) for i, o in enumerate(obstacles)]
    params = ModulationParams(max_speed_mps=0.5)
    finals = {}
    for mode in ("raw", "starworld"):
        x = start.copy()
        updater = StarWorldUpdater(margin=M)
        clearance = np.inf
        for _ in range(500):
            sets = (
                updater.update(obstacles, robot=x, goal=goal).proxies
                if mode == "starworld"
                else raw_sets
            )
            x = x + 0.02 * modulate(x, goal, sets, params).velocity
            clearance = min(clearance, min(float(o.signed_distance(x)[0]) - M for o in obstacles))
        finals[mode] = (np.linalg.norm(x - goal), clearance)
    assert finals["starworld"][0] < 0.02
    assert finals["starworld"][1] > -1e-3  # never entered a grown obstacle
    assert finals["raw"][0] > 0.5


def test_corridor_is_not_closed_by_merging() -> None:
    """Gap-aware merging: walls whose uninflated gap fits the hand stay separate proxies."""
    r = 0.1
    xs = np.linspace(-0.3, 0.3, 4)
    for half_gap, separate in ((0.075, True), (0.025, False)):
        walls = [swqp.Sphere([x, s * (half_gap + r)], r) for s in (1, -1) for x in xs]
        world = StarWorld.build(
            walls, robot=np.array([-1.0, 0.0]), goal=np.array([1.0, 0.0]), margin=M
        )
        midline = np.stack([np.linspace(-0.5, 0.5, 41), np.zeros(41)], axis=1)
        if separate:
            assert [p.members for p in world.proxies] == [(0, 1, 2, 3), (4, 5, 6, 7)]
            assert not np.any(world.contains(midline))
            # the reduced inflation keeps >= half the cross-section from each wall
            for p in world.proxies:
                assert max(p.shrink) <= M - (0.10 / 2 - 0.005) + 1e-12
                assert np.all(p.distance(midline) > 0.0)
        else:
            assert len(world.proxies) == 1


def test_an_isolated_obstacle_with_reduced_inflation_is_exact() -> None:
    """Two grown boxes touch across a wide uninflated gap: gap-aware merging keeps them
    apart, and each proxy is its box grown by the reduced inflation, exactly."""
    raw = [swqp.Box([0.5, s * 0.18, 0.4], [0.08, 0.08, 0.08]) for s in (1, -1)]
    world = StarWorld.build(
        raw, robot=np.array([0.0, 0.0, 0.4]), goal=np.array([1.0, 0.0, 0.4]), margin=M
    )
    assert len(world.proxies) == 2
    line = np.stack([np.linspace(0.0, 1.0, 41), np.zeros(41), np.full(41, 0.4)], axis=1)
    assert not np.any(world.contains(line))
    for p, o in zip(world.proxies, raw, strict=True):
        (shrink,) = p.shrink
        assert p.is_exact and 0.0 < shrink < M and p.margin == pytest.approx(M - shrink)
        np.testing.assert_allclose(p.distance(line), o.signed_distance(line) - p.margin, atol=1e-12)


def test_corridor_3d_boxes() -> None:
    """Two slabs 0.2 m apart (uninflated): grown they touch, reshaped they stay apart."""
    slabs = [swqp.Box([0.5, s * 0.2, 0.4], [0.1, 0.1, 0.3]) for s in (1, -1)]
    world = StarWorld.build(
        slabs, robot=np.array([0.0, 0.0, 0.4]), goal=np.array([1.0, 0.0, 0.4]), margin=M
    )
    assert len(world.proxies) == 2
    line = np.stack([np.linspace(0.0, 1.0, 21), np.zeros(21), np.full(21, 0.4)], axis=1)
    assert not np.any(world.contains(line))


def test_robot_in_a_pocket_falls_back_without_crashing() -> None:
    """A ring around the robot has no admissible kernel: split, reported, robot stays outside."""
    ring = [
        swqp.Sphere([0.3 * np.cos(a), 0.3 * np.sin(a)], 0.1)
        for a in np.linspace(0, 2 * np.pi, 9)[:-1]
    ]
    robot, goal = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    world = StarWorld.build(ring, robot=robot, goal=goal, margin=M)
    assert "kernel empty" in world.status
    assert sorted(m for p in world.proxies for m in p.members) == list(range(8))
    assert not np.any(world.contains(np.vstack([robot, goal])))


def test_excluded_points_stay_outside_next_to_obstacles() -> None:
    """Robot points 1 mm from a merged cluster are outside the stored polytopes."""
    obstacles = [swqp.Sphere([0.0, 0.0, 0.0], 0.2), swqp.Sphere([0.3, 0.0, 0.0], 0.2)]
    rng = np.random.default_rng(1)
    u = rng.normal(size=(40, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts = np.vstack([obstacles[0].center + 0.301 * u, obstacles[1].center + 0.301 * u])
    pts = pts[np.all([o.signed_distance(pts) > M + 5e-4 for o in obstacles], axis=0)][:12]
    world = StarWorld.build(obstacles, robot=pts, goal=np.array([2.0, 0.0, 0.0]), margin=M)
    assert len(world.proxies) == 1 and not world.proxies[0].is_exact
    assert not np.any(world.contains(pts))


def test_updater_keeps_kernel_and_side() -> None:
    """Temporal coherence: the same members keep their kernel centre while it is admissible."""
    obstacles = _wall_pair()
    goal = np.array([1.2, 0.0])
    updater = StarWorldUpdater(margin=M)
    refs = [
        updater.update(obstacles, robot=np.array([x, -0.05]), goal=goal).proxies[0].reference_point
        for x in np.linspace(-1.2, -0.5, 15)
    ]
    assert np.allclose(refs, refs[0])
    updater.reset()
    assert updater.world is None


def test_moving_members_velocity() -> None:
    v = np.array([0.1, 0.0])
    obstacles = [
        swqp.Sphere([0.0, 0.15], 0.3, velocity=v),
        swqp.Sphere([0.0, -0.15], 0.3, velocity=v),
    ]
    world = StarWorld.build(obstacles, robot=np.array([-1.0, 0.0]), goal=np.array([1.0, 0.0]))
    np.testing.assert_allclose(world.proxies[0].velocity, v)
    obstacles[1] = swqp.Sphere([0.0, -0.15], 0.3)
    world = StarWorld.build(obstacles, robot=np.array([-1.0, 0.0]), goal=np.array([1.0, 0.0]))
    proxy = world.proxies[0]
    np.testing.assert_allclose(proxy.velocity, v / 2)
    np.testing.assert_allclose(
        proxy.velocity_at(np.array([[0.0, 0.6], [0.0, -0.6]])), [v, [0.0, 0.0]]
    )


def test_empty_and_invalid_inputs() -> None:
    world = StarWorld.build([], robot=np.zeros(3), goal=np.ones(3))
    assert world.proxies == [] and world.status == "ok"
    with pytest.raises(swqp.InvalidInputError):
        StarWorld.build([swqp.Sphere([0, 0], 1.0)], robot=np.zeros(3))
    with pytest.raises(swqp.InvalidInputError):
        StarWorld.build([swqp.Sphere([0, 0], 1.0)], not_a_parameter=1)
    with pytest.raises(swqp.InvalidInputError):
        StarWorld.build([swqp.Sphere([0, 0], 1.0), swqp.Sphere([0, 0, 0], 1.0)])


# ---------------------------------------------------------- segment distance
@pytest.mark.parametrize("dim", [2, 3])
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_segment_distance_is_conservative(dim: int, seed: int) -> None:
    """No point of the proxy lies closer to the segment than the reported distance."""
    obstacles, robot, goal = random_scene(seed, dim, 4)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-1.2, 1.2, size=(6, dim))
    p1 = p0 + rng.normal(scale=0.3, size=(6, dim))
    for proxy in world.proxies:
        res = proxy.segment_distance(p0, p1)
        assert res.distance.shape == (6,) and res.normal.shape == (6, dim)
        np.testing.assert_allclose(np.linalg.norm(res.normal, axis=1), 1.0)
        t = np.linspace(0, 1, 33)
        seg = p0[:, None, :] + t[None, :, None] * (p1 - p0)[:, None, :]
        direct = proxy.distance(seg.reshape(-1, dim)).reshape(6, 33).min(axis=1)
        assert np.all(res.distance <= direct + 1e-9)
        for i in np.flatnonzero(res.distance > 1e-6):
            u = rng.normal(size=(200, dim))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            ball = seg[i][rng.integers(33, size=200)] + 0.999 * res.distance[i] * u
            assert not np.any(proxy.contains(ball))


# ------------------------------------------------------------------- reuse
def _cluster_scene() -> tuple[list[swqp.Obstacle], np.ndarray]:
    obstacles = [
        swqp.Sphere([0.5, 0.1, 0.4], 0.15),
        swqp.Sphere([0.5, -0.1, 0.4], 0.15),
        swqp.Box([0.5, 0.0, 0.62], [0.1, 0.1, 0.05]),
    ]
    return obstacles, np.array([1.2, 0.0, 0.4])


def test_updater_reuses_certified_proxies_and_rebuilds_moved_ones() -> None:
    """The same obstacles, or equal values in new objects: the world stands while the
    robot stays outside its hulls; another obstacle moved: the world is rebuilt and the
    cluster's cached proxy reused; a member moved by 1 mm: rebuilt."""
    cluster, goal = _cluster_scene()
    far = swqp.Sphere([-0.6, 0.6, 0.4], 0.05)
    obstacles = [*cluster, far]
    updater = StarWorldUpdater(margin=M)
    robot = np.array([[-0.2, 0.0, 0.4], [-0.3, 0.05, 0.5]])
    first = updater.update(obstacles, robot=robot, goal=goal)
    merged = [p for p in first.proxies if not p.is_exact]
    assert first.status == "ok" and merged
    for step in range(1, 4):
        moved = robot + 0.01 * step
        world = updater.update(obstacles, robot=moved, goal=goal)
        assert updater.world_reuses == step
        check_invariants(world, obstacles, moved, goal, seed=step)
    fresh_values = [
        swqp.Sphere(o.center.copy(), o.radius) if isinstance(o, swqp.Sphere) else o
        for o in obstacles
    ]
    world = updater.update(fresh_values, robot=robot, goal=goal)
    assert updater.world_reuses == 4 and any(p is merged[0] for p in world.proxies)
    hits = updater.hits
    far_moved = [*fresh_values[:-1], far.moved_to([-0.6, 0.5, 0.4])]
    world = updater.update(far_moved, robot=robot, goal=goal)
    assert updater.world_reuses == 4 and updater.hits > hits
    assert any(p is merged[0] for p in world.proxies)
    fresh = StarWorld.build(far_moved, robot=robot, goal=goal, margin=M, memory=first.memory)
    assert same_world(world, fresh)
    nudged = [obstacles[0].translated(np.array([1e-3, 0.0, 0.0])), *obstacles[1:]]
    world = updater.update(nudged, robot=robot, goal=goal)
    assert not any(p is merged[0] for p in world.proxies)
    check_invariants(world, nudged, robot, goal)


def test_a_world_is_rebuilt_when_a_robot_point_enters_a_hull() -> None:
    """The reuse certificate: an excluded point inside a stored hull forces a rebuild."""
    obstacles, goal = _cluster_scene()
    updater = StarWorldUpdater(margin=M)
    robot = np.array([[-0.2, 0.0, 0.4]])
    first = updater.update(obstacles, robot=robot, goal=goal)
    proxy = next(p for p in first.proxies if not p.is_exact)
    rng = np.random.default_rng(3)
    center, radius = proxy.bounding_ball()
    pts = center + rng.uniform(-radius, radius, size=(20000, 3))
    free = np.all([o.signed_distance(pts) > M + 1e-3 for o in obstacles], axis=0)
    pts = pts[free & proxy.contains(pts)]
    assert pts.shape[0] > 0
    point = pts[:1]
    world = updater.update(obstacles, robot=np.vstack([robot, point]), goal=goal)
    assert updater.world_reuses == 0
    assert not any(p is proxy for p in world.proxies)
    assert not np.any(world.contains(point)) or "kernel empty" in world.status


@pytest.mark.parametrize("dim", [2, 3])
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_world_reuse_gives_the_world_a_full_build_makes(dim: int, seed: int) -> None:
    """Along a robot path that walks into the hulls, every updated world satisfies the
    invariants and excludes every robot point (the reuse is only a shortcut)."""
    obstacles, robot, goal = random_scene(seed, dim, 5)
    updater = StarWorldUpdater(margin=M)
    rng = np.random.default_rng(seed)
    target = np.mean([o.center for o in obstacles], axis=0)
    for step in range(12):
        moved = (
            robot
            + (step / 12.0) * 0.5 * (target - robot)
            + rng.normal(scale=1e-3, size=robot.shape)
        )
        free = np.all([o.signed_distance(moved) > M + 1e-3 for o in obstacles], axis=0)
        if not free.all():
            break
        world = updater.update(obstacles, robot=moved, goal=goal)
        check_invariants(world, obstacles, moved, goal, seed=step)


def test_turned_sides_search_again_on_the_other_side() -> None:
    obstacles = _wall_pair()
    start, goal = np.array([-1.2, 0.0]), np.array([1.2, 0.0])
    updater = StarWorldUpdater(margin=M)
    before = updater.update(obstacles, robot=start, goal=goal).proxies[0].reference_point
    assert updater.turn_sides(goal - start) == 1
    after = updater.update(obstacles, robot=start, goal=goal).proxies[0].reference_point
    assert np.sign(after[1]) == -np.sign(before[1])


def test_a_cluster_without_kernel_is_searched_again_alone_and_rebuilt_once_it_has_one():
    """A shelf whose goal sits between its boards has no admissible kernel: its members
    stay exact. Moving the robot beyond the fallback tolerance searches that cluster
    again (no build: the world stands while it still has none); moving the goal out of
    the shelf gives it a kernel, and the next world is a full build without fallbacks,
    the same as a fresh updater's."""
    from swqp.campaign import workcells

    furniture = workcells.shelf(np.random.default_rng(1), yaw=0.0)
    obstacles = furniture.obstacles
    inside = furniture.surfaces[0] + np.array([0.0, 0.0, 0.15])
    robot = np.array([[0.3, 0.0, 0.6], [0.2, 0.0, 0.4], [0.1, 0.0, 0.3]])
    updater = StarWorldUpdater(margin=M)
    first = updater.update(obstacles, robot=robot, goal=inside)
    assert first.notes and first.retry
    assert all(p.is_exact for p in first.proxies)
    moved = robot + np.array([0.0, 0.03, 0.0])  # beyond FALLBACK_TOLERANCE_M
    again = updater.update(obstacles, robot=moved, goal=inside)
    assert updater.world_reuses == 1 and again.retry == first.retry
    outside = np.array([0.0, -0.8, 0.9])
    rebuilt = updater.update(obstacles, robot=moved, goal=outside)
    assert not rebuilt.notes and updater.world_reuses == 1
    fresh = StarWorldUpdater(margin=M).update(obstacles, robot=moved, goal=outside)
    assert [p.members for p in rebuilt.proxies] == [p.members for p in fresh.proxies]
    check_invariants(rebuilt, obstacles, moved, outside, seed=0)


@pytest.mark.parametrize("dim", [2, 3])
@pytest.mark.parametrize("seed", range(6))
def test_a_scene_of_moved_bodies_is_the_scene_built_anew(dim: int, seed: int) -> None:
    """Obstacles handed anew every tick, some moved (``moved_to``), some re-made with equal
    values, some the same objects: the scene kept from the last one (tables, support,
    pair gaps), the controller's tables and its pack of exact sets equal those built from
    scratch, value for value; a new body (another size) makes them anew."""
    from swqp.link_sets import scene_of  # noqa: PLC0415
    from swqp.sets import SetPack  # noqa: PLC0415
    from swqp.starworld.world import Scene, StarWorldParams  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    obstacles = random_scene(seed, dim, 12)[0]
    params = StarWorldParams(margin=M)
    last = Scene.of(obstacles, dim, params)
    last_tick = scene_of(None, obstacles, M) if dim == 3 else None
    last_pack = SetPack(last_tick.sets) if dim == 3 else None
    for tick in range(6):
        step = []
        for o in obstacles:
            draw = rng.uniform()
            if draw < 0.3:
                o = o.moved_to(o.center + rng.normal(0.0, 0.05, dim), rng.normal(0.0, 0.1, dim))
            elif draw < 0.5:
                o = o.moved_to(o.center.copy())  # equal values, a new object
            step.append(o)
        scene = Scene.of(step, dim, params, last)
        fresh = Scene.of(step, dim, params)
        for name in ("center", "velocity", "box", "bound", "margin", "kind", "size"):
            assert np.array_equal(getattr(scene.raw, name), getattr(fresh.raw, name)), name
        assert np.array_equal(scene.support, fresh.support)
        for name in ("first", "second", "gap"):
            assert np.array_equal(getattr(scene.gaps, name), getattr(fresh.gaps, name)), name
        assert scene.obstacles == tuple(step)
        if dim == 3:  # the controller's tables of the tick (3-D obstacles only)
            tick = scene_of(last_tick, step, M)
            anew = scene_of(None, step, M)
            for table, ref in ((tick.raw, anew.raw), (tick.grown, anew.grown)):
                for name in ("center", "velocity", "box", "bound", "margin"):
                    assert np.array_equal(getattr(table, name), getattr(ref, name)), name
            for kept, made in zip(tick.sets, anew.sets, strict=True):
                assert np.array_equal(kept.obstacle.center, made.obstacle.center)
                assert np.array_equal(kept.obstacle.velocity, made.obstacle.velocity)
            pack, fresh_pack = SetPack(tick.sets, last_pack), SetPack(tick.sets)
            for name in ("center", "velocity", "box", "bound", "margin", "kind", "size"):
                assert np.array_equal(getattr(pack.table, name), getattr(fresh_pack.table, name))
            last_tick, last_pack = tick, pack
        last, obstacles = scene, step
    other = [obstacles[0].inflated(0.01), *obstacles[1:]]
    assert Scene.of(other, dim, params, last).raw is not last.raw
    assert obstacles[0]._table.moved([obstacles[0]], [other[0]]) is None


def test_obstacles_made_anew_each_tick_keep_the_rows_of_their_bodies() -> None:
    """A perception stack hands new objects every tick, made by the constructors: the
    table keeps the rows of the same bodies and computes only the moved ones again; a
    body turned or resized is another body (a new table)."""
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    before = [swqp.Sphere([0.5, 0.0, 0.3], 0.1), swqp.Box([0.0, 0.5, 0.3], [0.1, 0.2, 0.05], rot)]
    table = ShapeTable(before)
    same = [swqp.Sphere([0.5, 0.0, 0.3], 0.1), swqp.Box([0.0, 0.5, 0.3], [0.1, 0.2, 0.05], rot)]
    kept, changed = table.moved(before, same)
    assert kept is table and changed.size == 0
    moved = [swqp.Sphere([0.5, 0.0, 0.3], 0.1), swqp.Box([0.0, 0.6, 0.3], [0.1, 0.2, 0.05], rot)]
    out, changed = table.moved(before, moved)
    assert changed.tolist() == [1]
    fresh = ShapeTable(moved)
    for name in ("center", "velocity", "box", "bound", "margin", "kind", "size", "rotation"):
        assert np.array_equal(getattr(out, name), getattr(fresh, name)), name
    turned = [before[0], swqp.Box([0.0, 0.5, 0.3], [0.1, 0.2, 0.05])]
    resized = [swqp.Sphere([0.5, 0.0, 0.3], 0.12), before[1]]
    assert table.moved(before, turned) is None
    assert table.moved(before, resized) is None
