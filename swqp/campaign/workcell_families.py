"""Work-cell families: a Panda reaching to pick objects from shelves, tables and cages.

**table**, **shelf**, **cage**, **cell** (a table with a shelf beside it) build the
furniture of :mod:`swqp.campaign.workcells` (boards 2 cm thick, table tops 3-4 cm,
cans, boxes and balls on them; sizes and placement random within the ranges there).
Every obstacle is static. (A start under a table top is not drawn: random and IK
samples of the Panda under a top 0.15-0.45 m above its base, 3 cm clear of it, were
found for almost no table.)

* goal: a pre-grasp pose of one of the objects, chosen at random
  (:func:`pre_grasp`): the tool centre point 6-10 cm off the object with the hand
  pointing at it, from above, or from the robot's side when a board is over the
  object (shelves). The goal lies within the object's 0.10 m inflation, and in
  shelves often within a board's: the controller's goal-aware inflation
  (docs/design.md §3.1) must make room for it; the rotation is a pose goal
  (``Scenario.goal_rotation``). Success is the issue's target: the tool centre
  point within :data:`SUCCESS_TOL_M` of the goal and the tool's rotation within
  :data:`SUCCESS_TOL_RAD` of the goal's;
* start: the ready pose (``robot.q_nominal``), every joint ± 0.15 rad.

Rejections (drawn again from the same stream): ``start_collision`` when a link capsule
of the start is closer than :data:`START_CLEARANCE_M` to a real obstacle (in a work
cell a start near the furniture is normal; inside the 2 cm link clearance it is not);
``goal_collision`` when the goal is closer than :data:`GOAL_CLEARANCE_M` to a real
obstacle (no room for the hand); ``goal_unreachable`` as for every family. Margin
0.10 m, timeout :data:`TIMEOUT_S`.
"""

from __future__ import annotations

import numpy as np

from swqp.campaign import workcells
from swqp.campaign.validity import MAX_REACH_M, goal_reach
from swqp.metrics import capsule_clearance
from swqp.robots import Panda
from swqp.scenario import Scenario

#: the work-cell families, in the order of the tables
WORKCELL_FAMILIES = ("table", "shelf", "cage", "cell")
#: trial length of a work-cell instance, s
TIMEOUT_S = 40.0
#: a work-cell trial succeeds with the tool centre point this close to the goal, m
SUCCESS_TOL_M = 0.01
#: and the tool's rotation within this angle of the goal's, rad
SUCCESS_TOL_RAD = 0.1
#: a start's link capsules keep this far from every real obstacle, m
START_CLEARANCE_M = 0.03
#: a goal keeps this far from every real obstacle, m (room for the hand)
GOAL_CLEARANCE_M = 0.05
#: height of the pre-grasp goal above the object's top, m
PRE_GRASP_M = (0.06, 0.10)
#: furniture this close above an object makes its pre-grasp a side approach, m
OVERHEAD_M = 0.40
#: spread of the start about the ready pose, rad
START_SPREAD_RAD = 0.15


def draw(family: str, rng: np.random.Generator, robot: Panda) -> Scenario:
    """One draw of ``family`` (not yet checked by :func:`rejection_reason`)."""
    furniture = workcells.KINDS[family](rng)
    spread = rng.uniform(-START_SPREAD_RAD, START_SPREAD_RAD, robot.nv)
    start_q = np.clip(robot.q_nominal + spread, robot.q_min + 0.05, robot.q_max - 0.05)
    target = furniture.objects[int(rng.integers(len(furniture.objects)))]
    goal, rotation = pre_grasp(target, furniture.parts, rng.uniform(*PRE_GRASP_M))
    return Scenario(
        name=family,
        description=f"pre-grasp of an object in a {furniture.kind} "
        f"({len(furniture.parts)} parts, {len(furniture.objects)} objects)",
        start_q=start_q,
        goal=goal,
        obstacles=tuple(furniture.obstacles),  # static: Scenario gives each no motion
        margin_m=0.10,
        timeout_s=TIMEOUT_S,
        success_tol_m=SUCCESS_TOL_M,
        success_tol_rad=SUCCESS_TOL_RAD,
        goal_rotation=rotation,
    )


def pre_grasp(target: object, parts: tuple, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """The pre-grasp pose of ``target``: the tool centre point ``distance`` off the
    object, the hand's approach axis (tool z) toward it and its fingers' closing axis
    (tool y) horizontal. From above when nothing of the furniture is within
    :data:`OVERHEAD_M` above the object; else (a shelf board over it) from the robot's
    side, horizontally, at the object's mid-height."""
    center = np.asarray(target.center, dtype=float)
    top = float(target.support(np.array([[0.0, 0.0, 1.0]]))[0])
    heights = top + np.linspace(0.02, OVERHEAD_M, 8)
    column = np.column_stack([np.full(8, center[0]), np.full(8, center[1]), heights])
    covered = any(bool(part.contains(column).any()) for part in parts)
    if not covered:
        approach = np.array([0.0, 0.0, -1.0])
        side = np.array([center[0], center[1], 0.0])
        side = side / max(float(np.linalg.norm(side)), 1e-9)
        x_axis = np.cross(np.cross(approach, side), approach)  # horizontal, toward the object
        goal = np.array([center[0], center[1], top + distance])
    else:
        approach = np.array([center[0], center[1], 0.0])
        approach = approach / max(float(np.linalg.norm(approach)), 1e-9)
        x_axis = np.array([0.0, 0.0, -1.0])
        reach = float(target.support(approach[None, :])[0]) - float(center @ approach)
        goal = center - (reach + distance) * approach
    x_axis = x_axis / float(np.linalg.norm(x_axis))
    rotation = np.column_stack([x_axis, np.cross(approach, x_axis), approach])
    return goal, rotation


def rejection_reason(scenario: Scenario, robot: Panda) -> str | None:
    """The first rule (module docstring) the instance breaks, or ``None``."""
    if goal_reach(scenario) > MAX_REACH_M:
        return "goal_unreachable"
    real = [o for o, _ in scenario.obstacles]
    robot.forward(scenario.start_q)
    p0, p1 = robot.capsule_segments()
    if capsule_clearance(p0, p1, robot.capsule_radii, real) < START_CLEARANCE_M:
        return "start_collision"
    goal = np.asarray(scenario.goal, dtype=float)[None, :]
    if min(float(o.signed_distance(goal)[0]) for o in real) < GOAL_CLEARANCE_M:
        return "goal_collision"
    return None
