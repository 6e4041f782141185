"""End to end in MuJoCo: the real controller reaches goals without collision.

Every run here asserts the suite's safety contract: min clearance >= 0 against
the uninflated obstacles and no joint-limit violation.
"""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.scenario import Scenario


def _assert_safe(result):
    assert result.min_clearance >= 0.0, f"collision: clearance {result.min_clearance:.4f} m"
    assert result.joint_limit_violation == 0.0


def test_free_space_goal_is_reached():
    base = swqp.load_scenario("test")
    panda = swqp.Panda()
    panda.forward(np.asarray(base.start_q))
    goal = panda.ee_position() + np.array([0.0, 0.25, -0.1])
    free = Scenario(
        name="free",
        description="no obstacles",
        start_q=base.start_q,
        goal=goal,
        obstacles=[],
        timeout_s=10.0,
    )
    result = swqp.simulate(free, mode="raw", viewer="none")
    assert result.success and result.time_to_goal is not None and result.time_to_goal < 5.0
    assert result.path_ratio < 1.1
    _assert_safe(result)


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_single_sphere_scenario_goal_is_reached(mode):
    result = swqp.simulate(swqp.load_scenario("test"), mode=mode, viewer="none")
    assert result.success, result.to_dict()
    assert result.time_to_goal < 20.0
    _assert_safe(result)


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_wall_scenario_is_safe(mode):
    result = swqp.simulate(swqp.load_scenario("wall"), mode=mode, viewer="none")
    _assert_safe(result)
    if mode == "starworld":
        assert result.success and result.path_ratio <= 1.5
