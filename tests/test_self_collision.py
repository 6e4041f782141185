"""Self-collision rows (``swqp.qp.self_collision``): their rates, and the arm they keep apart."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.qp import DistanceRows
from swqp.qp.self_collision import robot_self_pairs, self_collision_rows
from swqp.robots.collision_pairs import capsule_pair_distances
from swqp.robots.library import example_arm

DT = 0.01
#: the UR5's end effector driven toward its own base
BASE_TARGET = np.array([0.0, 0.0, 0.05])


@pytest.fixture(scope="module")
def ur5() -> swqp.UrdfRobot:
    return example_arm("ur5")


def _folded(robot: swqp.UrdfRobot, reach: float) -> np.ndarray:
    """A posture with a self-collision pair within ``reach`` (and none overlapping)."""
    rng = np.random.default_rng(0)
    for _ in range(5000):
        q = robot.q_nominal + rng.uniform(-1.5, 1.5, robot.nv)
        robot.forward(q)
        gaps = capsule_pair_distances(
            robot.capsule_segments(), robot.capsule_radii, robot.self_collision_pairs
        )
        if 0.02 < gaps.min() < reach:
            return q
    raise AssertionError("no folded posture found")


def test_rows_are_the_rate_of_the_pair_distance(ur5):
    """n^T (J_a(w_a) - J_b(w_b)) qdot against central differences of the distance."""
    clearance, influence = 0.01, 0.05
    q = _folded(ur5, clearance + influence)
    ur5.forward(q)
    segments = ur5.capsule_segments()
    pairs = ur5.self_collision_pairs
    rows = self_collision_rows(ur5, segments, pairs, clearance, influence, 10.0 / 3.0, DT)
    gaps = capsule_pair_distances(segments, ur5.capsule_radii, pairs)
    near = pairs[gaps < clearance + influence]
    assert rows.count >= len(near) > 0
    assert np.all(rows.obstacle < 0)  # another capsule: -1 - b
    main = np.column_stack([rows.capsule[: len(near)], -1 - rows.obstacle[: len(near)]])
    np.testing.assert_array_equal(main, near)
    np.testing.assert_allclose(rows.distance[: len(near)], gaps[gaps < clearance + influence])
    rng = np.random.default_rng(1)
    h = 1e-6
    for _ in range(5):
        qdot = rng.normal(size=ur5.nv)
        ur5.forward(q + h * qdot)
        plus = capsule_pair_distances(ur5.capsule_segments(), ur5.capsule_radii, near)
        ur5.forward(q - h * qdot)
        minus = capsule_pair_distances(ur5.capsule_segments(), ur5.capsule_radii, near)
        np.testing.assert_allclose(
            rows.matrix[: len(near)] @ qdot, (plus - minus) / (2 * h), atol=1e-5
        )
    # the damper: a pair at d closes at most (xi / d_i) (d - d_s)
    np.testing.assert_allclose(rows.rhs, -10.0 / 3.0 * (rows.distance - clearance))
    excess = np.maximum(rows.distance - clearance, 0.0)
    np.testing.assert_allclose(rows.slack_cap, rows.rhs + excess / DT)


def test_pairs_beyond_the_influence_distance_give_no_rows(ur5):
    ur5.forward(ur5.q_nominal)
    rows = self_collision_rows(
        ur5, ur5.capsule_segments(), ur5.self_collision_pairs, 0.01, 0.02, 0.5, DT
    )
    assert rows.count == 0 and rows.matrix.shape == (0, ur5.nv)
    assert robot_self_pairs(object()).shape == (0, 2)  # a model without pairs


def test_obstacle_and_self_rows_stack():
    a = DistanceRows(np.ones((2, 3)), np.zeros(2), np.ones(2), np.ones(2), np.arange(2),
                     np.arange(2))  # fmt: skip
    b = DistanceRows(np.zeros((1, 3)), np.ones(1), np.zeros(1), np.zeros(1), np.array([4]),
                     np.array([-3]))  # fmt: skip
    both = a.stacked(b)
    assert both.count == 3 and both.obstacle.tolist() == [0, 1, -3]
    assert a.stacked(DistanceRows.empty(3)) is a and DistanceRows.empty(3).stacked(b) is b


def _fold_toward_the_base(robot: swqp.UrdfRobot, checked: np.ndarray) -> tuple[float, set]:
    """Drive the end effector toward the base for 5 s; the smallest distance of the
    ``checked`` pairs and the flags seen."""
    controller = swqp.Controller(robot, mode="raw")
    q = robot.q_nominal.copy()
    worst, flags = np.inf, set()
    for _ in range(500):
        robot.forward(q)
        x = robot.ee_position()
        v = BASE_TARGET - x
        v = 0.25 * v / max(float(np.linalg.norm(v)), 0.25)
        cmd = controller.step(q, BASE_TARGET, [], DT, ee_velocity=v)
        flags.update(cmd.flags)
        q = q + cmd.qdot * DT
        robot.forward(q)
        gaps = capsule_pair_distances(robot.capsule_segments(), robot.capsule_radii, checked)
        worst = min(worst, float(gaps.min()))
    return worst, flags


def test_a_wrist_driven_into_the_arm_stops_at_the_self_clearance(ur5):
    clearance = swqp.ControllerConfig().self_clearance_m
    pairs = ur5.self_collision_pairs
    kept, flags = _fold_toward_the_base(ur5, pairs)
    assert kept >= clearance - 1e-4
    assert "distance_slack" not in flags and "solver_failure" not in flags
    free = ur5.copy()
    free.self_collision_pairs = np.zeros((0, 2), dtype=int)
    crushed, _ = _fold_toward_the_base(free, pairs)
    assert crushed < 0.0  # without the rows the wrist goes through the upper arm


def test_segment_pairs_closest_is_the_minimum_over_both_segments():
    """The closest parameters of two segments (parallel, degenerate and general pairs)
    give a distance no larger than the least over a dense grid of (s, t), and no smaller
    than that least minus how far the distance can fall between grid points (the grid
    step times the Lipschitz bound |e| + |f|): the true minimum."""
    from swqp.geometry._distance import segment_pairs_closest

    rng = np.random.default_rng(4)
    grid = np.linspace(0.0, 1.0, 101)
    S, T = np.meshgrid(grid, grid)
    for trial in range(300):
        a, e, b, f = rng.normal(size=(4, 1, 3))
        if trial % 5 == 0:
            f = e * rng.normal()  # parallel
        if trial % 17 == 0:
            e = 0.0 * e  # a point
        s, t = segment_pairs_closest(a, e, b, f)
        assert 0.0 <= s[0] <= 1.0 and 0.0 <= t[0] <= 1.0
        d = np.linalg.norm(a[0] + s[0] * e[0] - b[0] - t[0] * f[0])
        gap = a[0] + S[..., None] * e[0] - b[0] - T[..., None] * f[0]
        least = np.linalg.norm(gap, axis=2).min()
        fall = 0.005 * np.sqrt(2.0) * (np.linalg.norm(e) + np.linalg.norm(f))
        assert least - fall - 1e-12 <= d <= least + 1e-12
