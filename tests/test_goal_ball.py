"""The clear goal ball (docs/design.md §4.5): the end effector's field is the attractor
inside the free ball about the goal, so a goal next to an obstacle is reached at the
attractor's rate."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp import Box, Controller, ControllerConfig, Sphere
from swqp.geometry.table import ShapeTable
from swqp.modulation import CLEAR_LOOKAHEAD_S, ModulationParams, clear_goal_radius, modulate


def test_field_is_the_attractor_inside_the_ball_and_untouched_outside() -> None:
    sphere = Sphere([0.0, 0.0, 0.0], 0.2)
    goal = np.array([0.26, 0.0, 0.0])  # 6 cm from the sphere
    p = ModulationParams()
    rho = 0.05
    for x in ([0.275, 0.01, 0.0], [0.27, 0.0, 0.015]):  # within rho / 2 of the goal
        m = modulate(x, goal, [sphere], p, goal_clear_m=rho)
        np.testing.assert_array_equal(m.velocity, m.nominal)
        assert not np.allclose(modulate(x, goal, [sphere], p).velocity, m.nominal)
    for x in ([0.33, 0.0, 0.0], [0.22, 0.2, 0.0]):  # beyond rho
        np.testing.assert_array_equal(
            modulate(x, goal, [sphere], p, goal_clear_m=rho).velocity,
            modulate(x, goal, [sphere], p).velocity,
        )
    x = np.array([0.30, 0.0, 0.0])  # 4 cm from the goal: a blend of the two
    plain = modulate(x, goal, [sphere], p)
    blended = modulate(x, goal, [sphere], p, goal_clear_m=rho).velocity
    t = 2.0 - 2.0 * 0.04 / rho
    beta = t * t * (3 - 2 * t)
    np.testing.assert_allclose(blended, (1 - beta) * plain.velocity + beta * plain.nominal)


def test_field_is_continuous_across_the_ball() -> None:
    sphere = Sphere([0.0, 0.0, 0.0], 0.2)
    goal = np.array([0.25, 0.0, 0.0])
    radii = np.linspace(0.0, 0.08, 801)
    v = np.array(
        [modulate(goal + [r, 0.02, 0.0], goal, [sphere], goal_clear_m=0.05).velocity for r in radii]
    )
    assert np.abs(np.diff(v, axis=0)).max() < 2e-3  # 0.1 mm steps: no jump


def test_clear_goal_radius_is_the_free_distance() -> None:
    box = Box([0.0, 0.0, 0.0], [0.1, 0.1, 0.1])
    ball = Sphere([0.5, 0.0, 0.0], 0.05, velocity=[0.0, 0.0, 0.01])
    raw = ShapeTable([box, ball], np.zeros(2))
    goal = np.array([0.0, 0.0, 0.14])  # 4 cm above the box
    assert clear_goal_radius(goal, raw, 0.02, 0.05) == pytest.approx(0.02)
    assert clear_goal_radius(goal, raw, 0.0, 0.03) == pytest.approx(0.03)  # capped
    assert clear_goal_radius(goal, raw, 0.02, 0.0) == 0.0  # disabled
    assert clear_goal_radius(np.zeros(3), raw, 0.02, 0.05) == 0.0  # inside the box
    near_ball = np.array([0.5, 0.0, 0.11])  # 6 cm from a ball moving at 1 cm/s
    expected = 0.06 - CLEAR_LOOKAHEAD_S * 0.01 - 0.02
    assert clear_goal_radius(near_ball, raw, 0.02, 0.05) == pytest.approx(expected)


def test_config_rejects_a_negative_ball() -> None:
    with pytest.raises(swqp.InvalidInputError, match="goal_clear_m"):
        ControllerConfig(goal_clear_m=-0.01)


def _reach_time(clear_m: float) -> tuple[float, float]:
    """A goal 8 cm above a box (inside its 10 cm margin): (time to within 1 cm, least
    link clearance) on the Panda, kinematically integrated."""
    panda = swqp.Panda()
    q = panda.q_nominal.copy()
    panda.forward(q)
    goal = panda.ee_position() + np.array([0.1, 0.1, -0.15])
    box = Box(goal - [0.0, 0.0, 0.13], [0.12, 0.12, 0.05])
    ctrl = Controller(panda, mode="starworld", config=ControllerConfig(goal_clear_m=clear_m))
    clearance = np.inf
    for i in range(600):
        cmd = ctrl.step(q, goal, [box], 0.01)
        clearance = min(clearance, cmd.clearance)
        q = q + cmd.qdot * 0.01
        panda.forward(q)
        if np.linalg.norm(panda.ee_position() - goal) < 0.01:
            return i * 0.01, clearance
    return np.inf, clearance


def test_goal_next_to_an_obstacle_is_reached_at_the_attractors_rate() -> None:
    cfg = ControllerConfig()
    with_ball, clear_with = _reach_time(cfg.goal_clear_m)
    crawl, clear_without = _reach_time(0.0)
    assert with_ball < 0.7 * crawl
    assert min(clear_with, clear_without) >= cfg.link_clearance_m - cfg.constraint_tolerance
