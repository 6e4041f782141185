"""Work-cell families: a Panda reaching to pick objects from shelves, tables and cages.

**table**, **shelf**, **cage**, **cell** (a table with a shelf beside it) build the
furniture of :mod:`swqp.campaign.workcells` (boards 2 cm thick, table tops 3-4 cm,
cans, boxes and balls on them; sizes and placement random within the ranges there).
Every obstacle is static, except in **shelf_sweep**: a shelf with a ball sweeping across
its front at the goal's height, to and fro (:func:`sweeping_ball`), across the way in;
and **table_under**: a table whose top is 0.40-0.55 m above the base, the arm starting
with its tool under the top (:func:`under_start`) and picking from above it.

* goal: a pre-grasp pose of one of the objects, chosen at random
  (:func:`pre_grasp`): the tool centre point 6-10 cm off the object with the hand
  pointing at it, from above, or from the robot's side when a board is over the
  object (shelves). The goal lies within the object's 0.10 m inflation, and in
  shelves often within a board's: the controller's goal-aware inflation
  (docs/design.md §3.1) must make room for it; the rotation is a pose goal
  (``Scenario.goal_rotation``). Success is the issue's target: the tool centre
  point within :data:`SUCCESS_TOL_M` of the goal and the tool's rotation within
  :data:`SUCCESS_TOL_RAD` of the goal's;
* start: the ready pose (``robot.q_nominal``), every joint ± 0.15 rad (``table_under``:
  :func:`under_start`).

Rejections (drawn again from the same stream): ``start_collision`` when a link capsule
of the start is closer than :data:`START_CLEARANCE_M` to a real obstacle (in a work
cell a start near the furniture is normal; inside the 2 cm link clearance it is not);
``start_not_under`` (``table_under``) when no start with the tool under the top was
found; ``goal_collision`` when the goal is closer than :data:`GOAL_CLEARANCE_M` to a real
obstacle (no room for the hand); ``goal_pose_in_collision`` when no configuration of the
arm takes the goal pose with every link :data:`GOAL_POSE_CLEARANCE_M` clear of the
furniture and the objects (:func:`swqp.ik.goal_configurations`, seeded); ``goal_unreachable``
as for every family. Margin 0.10 m, timeout :data:`TIMEOUT_S`.
"""

from __future__ import annotations

import numpy as np

from swqp.campaign import workcells
from swqp.campaign.validity import MAX_REACH_M, SHOULDER_M, goal_reach
from swqp.config import SELF_CLEARANCE_M
from swqp.geometry import Sphere
from swqp.ik import Clearance, goal_configurations
from swqp.metrics import capsule_clearance
from swqp.motion import SinusoidalMotion
from swqp.robots import Panda
from swqp.scenario import Scenario

#: the work-cell families, in the order of the tables
WORKCELL_FAMILIES = ("table", "shelf", "cage", "cell", "shelf_sweep", "table_under")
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
#: some configuration at the goal pose keeps every link this far from every obstacle, m
#: (the controller's link clearance)
GOAL_POSE_CLEARANCE_M = 0.02
#: height of the pre-grasp goal above the object's top, m
PRE_GRASP_M = (0.06, 0.10)
#: furniture this close above an object makes its pre-grasp a side approach, m
OVERHEAD_M = 0.40
#: spread of the start about the ready pose, rad
START_SPREAD_RAD = 0.15
#: ``shelf_sweep``: the ball's radius, m, its peak speed, m/s, and how far in front of
#: the shelf it sweeps, m
SWEEP_RADIUS_M = (0.05, 0.08)
SWEEP_SPEED_MPS = (0.10, 0.25)
SWEEP_FRONT_M = (0.08, 0.15)
#: ``table_under``: height of the table top above the base, m
UNDER_TOP_M = (0.40, 0.55)


def draw(family: str, rng: np.random.Generator, robot: Panda) -> Scenario:
    """One draw of ``family`` (not yet checked by :func:`rejection_reason`)."""
    under = family == "table_under"
    furniture = workcells.table(rng, height=UNDER_TOP_M) if under else (
        workcells.KINDS[family.removesuffix("_sweep")](rng)
    )  # fmt: skip
    spread = rng.uniform(-START_SPREAD_RAD, START_SPREAD_RAD, robot.nv)
    start_q = np.clip(robot.q_nominal + spread, robot.q_min + 0.05, robot.q_max - 0.05)
    target = furniture.objects[int(rng.integers(len(furniture.objects)))]
    goal, rotation = pre_grasp(target, furniture.parts, rng.uniform(*PRE_GRASP_M))
    if under and np.linalg.norm(goal - SHOULDER_M) <= MAX_REACH_M:  # else rejected anyway
        start_q = under_start(furniture, rng, robot)
    obstacles: list = list(furniture.obstacles)  # static: Scenario gives each no motion
    if family.endswith("_sweep"):
        obstacles.append(sweeping_ball(furniture, goal, rng))
    return Scenario(
        name=family,
        description=f"pre-grasp of an object in a {furniture.kind} "
        f"({len(furniture.parts)} parts, {len(furniture.objects)} objects)",
        start_q=start_q,
        goal=goal,
        obstacles=tuple(obstacles),
        margin_m=0.10,
        timeout_s=TIMEOUT_S,
        success_tol_m=SUCCESS_TOL_M,
        success_tol_rad=SUCCESS_TOL_RAD,
        goal_rotation=rotation,
    )


def under_start(
    furniture: workcells.Furniture, rng: np.random.Generator, robot: Panda
) -> np.ndarray:
    """``table_under``'s start: the tool under the table top, 0-15 cm in from its near
    edge and 8-18 cm below it, the arm :data:`START_CLEARANCE_M` clear of everything
    (seeded collision-free IK of the position, up to three points tried); the ready pose
    when none is found (then rejected: ``start_not_under``)."""
    toward = np.array([np.cos(furniture.yaw), np.sin(furniture.yaw), 0.0])
    top = furniture.parts[0]
    bottom = -float(top.support(np.array([[0.0, 0.0, -1.0]]))[0])
    near = -float(top.support(-toward[None, :])[0])
    clearance = Clearance(robot, tuple(furniture.obstacles), SELF_CLEARANCE_M)
    for _ in range(3):
        tool = (near + rng.uniform(0.0, 0.15)) * toward
        tool[2] = bottom - rng.uniform(0.08, 0.18)
        found = goal_configurations(robot, tool, None, robot.q_nominal, clearance, rng,
                                    START_CLEARANCE_M, keep=1)  # fmt: skip
        if found and found[0][1] >= START_CLEARANCE_M:
            return found[0][0]
    return robot.q_nominal.copy()


def sweeping_ball(
    furniture: workcells.Furniture, goal: np.ndarray, rng: np.random.Generator
) -> tuple[Sphere, SinusoidalMotion]:
    """A ball sweeping across the furniture's front at the goal's height, from beyond
    one side to beyond the other and back (``shelf_sweep``): it crosses the way in."""
    radius = rng.uniform(*SWEEP_RADIUS_M)
    toward = np.array([np.cos(furniture.yaw), np.sin(furniture.yaw), 0.0])
    lateral = np.array([-toward[1], toward[0], 0.0])
    front = min(-float(p.support(-toward[None, :])[0]) for p in furniture.parts)
    middle = (front - rng.uniform(*SWEEP_FRONT_M)) * toward + np.array([0.0, 0.0, goal[2]])
    sides = np.array([lateral, -lateral])
    half = max(float(p.support(sides).max()) for p in furniture.parts) + radius + 0.10
    side = 1.0 if rng.random() < 0.5 else -1.0
    start = middle - side * half * lateral
    speed = rng.uniform(*SWEEP_SPEED_MPS)
    # p(t) = start + A (1 - cos(w t)): from one end to the other, peak speed |A| w
    motion = SinusoidalMotion(start, side * half * lateral, speed / (2.0 * np.pi * half),
                              -0.5 * np.pi)  # fmt: skip
    return Sphere(start, radius), motion


def pre_grasp(target: object, parts: tuple, distance: float) -> tuple[np.ndarray, np.ndarray]:
    """The pre-grasp pose of ``target``: the tool centre point ``distance`` off the
    object, the hand's approach axis (tool z) toward it and its fingers' closing axis
    (tool y) horizontal. From above when nothing of the furniture is within
    :data:`OVERHEAD_M` above the object; else (a shelf board over it) from the robot's
    side, horizontally, at the object's mid-height."""
    center = np.asarray(target.center, dtype=float)
    top = float(target.support(np.array([[0.0, 0.0, 1.0]]))[0])
    if not _covered(np.array([center[0], center[1], top]), list(parts)):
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


def _covered(point: np.ndarray, obstacles: list) -> bool:
    """Whether an obstacle is within :data:`OVERHEAD_M` straight above ``point``."""
    heights = point[2] + np.linspace(0.02, OVERHEAD_M, 20)
    column = np.column_stack([np.full(20, point[0]), np.full(20, point[1]), heights])
    return any(bool(o.contains(column).any()) for o in obstacles)


def rejection_reason(scenario: Scenario, robot: Panda) -> str | None:
    """The first rule (module docstring) the instance breaks, or ``None``."""
    if goal_reach(scenario) > MAX_REACH_M:
        return "goal_unreachable"
    real = [o for o, _ in scenario.obstacles]
    robot.forward(scenario.start_q)
    p0, p1 = robot.capsule_segments()
    if capsule_clearance(p0, p1, robot.capsule_radii, real) < START_CLEARANCE_M:
        return "start_collision"
    if scenario.name == "table_under" and not _covered(robot.ee_position(), real):
        return "start_not_under"
    goal = np.asarray(scenario.goal, dtype=float)[None, :]
    if min(float(o.signed_distance(goal)[0]) for o in real) < GOAL_CLEARANCE_M:
        return "goal_collision"
    static = tuple(o for o, motion in scenario.obstacles if motion.is_static)
    poses = goal_configurations(
        robot, goal[0], scenario.goal_rotation, np.asarray(scenario.start_q, dtype=float),
        Clearance(robot, static, SELF_CLEARANCE_M), np.random.default_rng(0),
        GOAL_POSE_CLEARANCE_M, keep=1,
    )  # fmt: skip
    if not poses or poses[0][1] < GOAL_POSE_CLEARANCE_M:
        return "goal_pose_in_collision"
    return None
