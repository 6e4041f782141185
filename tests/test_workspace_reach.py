"""The end effector's field is bounded by what the arm reaches: in ``"starworld"`` mode
the default workspace boundary is a ball of the arm's reach (``Controller.reach_m``,
from its kinematics) about the shoulder, not a fixed 0.9 m ball."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp import Controller, ControllerConfig


@pytest.fixture(scope="module")
def panda():
    return swqp.Panda()


def test_the_default_boundary_is_the_arms_reach_and_the_radius_an_override(panda):
    ctrl = Controller(panda, mode="starworld")
    np.testing.assert_allclose(ctrl.boundary.center, panda.workspace_center)
    np.testing.assert_allclose(ctrl.boundary.axes, ctrl.reach_m)
    assert 0.93 < ctrl.reach_m < 1.0  # the Panda's 0.855 m arm plus its hand, from the shoulder
    fixed = Controller(panda, mode="starworld", config=ControllerConfig(workspace_radius_m=0.8))
    np.testing.assert_allclose(fixed.boundary.axes, 0.8)
    off = ControllerConfig(workspace_boundary=False)
    assert Controller(panda, mode="starworld", config=off).boundary is None
    assert Controller(panda, mode="raw").boundary is None
    with pytest.raises(swqp.InvalidInputError, match="workspace_boundary"):
        ControllerConfig(workspace_boundary=1)


def test_every_tool_point_the_arm_reaches_is_inside_the_boundary(panda):
    boundary = Controller(panda, mode="starworld").boundary
    rng = np.random.default_rng(3)
    points = []
    for q in rng.uniform(panda.q_min, panda.q_max, (2000, panda.nv)):
        panda.forward(q)
        points.append(panda.ee_position())
    points = np.asarray(points)
    assert boundary.contains(points).all()
    beyond_old = np.linalg.norm(points - panda.workspace_center, axis=1) > 0.9
    assert beyond_old.mean() > 0.05  # the former fixed ball left these out


def _distance_after(ctrl, panda, goal, ticks):
    q = panda.q_nominal.copy()
    for _ in range(ticks):
        q = q + ctrl.step(q, goal, [], 0.01).qdot * 0.01
    panda.forward(q)
    return float(np.linalg.norm(panda.ee_position() - goal))


def test_a_goal_the_arm_reaches_beyond_the_old_ball_is_reached(panda):
    goal = np.array([0.88, 0.25, 0.3])  # 0.915 m from the shoulder
    assert np.linalg.norm(goal - panda.workspace_center) > 0.9
    reach = Controller(panda, mode="starworld")
    assert _distance_after(reach, panda, goal, 2000) < 0.01
    old = Controller(panda, mode="starworld", config=ControllerConfig(workspace_radius_m=0.9))
    assert _distance_after(old, panda, goal, 1500) > 0.025  # held outside the 0.9 m ball
