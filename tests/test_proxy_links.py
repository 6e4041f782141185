"""In star-world mode the link capsules are constrained against the proxies."""

from __future__ import annotations

import numpy as np

import swqp
from swqp.qp.distance import distance_rows, pair_distances
from swqp.starworld import StarWorld

M = 0.1


def _arm_and_cluster(velocity: tuple[float, float, float]):
    robot = swqp.Panda()
    q = robot.q_nominal.copy()
    robot.forward(q)
    x = robot.ee_position()
    # two overlapping obstacles just beside the hand, the first one moving
    mid = x + np.array([0.0, 0.16, 0.0])
    obstacles = [
        swqp.Sphere(mid + [0.0, -0.03, 0.0], 0.04, velocity=velocity),
        swqp.Sphere(mid + [0.0, 0.05, 0.0], 0.04),
    ]
    return robot, q, x, obstacles


def test_default_starworld_rows_are_link_to_proxy_distances() -> None:
    robot, q, x, obstacles = _arm_and_cluster((0.0, 0.0, 0.0))
    cfg = swqp.ControllerConfig()
    assert cfg.link_constraints == "proxies"
    ctrl = swqp.Controller(robot, mode="starworld", config=cfg)
    goal = x + np.array([0.0, 0.4, 0.0])
    cmd = ctrl.step(q, goal, obstacles, 0.01)
    (proxy,) = cmd.world.proxies
    assert proxy.obstacle is None, "the two obstacles merge into one reshaped proxy"
    p0, p1 = robot.capsule_segments()
    mov = robot.capsule_movable
    to_proxy = proxy.segment_distance(p0[mov], p1[mov]).distance - robot.capsule_radii[mov]
    to_members = (
        np.min(
            [o.inflated(M).segment_distance(p0[mov], p1[mov]).distance for o in obstacles], axis=0
        )
        - robot.capsule_radii[mov]
    )
    assert np.isclose(cmd.min_distance, float(np.min(to_proxy)), atol=1e-9)
    # the proxy contains its members: the rows are at least as conservative
    assert np.all(to_proxy <= to_members + 1e-9)
    assert np.all(np.isfinite(cmd.qdot))


def test_rows_of_a_proxy_with_mixed_velocities_use_the_nearest_member() -> None:
    robot, q, x, obstacles = _arm_and_cluster((0.0, 0.0, 0.3))
    inflated = [o.inflated(M) for o in obstacles]
    world = StarWorld.build(inflated, robot=x, goal=x + np.array([0.0, 0.4, 0.0]), margin=M)
    (proxy,) = world.proxies
    assert proxy.mixed_velocities
    segments = robot.capsule_segments()
    pairs = pair_distances(segments, robot.capsule_radii, robot.capsule_movable, [proxy], 0.5)
    assert len(pairs) > 0
    safety, influence, gain = -0.08, 0.15, 0.5
    rows = distance_rows(robot, segments, pairs, [proxy], safety, influence, gain, 0.01)
    p0, p1 = segments
    witness = p0[pairs.capsule] + pairs.t[:, None] * (p1[pairs.capsule] - p0[pairs.capsule])
    v = proxy.velocity_at(witness)
    expected = -gain * (pairs.distance - safety) / influence + np.sum(pairs.normal * v, axis=1)
    assert np.allclose(rows.rhs, expected)
    # the mean velocity of the proxy would be a different (wrong) bound
    mean = -gain * (pairs.distance - safety) / influence + pairs.normal @ proxy.velocity
    assert not np.allclose(rows.rhs, mean)


def test_every_piece_of_a_hull_within_reach_is_a_row() -> None:
    """A union of pieces is at least d away exactly when every piece is, so each piece
    within reach gets a row (a row for the nearest piece only let two near-tied pieces
    take turns while the other let a link creep in: 4 mm left in the campaign)."""
    robot, q, x, obstacles = _arm_and_cluster((0.0, 0.0, 0.0))
    world = StarWorld.build(obstacles, robot=x, goal=x + np.array([0.0, 0.4, 0.0]), margin=M)
    (proxy,) = world.proxies
    assert proxy.pieces is not None and proxy.pieces[0].shape[0] == 2
    segments = robot.capsule_segments()
    p0, p1 = segments
    mov = np.flatnonzero(robot.capsule_movable)
    radii = robot.capsule_radii
    reach = 0.1
    pairs = pair_distances(segments, radii, robot.capsule_movable, [proxy], reach)
    per_piece, _, _ = proxy.piece_segment_distances(p0[mov], p1[mov])
    gap = per_piece - radii[mov][:, None]
    rows, pieces = np.nonzero(gap < reach)
    want = sorted(
        (int(mov[r]), round(float(gap[r, p]), 9)) for r, p in zip(rows, pieces, strict=True)
    )
    have = sorted(
        (int(c), round(float(d), 9)) for c, d in zip(pairs.capsule, pairs.distance, strict=True)
    )
    assert have == want
    both = [c for c in set(pairs.capsule.tolist()) if np.count_nonzero(pairs.capsule == c) == 2]
    assert both, "some capsule is within reach of both pieces"
    # per capsule, the nearest piece's row is the proxy's own distance
    whole = proxy.segment_distance(p0[mov], p1[mov]).distance - radii[mov]
    for c in set(pairs.capsule.tolist()):
        i = int(np.flatnonzero(mov == c)[0])
        assert np.isclose(pairs.distance[pairs.capsule == c].min(), whole[i], atol=1e-9)


def test_links_keep_their_clearance_along_a_hull() -> None:
    """Closed loop, ``wall`` seed 83 of the campaign: with one row per hull the hand's
    links crept to 5.3 mm from a wall sphere; with a row per piece they keep ~2 cm."""
    from swqp.campaign.generators import generate  # noqa: PLC0415

    result = swqp.simulate(generate("wall", 83), mode="starworld")
    assert result.success
    assert result.min_clearance > 0.019


def test_a_link_along_a_kink_of_a_hull_keeps_its_clearance() -> None:
    """Kinematic closed loop (q += qdot dt: no tracking error), ``wall`` seed 48: the
    hand's capsule ran nearly parallel to two faces of a hull piece, where the piece's
    distance is the kink of the two; its row took the first face alone, which saw the
    capsule leave (+1.9 cm/s) while the kink came nearer (-1.6 cm/s), and the link
    reached 1.54 cm from the sphere. With the kink's gradient it keeps the 2 cm."""
    from swqp.campaign.generators import generate  # noqa: PLC0415
    from swqp.metrics import CapsuleClearance  # noqa: PLC0415

    scenario = generate("wall", 48)
    robot, meter = swqp.Panda(), swqp.Panda()
    cfg = swqp.ControllerConfig()
    ctrl = swqp.Controller(robot, mode="starworld", config=cfg)
    q, dt, lowest = scenario.start_q.copy(), 0.01, np.inf
    for k in range(700):
        cmd = ctrl.step(q, scenario.goal, scenario.obstacles_at(k * dt), dt)
        q = np.clip(q + cmd.qdot * dt, robot.q_min, robot.q_max)
        meter.forward(q)
        p0, p1 = meter.capsule_segments()
        clear = CapsuleClearance(scenario.obstacles_at((k + 1) * dt))(p0, p1, meter.capsule_radii)
        lowest = min(lowest, clear)
        if "goal_reached" in cmd.flags:
            break
    assert "goal_reached" in cmd.flags
    assert lowest >= cfg.link_clearance_m - 5e-4


def test_proxy_segment_distance_is_tight() -> None:
    """The cutting-plane minimum is a lower bound (conservative) and also tight."""
    from test_starworld_scenes import random_scene  # noqa: PLC0415

    checked = 0
    for seed in range(12):
        dim = 2 + seed % 2
        obstacles, robot, goal = random_scene(seed, dim, 5)
        world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
        rng = np.random.default_rng(seed)
        p0 = rng.uniform(-1.2, 1.2, size=(8, dim))
        p1 = p0 + rng.normal(scale=0.4, size=(8, dim))
        t = np.linspace(0.0, 1.0, 4001)
        seg = p0[:, None, :] + t[None, :, None] * (p1 - p0)[:, None, :]
        for proxy in world.proxies:
            if proxy.obstacle is not None:
                continue
            res = proxy.segment_distance(p0, p1)
            # the piecewise-linear function the proxy bounds its distance by
            A, b = proxy.pieces
            A = A[:, :, :dim]  # a 2-D world's faces have no z component
            f = np.max(np.einsum("pfn,mkn->pmkf", A, seg) - b[:, None, None, :], axis=3)
            dense = f.min(axis=(0, 2))
            length = np.linalg.norm(p1 - p0, axis=1)
            assert np.all(res.distance <= dense + 1e-9)
            assert np.all(res.distance >= dense - length / 4000 - 1e-9)
            checked += 1
    assert checked > 0


def test_stagnation_moves_the_link_rows_to_the_members() -> None:
    """Held still, the arm stagnates; from then on its rows are against the real members."""
    robot, q, x, obstacles = _arm_and_cluster((0.0, 0.0, 0.0))
    ctrl = swqp.Controller(
        robot, mode="starworld", config=swqp.ControllerConfig(stagnation_time_s=0.3)
    )
    goal = x + np.array([0.0, 0.4, 0.0])
    p0, p1 = robot.capsule_segments()
    mov = robot.capsule_movable
    radii = robot.capsule_radii[mov]
    to_members = min(
        float(np.min(o.inflated(M).segment_distance(p0[mov], p1[mov]).distance - radii))
        for o in obstacles
    )
    before, after = [], []
    for k in range(60):
        cmd = ctrl.step(q, goal, obstacles, 0.01)  # q is never integrated
        (before if k < 29 else after).append(cmd.min_distance)
    (proxy,) = cmd.world.proxies
    to_proxy = float(np.min(proxy.segment_distance(p0[mov], p1[mov]).distance - radii))
    assert to_proxy < to_members - 1e-4, "the scene must tell the two apart"
    assert np.allclose(before, to_proxy, rtol=0.0, atol=1e-7)
    assert np.allclose(after[-20:], to_members, rtol=0.0, atol=1e-7)
    off = swqp.Controller(
        robot,
        mode="starworld",
        config=swqp.ControllerConfig(stagnation_time_s=0.3, stagnation_recovery=False),
    )
    last = [off.step(q, goal, obstacles, 0.01).min_distance for _ in range(60)]
    assert np.allclose(last, to_proxy, rtol=0.0, atol=1e-7), "without recovery: proxies"


def test_stagnation_raises_the_body_repulsion() -> None:
    """After the first stagnation the QP's objective is that of a controller whose body
    repulsion weight is ``stagnation_body_repulsion_weight`` (rows on the members, as
    ``link_constraints="obstacles"``); before it, and without recovery, the default's."""
    robot, q, x, obstacles = _arm_and_cluster((0.0, 0.0, 0.0))
    goal = x + np.array([0.0, 0.4, 0.0])
    base = swqp.ControllerConfig(stagnation_time_s=0.3)
    assert base.stagnation_body_repulsion_weight > base.body_repulsion_weight

    def objective_c(config: swqp.ControllerConfig, ticks: int) -> tuple[np.ndarray, str]:
        ctrl = swqp.Controller(robot, mode="starworld", config=config)
        for _ in range(ticks):
            # q is never integrated; a fixed end-effector target (the turned sides
            # change the modulated one)
            cmd = ctrl.step(q, goal, obstacles, 0.01, ee_velocity=np.array([0.0, 0.2, 0.0]))
        return ctrl.last_problem.objective.c.copy(), cmd.flags

    stalled, flags = objective_c(base, 60)
    assert "stagnation" in flags
    raised = base.with_(
        body_repulsion_weight=base.stagnation_body_repulsion_weight,
        link_constraints="obstacles",
        stagnation_recovery=False,
    )
    reference, _ = objective_c(raised, 60)
    np.testing.assert_allclose(stalled, reference, rtol=0.0, atol=1e-12)
    on_members = base.with_(link_constraints="obstacles", stagnation_recovery=False)
    default, _ = objective_c(on_members, 60)
    assert np.abs(stalled - default).max() > 1e-6, "the weight must change the objective"
