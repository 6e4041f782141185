"""Which randomized instances a campaign keeps: the rejection rules of the generators.

An instance is rejected, and drawn again, only when the task itself is broken:

* ``"start_collision"`` -- at t = 0 a link collision capsule of the start
  configuration touches an *inflated* obstacle (signed distance <= 0): the
  controller would start inside its own safety margin;
* ``"goal_collision"`` -- the goal lies inside an inflated obstacle at some time
  of the trial. Static obstacles are checked once; moving ones at every
  :data:`GOAL_CHECK_DT_S` over ``[0, timeout_s]``;
* ``"goal_unreachable"`` -- the goal is farther than :data:`MAX_REACH_M` from the
  shoulder (joint 2 axis) at :data:`SHOULDER_M`.

Nothing else is filtered: hard instances, ones where the straight line is
blocked or the goal is enclosed for a while, stay in the campaign.
"""

from __future__ import annotations

import math

import numpy as np

from swqp.metrics import capsule_clearance
from swqp.scenario import Scenario

#: position of the Panda's shoulder (joint 2 axis) in the base frame, m
SHOULDER_M = np.array([0.0, 0.0, 0.333])
#: farthest reachable goal from the shoulder, m (the Panda's reach is ~0.855 m
#: to the flange; 0.78 m leaves room for the hand and a non-singular posture)
MAX_REACH_M = 0.78
#: time step at which the goal is checked against moving obstacles, s
GOAL_CHECK_DT_S = 0.01

#: every rejection reason :func:`rejection_reason` can return
REJECTION_REASONS = ("start_collision", "goal_collision", "goal_unreachable")


def start_clearance(scenario: Scenario, robot: object) -> float:
    """Smallest signed distance, m, between the start's link capsules and the inflated
    obstacles at t = 0 (``inf`` without obstacles).

    Args:
        scenario: the instance.
        robot: a :class:`swqp.Panda` (its kinematic state is changed).
    """
    robot.forward(scenario.start_q)
    p0, p1 = robot.capsule_segments()
    return capsule_clearance(p0, p1, robot.capsule_radii, scenario.inflated_obstacles_at(0.0))


def goal_clearance(scenario: Scenario, dt_s: float = GOAL_CHECK_DT_S) -> float:
    """Smallest signed distance, m, of the goal to any inflated obstacle over the trial.

    A moving obstacle keeps its shape and orientation, so its signed distance at
    time t is that of the obstacle at t = 0 at the point ``goal - (c(t) - c(0))``;
    all times are checked in one vectorised call per obstacle.
    """
    goal = np.asarray(scenario.goal, dtype=float)
    times = np.arange(0.0, scenario.timeout_s + 0.5 * dt_s, dt_s)
    best = math.inf
    for obstacle, motion in scenario.obstacles:
        inflated = obstacle.inflated(scenario.margin_m)
        if motion.is_static:
            points = goal[None, :]
        else:
            shift = np.array([motion.position(t) for t in times]) - obstacle.center
            points = goal[None, :] - shift
        best = min(best, float(np.min(inflated.signed_distance(points))))
    return best


def goal_reach(scenario: Scenario) -> float:
    """Distance of the goal from the shoulder :data:`SHOULDER_M`, m."""
    return float(np.linalg.norm(np.asarray(scenario.goal) - SHOULDER_M))


def rejection_reason(scenario: Scenario, robot: object) -> str | None:
    """The first rule of this module the instance breaks, or ``None`` when it is kept.

    Args:
        scenario: the instance.
        robot: a :class:`swqp.Panda` used for the start's capsules.

    Returns:
        ``None``, or one of :data:`REJECTION_REASONS`.
    """
    if goal_reach(scenario) > MAX_REACH_M:
        return "goal_unreachable"
    if start_clearance(scenario, robot) <= 0.0:
        return "start_collision"
    if goal_clearance(scenario) <= 0.0:
        return "goal_collision"
    return None
