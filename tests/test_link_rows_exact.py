"""Link rows on grown boxes, cylinders and ellipsoids hold the real distance minus the margin.

``Box.inflated``, ``Cylinder.inflated`` and ``Ellipsoid.inflated`` are supersets of the
Minkowski sum with the margin's ball: near a box corner or a cylinder rim the grown
shape is up to ~0.7 margin nearer than ``d - margin``, with another normal. Rows on
the grown shape let the real clearance fall while they pushed a link off the grown
shape (campaign ``cluttered`` 88, raw + QP: 1.55 cm against 2 cm).
"""

from __future__ import annotations

import numpy as np
import pytest

import swqp

M = 0.03


def _arm():
    robot = swqp.Panda()
    q = robot.q_nominal.copy()
    robot.forward(q)
    p0, p1 = robot.capsule_segments()
    return robot, q, p0, p1


def _corner_obstacles(tcp: np.ndarray) -> list:
    """A box corner, a cylinder rim and an ellipsoid's flank below the hand, 6-10 cm off."""
    down_out = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0)
    box = swqp.Box(tcp + (0.06 + np.sqrt(3.0) * 0.04) * down_out, [0.04, 0.04, 0.04])
    down_back = np.array([-1.0, 0.0, -1.0]) / np.sqrt(2.0)
    cylinder = swqp.Cylinder(tcp + (0.06 + np.sqrt(2.0) * 0.04) * down_back, 0.04, 0.04)
    ellipsoid = swqp.Ellipsoid(tcp + np.array([0.0, -0.16, -0.08]), [0.03, 0.06, 0.10])
    return [box, cylinder, ellipsoid]


def _real_minus_margin(robot, p0, p1, obstacle) -> np.ndarray:
    mov = robot.capsule_movable
    d = obstacle.segment_distance(p0[mov], p1[mov]).distance - robot.capsule_radii[mov]
    return d - M


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_rows_hold_the_real_distance_minus_the_margin(mode: str) -> None:
    robot, q, p0, p1 = _arm()
    obstacles = _corner_obstacles(robot.ee_position())
    ctrl = swqp.Controller(robot, mode=mode, config=swqp.ControllerConfig(margin_m=M))
    goal = robot.ee_position() + np.array([0.0, 0.0, -0.2])
    cmd = ctrl.step(q, goal, obstacles, 0.01)
    rows = ctrl.last_problem.rows
    movable = np.flatnonzero(robot.capsule_movable)
    nearest: dict[tuple[int, int], float] = {}
    for k in range(rows.count):
        o = int(rows.obstacle[k])
        if mode == "starworld":
            (o,) = cmd.world.proxies[o].members  # isolated: exact proxies of one member
        want = _real_minus_margin(robot, p0, p1, obstacles[o])
        c = int(np.flatnonzero(movable == rows.capsule[k])[0])
        # a row at an end of the capsule's axis is at least as far as the witness row
        assert rows.distance[k] >= want[c] - 1e-9
        key = (c, o)
        nearest[key] = min(nearest.get(key, np.inf), float(rows.distance[k]) - want[c])
    assert {o for _, o in nearest} == {0, 1, 2}, "every shape near the arm has rows"
    assert max(nearest.values()) <= 1e-9, "each pair's nearest row is the real distance"
    # at the corner and the rim the grown shape is nearer: the rows there are not its
    grown = [
        float(np.min(o.inflated(M).segment_distance(p0, p1).distance - robot.capsule_radii))
        for o in obstacles[:2]
    ]
    exact = [float(np.min(_real_minus_margin(robot, p0, p1, o))) for o in obstacles[:2]]
    assert all(g < e - 0.005 for g, e in zip(grown, exact, strict=True))


def test_a_link_inside_the_safety_distance_of_a_box_corner_moves_away_from_the_box() -> None:
    """Recovery on the real distance: each tick's real clearance is larger than the last."""
    robot, q, _, _ = _arm()
    tcp = robot.ee_position()
    clearance = swqp.ControllerConfig().link_clearance_m
    down_out = np.array([1.0, 1.0, -1.0]) / np.sqrt(3.0)

    def box_at(s: float) -> swqp.Box:
        return swqp.Box(tcp + (s + np.sqrt(3.0) * 0.04) * down_out, [0.04, 0.04, 0.04])

    def real(box: swqp.Box) -> float:
        a, b = robot.capsule_segments()
        return float(np.min(box.segment_distance(a, b).distance - robot.capsule_radii))

    s = 0.06
    for _ in range(4):  # the hand 0.8 cm inside the clearance (real() is nearly linear in s)
        s -= real(box_at(s)) - 0.6 * clearance
    box = box_at(s)
    start = real(box)
    assert 0.4 * clearance < start < 0.8 * clearance
    ctrl = swqp.Controller(robot, mode="raw", config=swqp.ControllerConfig(margin_m=0.1))
    goal = tcp + 0.3 * down_out  # the attractor pulls the hand into the corner
    dt = 0.01
    last = start
    for _ in range(15):
        cmd = ctrl.step(q, goal, [box], dt)
        q = np.clip(q + cmd.qdot * dt, robot.q_min, robot.q_max)
        robot.forward(q)
        now = real(box)
        assert now > last
        last = now
    assert last > start + 0.002


def test_campaign_episode_keeps_the_clearance_at_a_cylinder_rim() -> None:
    """``cluttered`` 88, raw + QP: slack ticks let a moving cylinder push the hand inside the
    safety distance, then rows on the grown cylinder slid the hand along its rim to 1.55 cm
    of the real one (at 13.1 s). Rows on the real distance keep 2 cm."""
    from swqp.campaign.episodes import Episode, run_episode

    row = run_episode(Episode("cluttered", 88, "raw+qp"), timeout_s=16.0)
    assert row["status"] == "ok", row["error"]
    assert row["min_clearance"] >= 0.0195


def test_an_exact_set_grown_by_its_margin_shifts_the_distance_and_the_reach() -> None:
    """An exact proxy grown by m: its pairs are the obstacle's with the distance less m,
    kept below the reach (the distance to the obstacle grown by the ball, exactly)."""
    from swqp.qp.distance import pair_distances

    robot, q, p0, p1 = _arm()
    box = _corner_obstacles(robot.ee_position())[0]
    radii, movable = robot.capsule_radii, robot.capsule_movable
    bare = swqp.Proxy.exact(0, box, 0.0, 0.0, np.zeros((4, 3)))
    plain = pair_distances((p0, p1), radii, movable, [bare], 1.0)
    offset = 0.03
    grown = swqp.Proxy.exact(0, box, offset, 0.0, np.zeros((4, 3)))
    reach = float(np.sort(plain.distance)[2]) - offset + 1e-6  # keeps the three nearest
    shifted = pair_distances((p0, p1), radii, movable, [grown], reach)
    keep = plain.distance - offset < reach
    assert len(shifted) == int(keep.sum()) == 3
    np.testing.assert_array_equal(shifted.capsule, plain.capsule[keep])
    np.testing.assert_allclose(shifted.distance, plain.distance[keep] - offset, atol=1e-12)
    np.testing.assert_allclose(shifted.normal, plain.normal[keep], atol=1e-9)
