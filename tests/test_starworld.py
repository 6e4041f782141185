"""Behaviour of the star-world reshaper on hand-made scenes (2-D and 3-D)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_starworld_scenes import (
    available_kinds,
    check_invariants,
    random_obstacle,
    random_scene,
    same_world,
)

import swqp
from swqp.modulation import ModulationParams, modulate
from swqp.starworld import StarWorld, StarWorldParams, StarWorldUpdater, shadow_clearance
from swqp.starworld.cache import CachedProxy, ProxyCache
from swqp.starworld.directions import direction_set
from swqp.starworld.kernel import ball_growth
from swqp.starworld.scene import ObstacleTable

M = 0.1
SETTINGS = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def _wall_pair() -> list[swqp.Obstacle]:
    return [swqp.Sphere([0.0, 0.15], 0.22).inflated(M), swqp.Sphere([0.0, -0.15], 0.22).inflated(M)]


# ------------------------------------------------------------ shadow certificate
@pytest.mark.parametrize("dim", [2, 3])
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_shadow_clearance_is_conservative(dim: int, seed: int) -> None:
    """No point within the certified clearance of a candidate is forbidden (exact ray test)."""
    rng = np.random.default_rng(seed)
    kinds = available_kinds(dim)
    obstacle = random_obstacle(rng, dim, kinds[seed % len(kinds)], 0.3)
    table = ObstacleTable([obstacle], direction_set(dim))
    x = rng.uniform(-1.0, 1.0, size=(4, dim))
    x = x[obstacle.signed_distance(x) > 1e-3]
    if x.size == 0:
        return
    cand = rng.uniform(-1.0, 1.0, size=(12, dim))
    sc = shadow_clearance(table, [0], x, cand)
    for q in range(x.shape[0]):
        for c in range(cand.shape[0]):
            lam = sc.clearance[0, q, c]
            if not np.isfinite(lam) or lam <= 1e-9:
                continue
            u = rng.normal(size=(64, dim))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            ball = cand[c] + 0.999 * lam * rng.uniform(0, 1, size=(64, 1)) ** (1 / dim) * u
            assert not np.any(obstacle.ray_hits(x[q], x[q] - ball))
            # the certificate is a valid separating direction: O in {u.(y - x) >= 0}
            d = sc.direction[0, q, c]
            assert np.isclose(np.linalg.norm(d), 1.0)
            assert -obstacle.support(-d[None, :])[0] >= d @ x[q] - 1e-9


def test_sphere_shadow_clearance_is_exact() -> None:
    """For a sphere the certified clearance equals the distance to the shadow cone of
    the ball grown by ``ball_growth`` (1 mm here): a little below the true distance."""
    sphere = swqp.Sphere([0.0, 0.0, 0.0], 0.5)
    table = ObstacleTable([sphere], direction_set(3))
    x = np.array([[1.0, 0.0, 0.0]])
    grown = 0.5 + float(ball_growth(np.array(1.0), np.array(0.5)))
    assert grown == pytest.approx(0.501)
    # shadow: cone with apex x, axis +x, half-angle asin(0.501) (30 deg for the ball)
    k = np.array([[1.0, 1.0, 0.0]])  # 90 deg off the axis: distance = cos(half-angle)
    lam = shadow_clearance(table, [0], x, k).clearance[0, 0, 0]
    assert lam == pytest.approx(np.sqrt(1.0 - grown**2), rel=1e-12)
    assert lam < np.sin(np.pi / 3)
    behind = np.array([[2.0, 0.1, 0.0]])
    assert shadow_clearance(table, [0], x, behind).clearance[0, 0, 0] <= 0.0
    front = np.array([[-0.5, 0.0, 0.0]])  # toward the sphere: apex is the closest shadow point
    assert shadow_clearance(table, [0], x, front).clearance[0, 0, 0] == pytest.approx(1.5)


# ------------------------------------------------------------------- behaviour
def test_isolated_obstacle_is_left_exact() -> None:
    """Adaptive activation: an obstacle that overlaps nothing is its own proxy."""
    obstacles = [
        swqp.Sphere([0.0, 0.0, 0.5], 0.2).inflated(M),
        swqp.Box([1.0, 0.0, 0.5], [0.1, 0.1, 0.1]).inflated(M),
    ]
    world = StarWorld.build(
        obstacles, robot=np.array([-1.0, 0.0, 0.5]), goal=np.array([2.0, 0.0, 0.5]), margin=M
    )
    assert world.status == "ok"
    assert [p.members for p in world.proxies] == [(0,), (1,)]
    pts = np.random.default_rng(0).uniform(-1, 2, size=(50, 3))
    for p, o in zip(world.proxies, obstacles, strict=True):
        assert p.is_exact and p.obstacle is o
        np.testing.assert_array_equal(p.reference_point, o.center)
        np.testing.assert_allclose(p.gamma(pts), o.gamma(pts))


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
                else obstacles
            )
            x = x + 0.02 * modulate(x, goal, sets, params).velocity
            clearance = min(clearance, min(float(o.signed_distance(x)[0]) for o in obstacles))
        finals[mode] = (np.linalg.norm(x - goal), clearance)
    assert finals["starworld"][0] < 0.02
    assert finals["starworld"][1] > -1e-3  # never entered an inflated obstacle
    assert finals["raw"][0] > 0.5


def test_corridor_is_not_closed_by_merging() -> None:
    """Gap-aware merging: walls whose uninflated gap fits the hand stay separate proxies."""
    r = 0.1
    xs = np.linspace(-0.3, 0.3, 4)
    for half_gap, separate in ((0.075, True), (0.025, False)):
        walls = [swqp.Sphere([x, s * (half_gap + r)], r).inflated(M) for s in (1, -1) for x in xs]
        world = StarWorld.build(
            walls, robot=np.array([-1.0, 0.0]), goal=np.array([1.0, 0.0]), margin=M
        )
        midline = np.stack([np.linspace(-0.5, 0.5, 41), np.zeros(41)], axis=1)
        if separate:
            assert [p.members for p in world.proxies] == [(0, 1, 2, 3), (4, 5, 6, 7)]
            assert not np.any(world.contains(midline))
            # reduced inflation keeps >= half the cross-section from each uninflated wall
            for p in world.proxies:
                assert max(p.shrink) <= M - (0.10 / 2 - 0.005) + 1e-12
                assert np.all(p.distance(midline) > 0.0)
        else:
            assert len(world.proxies) == 1
            assert "gap-aware" not in world.status


def test_an_isolated_sphere_with_reduced_inflation_is_the_smaller_sphere() -> None:
    """Two inflated spheres touch across a wide uninflated gap: gap-aware merging keeps
    them apart, and each proxy is exactly its sphere with the inflation reduced."""
    raw = [swqp.Sphere([0.5, s * 0.18, 0.4], 0.1, velocity=[0.0, 0.0, 0.05 * s]) for s in (1, -1)]
    inflated = [o.inflated(M) for o in raw]
    world = StarWorld.build(
        inflated, robot=np.array([0.0, 0.0, 0.4]), goal=np.array([1.0, 0.0, 0.4]), margin=M
    )
    assert "gap-aware" in world.status and len(world.proxies) == 2
    line = np.stack([np.linspace(0.0, 1.0, 41), np.zeros(41), np.full(41, 0.4)], axis=1)
    assert not np.any(world.contains(line))
    dirs = direction_set(3, StarWorldParams().direction_count).directions
    for p, o in zip(world.proxies, inflated, strict=True):
        (shrink,) = p.shrink
        assert p.is_exact and 0.0 < shrink < M
        sphere = p.obstacle
        assert isinstance(sphere, swqp.Sphere)
        assert sphere.radius == pytest.approx(o.radius - shrink, abs=1e-15)
        np.testing.assert_array_equal(sphere.center, o.center)
        np.testing.assert_array_equal(sphere.velocity, o.velocity)
        np.testing.assert_allclose(p.base_support[0], dirs @ o.center + sphere.radius, atol=1e-15)
        _, ball = p.bounding_ball()
        assert ball == pytest.approx(sphere.radius)
        # the proxy's distance is the smaller sphere's, the raw sphere stays inside it
        assert np.all(p.contains(o.center + (raw[0].radius + 1e-6) * dirs) == (shrink < M))
        np.testing.assert_allclose(p.distance(line), sphere.signed_distance(line), atol=1e-12)


def test_corridor_3d_boxes() -> None:
    """Two slabs 0.2 m apart (uninflated): inflated they touch, reshaped they stay apart."""
    slabs = [swqp.Box([0.5, s * 0.2, 0.4], [0.1, 0.1, 0.3]).inflated(M) for s in (1, -1)]
    world = StarWorld.build(
        slabs, robot=np.array([0.0, 0.0, 0.4]), goal=np.array([1.0, 0.0, 0.4]), margin=M
    )
    assert len(world.proxies) == 2
    line = np.stack([np.linspace(0.0, 1.0, 21), np.zeros(21), np.full(21, 0.4)], axis=1)
    assert not np.any(world.contains(line))


def test_robot_in_a_pocket_falls_back_without_crashing() -> None:
    """A ring around the robot has no admissible kernel: split, reported, robot stays outside."""
    ring = [
        swqp.Sphere([0.3 * np.cos(a), 0.3 * np.sin(a)], 0.1).inflated(M)
        for a in np.linspace(0, 2 * np.pi, 9)[:-1]
    ]
    robot, goal = np.array([0.0, 0.0]), np.array([1.0, 0.0])
    world = StarWorld.build(ring, robot=robot, goal=goal, margin=M)
    assert "kernel empty" in world.status
    assert sorted(m for p in world.proxies for m in p.members) == list(range(8))
    assert not np.any(world.contains(np.vstack([robot, goal])))


def test_excluded_points_stay_outside_next_to_obstacles() -> None:
    """Robot points 1 mm from a merged cluster are outside the stored polytopes."""
    obstacles = [swqp.Sphere([0.0, 0.0, 0.0], 0.3), swqp.Sphere([0.3, 0.0, 0.0], 0.3)]
    rng = np.random.default_rng(1)
    u = rng.normal(size=(40, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    pts = np.vstack([obstacles[0].center + 0.301 * u, obstacles[1].center + 0.301 * u])
    pts = pts[np.all([o.signed_distance(pts) > 5e-4 for o in obstacles], axis=0)][:12]
    world = StarWorld.build(obstacles, robot=pts, goal=np.array([2.0, 0.0, 0.0]), margin=M)
    assert not np.any(world.contains(pts))


def test_updater_keeps_kernel_and_side() -> None:
    """Temporal coherence: same members -> same kernel centre while it stays admissible."""
    obstacles = _wall_pair()
    goal = np.array([1.2, 0.0])
    updater = StarWorldUpdater(margin=M)
    refs = []
    for x in np.linspace(-1.2, -0.5, 15):
        world = updater.update(obstacles, robot=np.array([x, -0.05]), goal=goal)
        refs.append(world.proxies[0].reference_point)
    refs = np.array(refs)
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


# ------------------------------------------------------------- proxy reuse (cache)
def _cluster_scene() -> tuple[list[swqp.Obstacle], np.ndarray]:
    obstacles = [
        swqp.Sphere([0.5, 0.1, 0.4], 0.15).inflated(M),
        swqp.Sphere([0.5, -0.1, 0.4], 0.15).inflated(M),
        swqp.Box([0.5, 0.0, 0.62], [0.1, 0.1, 0.05]).inflated(M),
    ]
    return obstacles, np.array([1.2, 0.0, 0.4])


def test_updater_reuses_certified_proxy_and_invalidates_on_motion() -> None:
    """A cluster whose members did not move keeps its proxy while the robot stays outside it."""
    obstacles, goal = _cluster_scene()
    updater = StarWorldUpdater(margin=M)
    robot = np.array([[-0.2, 0.0, 0.4], [-0.3, 0.05, 0.5]])
    first = updater.update(obstacles, robot=robot, goal=goal)
    assert first.status == "ok"
    merged = [p for p in first.proxies if not p.is_exact]
    assert merged, first.proxies
    # same member values (new objects, as the controller makes them every tick)
    fresh_values = [
        swqp.Sphere(o.center.copy(), o.radius) if isinstance(o, swqp.Sphere) else o
        for o in obstacles
    ]
    for step in range(1, 6):
        moved = robot + 0.01 * step
        hits = updater.cache.hits
        world = updater.update(fresh_values, robot=moved, goal=goal)
        assert updater.cache.hits > hits
        assert any(p is merged[0] for p in world.proxies)  # the very same proxy object
        check_invariants(world, fresh_values, moved, goal, seed=step)
    # identical inputs: the reused world is the world a fresh build would make
    again = updater.update(fresh_values, robot=robot, goal=goal)
    fresh = StarWorld.build(fresh_values, robot=robot, goal=goal, margin=M, memory=first.memory)
    assert same_world(again, fresh)
    # a member that moves, even by 1 mm, invalidates the cluster
    nudged = [obstacles[0].translated(np.array([1e-3, 0.0, 0.0])), *obstacles[1:]]
    world = updater.update(nudged, robot=robot, goal=goal)
    assert not any(p is merged[0] for p in world.proxies)
    check_invariants(world, nudged, robot, goal)


def test_reused_proxy_is_dropped_when_a_robot_point_enters_it() -> None:
    """The reuse certificate: an excluded point inside the stored hull forces a rebuild."""
    obstacles, goal = _cluster_scene()
    updater = StarWorldUpdater(margin=M)
    robot = np.array([[-0.2, 0.0, 0.4]])
    first = updater.update(obstacles, robot=robot, goal=goal)
    proxy = next(p for p in first.proxies if not p.is_exact)
    # a point inside the old hull but outside every obstacle (between the hull and members)
    rng = np.random.default_rng(3)
    box = proxy.bounding_ball()
    pts = box[0] + rng.uniform(-box[1], box[1], size=(20000, 3))
    free = np.all([o.signed_distance(pts) > 1e-3 for o in obstacles], axis=0)
    pts = pts[free & proxy.contains(pts)]
    assert pts.shape[0] > 0
    point = pts[:1]
    world = updater.update(obstacles, robot=np.vstack([robot, point]), goal=goal)
    assert not any(p is proxy for p in world.proxies)
    assert not np.any(world.contains(point)) or "kernel empty" in world.status


@pytest.mark.parametrize("dim", [2, 3])
@SETTINGS
@given(seed=st.integers(0, 2**31 - 1))
def test_pair_test_shortcuts_agree_with_the_lp(dim: int, seed: int) -> None:
    """Extra separating axes and witness points decide pairs exactly as the LP does."""
    from scipy.optimize import linprog

    from swqp.starworld.world import _pieces_for_lp, _proxies_intersect

    obstacles, robot, goal = random_scene(seed, dim, 8)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    dirs = direction_set(dim)
    proxies = world.proxies
    for a in range(len(proxies)):
        for b in range(a + 1, len(proxies)):
            pa, pb = proxies[a], proxies[b]
            fast = _proxies_intersect(pa, pb, dirs)
            xa, xb = _pieces_for_lp(pa, dirs), _pieces_for_lp(pb, dirs)
            lp = False
            for ia in range(xa[0].shape[0]):
                for ib in range(xb[0].shape[0]):
                    A = np.vstack([xa[0][ia], xb[0][ib]])
                    rhs = np.concatenate([xa[1][ia], xb[1][ib]]) + 1e-9
                    res = linprog(np.zeros(dim), A_ub=A, b_ub=rhs, bounds=[(None, None)] * dim)
                    lp |= res.status != 2
            assert fast == lp


# ------------------------------------------------------------ sphere fast path
@pytest.mark.parametrize("dim", [2, 3])
@settings(SETTINGS, max_examples=20)
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(2, 10))
def test_sphere_path_gives_the_generic_result(dim: int, seed: int, count: int) -> None:
    """All-sphere clusters: the closed-form path picks the same kernels and faces.

    Same partition, status and kernel points bit for bit, and face normals and offsets
    equal up to rounding (the compiled faces sum in another order; the kernel's
    support values are computed differently, within the 1e-12 m padding); the
    invariants hold.
    """
    obstacles, robot, goal = random_scene(seed, dim, count, ["sphere"], robot_points=6)
    fast = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    generic = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M, sphere_path=False)
    assert fast.status == generic.status
    assert [p.members for p in fast.proxies] == [p.members for p in generic.proxies]
    for pf, pg in zip(fast.proxies, generic.proxies, strict=True):
        assert np.array_equal(pf.kernel_points, pg.kernel_points)
        assert np.array_equal(pf.reference_point, pg.reference_point)
        if pf.pieces is None:
            assert pg.pieces is None
            continue
        assert pg.pieces is not None
        np.testing.assert_allclose(pf.pieces[0], pg.pieces[0], rtol=0.0, atol=1e-14)
        np.testing.assert_allclose(pf.pieces[1], pg.pieces[1], rtol=0.0, atol=1e-12)
    check_invariants(fast, obstacles, robot, goal, seed)


def test_sphere_clearance_agrees_with_shadow_clearance() -> None:
    """The per-build polar cones give the clearances and certificates of the generic bound."""
    from swqp.starworld.kernel import sphere_clearance

    rng = np.random.default_rng(7)
    obstacles, robot, goal = random_scene(11, 3, 6, ["sphere"], robot_points=8)
    table = ObstacleTable(obstacles, direction_set(3))
    excluded = np.vstack([robot, goal[None, :]])
    table.bind_excluded(excluded)
    members = np.array([0, 2, 3, 5])
    cand = rng.uniform(-1.0, 1.0, size=(40, 3))
    fast = sphere_clearance(table, members, cand)
    ref = shadow_clearance(table, members, excluded, cand, True)
    np.testing.assert_array_equal(fast.clearance, np.min(ref.clearance, axis=(0, 1)))
    np.testing.assert_array_equal(fast.valid, ref.valid)
    for w in (0, 17, 39):
        np.testing.assert_array_equal(fast.direction(w), ref.direction[:, :, w, :])


# ------------------------------------------------------- failed-search caching
def _pocket(dim: int) -> tuple[list[swqp.Obstacle], np.ndarray, np.ndarray]:
    """A ring of overlapping balls around the robot: the cluster has no admissible kernel."""
    ang = 2 * np.pi * np.arange(6) / 6
    ring = np.stack([0.5 * np.cos(ang), 0.5 * np.sin(ang)], axis=1)
    if dim == 3:
        ring = np.vstack([np.hstack([ring, np.zeros((6, 1))]), [[0, 0, 0.5], [0, 0, -0.5]]])
    obstacles = [swqp.Sphere(c, 0.35) for c in ring]
    goal = np.zeros(dim)
    goal[:2] = [2.0, 0.3]
    return obstacles, np.zeros((1, dim)), goal


@pytest.mark.parametrize("dim", [2, 3])
def test_failed_kernel_search_is_not_retried_until_the_points_move(dim: int) -> None:
    obstacles, robot, goal = _pocket(dim)
    updater = StarWorldUpdater(margin=M)
    first = updater.update(obstacles, robot=robot, goal=goal)
    assert "kernel empty" in first.status
    assert updater.cache.failure_hits == 0
    nudged = robot + 0.5 * updater.cache.failure_tolerance_m
    again = updater.update(list(obstacles), robot=nudged, goal=goal)
    assert updater.cache.failure_hits >= 1
    fresh = StarWorld.build(obstacles, robot=nudged, goal=goal, margin=M, memory=first.memory)
    assert again.status == fresh.status
    assert [p.members for p in again.proxies] == [p.members for p in fresh.proxies]
    check_invariants(again, obstacles, nudged, goal)
    # beyond the tolerance (or a changed member) the search runs again
    hits = updater.cache.failure_hits
    updater.update(obstacles, robot=robot + 3.0 * updater.cache.failure_tolerance_m, goal=goal)
    assert updater.cache.failure_hits == hits
    moved = [obstacles[0].translated(np.full(dim, 1e-3)), *obstacles[1:]]
    updater.update(moved, robot=robot + 3.0 * updater.cache.failure_tolerance_m, goal=goal)
    assert updater.cache.failure_hits == hits


@pytest.mark.parametrize("seed", range(20))
def test_witness_search_finds_thin_intersections_and_never_a_false_one(seed: int) -> None:
    """A found point satisfies every face; a sliver between two cubes is found, a gap is not."""
    from swqp.starworld.world import _common_point

    rng = np.random.default_rng(seed)
    rot = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    cube = np.concatenate([np.eye(3), -np.eye(3)]) @ rot.T  # unit rows
    shift = rot @ np.array([1.999, 0.3, -0.2])  # the second cube overlaps by 1e-3 m
    A = np.vstack([cube, cube])
    b = np.concatenate([np.ones(6), 1.0 + cube @ shift])
    start = rng.normal(size=3)
    assert _common_point(A, b, start)
    b_gap = np.concatenate([np.ones(6), 1.0 + cube @ (rot @ np.array([2.001, 0.3, -0.2]))])
    assert not _common_point(A, b_gap, start)


def test_cache_keeps_a_cluster_with_and_without_reduced_inflation() -> None:
    """A cluster looked up with two inflations in one build keeps both entries.

    A build that splits a cluster with reduced inflation tries the merged cluster again
    with the reduced values (seen in the ``wall`` scenario with the arm pressed on the
    stack): one entry per inflation, so neither search is repeated on the next tick.
    """
    obstacles, goal = _cluster_scene()
    robot = np.array([[-0.2, 0.0, 0.4]])
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    proxy = next(p for p in world.proxies if not p.is_exact)
    cluster = frozenset(proxy.members)
    keys = tuple(("k", m) for m in sorted(cluster))
    cache = ProxyCache()
    full = tuple(0.0 for _ in cluster)
    reduced = tuple(0.05 for _ in cluster)
    cache.store(cluster, False, CachedProxy(keys, full, proxy, None))
    cache.store(cluster, False, CachedProxy(keys, reduced, proxy, None))
    cache.advance()
    assert cache.lookup(cluster, False, keys, full).shrink == full
    assert cache.lookup(cluster, False, keys, reduced).shrink == reduced
    assert cache.lookup(cluster, False, keys, tuple(0.01 for _ in cluster)) is None
    assert cache.lookup(cluster, True, keys, full) is None


def _hull_growth_walk(dim: int, seed: int) -> tuple[list, np.ndarray, np.ndarray, np.ndarray]:
    """A scene, its robot points and goal, and points in the hull growth of its proxies
    (inside a merged proxy, outside every obstacle): where a walking robot point
    makes the reuse certificate fail."""
    obstacles, robot, goal = random_scene(seed, dim, 6, robot_points=4)
    first = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
    rng = np.random.default_rng(seed)
    gap = np.zeros((0, dim))
    for proxy in (p for p in first.proxies if len(p.members) > 1):
        center, radius = proxy.bounding_ball()
        cand = center + rng.uniform(-radius, radius, size=(4000, dim))
        gap = np.vstack([gap, _free_points(cand[proxy.contains(cand)], obstacles)])
    assert gap.size
    return obstacles, robot, goal, gap


def _free_points(points: np.ndarray, obstacles: list) -> np.ndarray:
    """The points outside every obstacle."""
    free = np.all([o.signed_distance(points) > 0.0 for o in obstacles], axis=0)
    return points[free]


def _reused_equals_built(
    reusing: StarWorldUpdater,
    building: StarWorldUpdater,
    obstacles: list,
    points: np.ndarray,
    goal: np.ndarray,
) -> StarWorld:
    """One tick for both updaters: ``reusing`` gets the very obstacle objects, ``building``
    equal copies (so it builds in full); their worlds must be the same."""
    a = reusing.update(obstacles, robot=points, goal=goal)
    copies = [o.translated(np.zeros(o.dim)) for o in obstacles]
    b = building.update(copies, robot=points, goal=goal)
    assert same_world(a, b)
    np.testing.assert_array_equal(a.excluded, b.excluded)
    return a


@pytest.mark.parametrize(("dim", "seed"), [(2, 51), (2, 55), (3, 50), (3, 51)])
def test_world_reuse_gives_the_world_a_full_build_makes(dim: int, seed: int) -> None:
    """Same obstacle objects every tick: the re-certified previous world is the built one.

    Two updaters see the same robot motion; one gets the very same obstacle objects
    every tick (the world-reuse path), the other equal copies (a full build every
    tick). The robot point walks into the hull growth of a proxy (outside every
    member, inside the proxy), so that the reuse certificate fails on the way.
    """
    obstacles, robot, goal, gap = _hull_growth_walk(dim, seed)
    reusing, building = StarWorldUpdater(margin=M), StarWorldUpdater(margin=M)
    for t in np.linspace(0.0, 1.0, 20):
        points = _free_points(robot + t * (gap[0] - robot[0]), obstacles)
        a = _reused_equals_built(reusing, building, obstacles, points, goal)
        check_invariants(a, obstacles, points, goal)
    assert building.world_reuses == 0
    assert 0 < reusing.world_reuses < 19


@pytest.mark.parametrize(("dim", "seed"), [(2, 51), (3, 50), (3, 51)])
def test_certificate_skips_give_the_world_a_full_build_makes(dim: int, seed: int) -> None:
    """Small steps: most reuses skip the certificates (points within the margin of the
    last re-certification), and every world is still the one a full build makes, up to
    the tick where the points enter a proxy's hull growth and the proxy is rebuilt."""
    obstacles, robot, goal, gap = _hull_growth_walk(dim, seed)
    reusing, building = StarWorldUpdater(margin=M), StarWorldUpdater(margin=M)
    ticks = 0
    # there and back: the certificate fails on the way in, holds again on the way out
    for t in np.r_[np.linspace(0.0, 1.0, 120), np.linspace(1.0, 0.0, 120)]:
        points = _free_points(robot + t * (gap[0] - robot[0]), obstacles)
        _reused_equals_built(reusing, building, obstacles, points, goal)
        ticks += 1
    assert reusing.certificate_skips > ticks // 4, reusing.certificate_skips
    assert reusing.world_reuses < ticks - 1  # rebuilt on the way


def test_cache_keeps_unused_entries_for_keep_builds_builds() -> None:
    """An entry not used by a build survives ``keep_builds`` builds, then goes.

    ``entries()`` lists only the last build's entries (what the world reuse must
    re-certify); lookups see every retained one.
    """
    obstacles, goal = _cluster_scene()
    world = StarWorld.build(obstacles, robot=np.array([[-0.2, 0.0, 0.4]]), goal=goal, margin=M)
    proxy = next(p for p in world.proxies if not p.is_exact)
    cluster = frozenset(proxy.members)
    keys = tuple(("k", m) for m in sorted(cluster))
    split = tuple(0.05 for _ in cluster)
    whole = tuple(0.0 for _ in cluster)
    for keep in (1, 3):
        cache = ProxyCache(keep_builds=keep)
        cache.store(cluster, False, CachedProxy(keys, split, proxy, None))
        cache.advance()
        for build in range(1, 5):
            cache.store(cluster, False, CachedProxy(keys, whole, proxy, None))
            cache.advance()
            assert [e.shrink for e in cache.entries()] == [whole]
            kept = cache.lookup(cluster, False, keys, split)
            assert (kept is not None) == (build < keep), (keep, build)
    with pytest.raises(ValueError):
        ProxyCache(keep_builds=0)
