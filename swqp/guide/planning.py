"""One plan of the global guide: a collision-free joint path to a goal pose among the
static obstacles (docs/design.md §9).

:func:`plan` runs in the guide's worker process (:mod:`swqp.guide.worker`), never in a
control tick. It

1. finds **goal configurations**: damped least-squares IK of the goal pose (position,
   and rotation when given) from the start, the nominal posture and random seeds,
   kept when their links clear every obstacle by the planning clearance;
2. **plans** a joint path from the start to the goal configuration nearest the start
   with OMPL's RRT-Connect, every state checked by :class:`Clearance` (link capsules
   against the obstacles, and the robot's self-collision pairs);
3. **shortens and smooths** it (OMPL's path simplifier: vertex reduction, shortcuts,
   B-spline smoothing, all re-checked) and resamples it every
   :data:`WAYPOINT_SPACING_RAD`, with the tool's position and rotation at each waypoint.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from swqp.ik import Clearance, goal_configurations

#: spacing of the returned path's waypoints in joint space, rad
WAYPOINT_SPACING_RAD = 0.05
#: OMPL checks motions every this fraction of the joint space's extent (about 0.03 rad
#: for a 7-joint arm)
CHECK_RESOLUTION = 0.004
#: goal configurations are sought this much further inside the joint limits than the
#: joint margin first, rad: the joint box brakes a joint near its margin band, so a goal
#: at the band's edge is slow to reach
LIMIT_ROOM_RAD = 0.05
#: within this of the start or the goal configuration (max-norm, rad) a state may be as
#: near the obstacles as that end is (less 1 mm), when it is nearer than the clearance
END_BALL_RAD = 0.3


@dataclass(frozen=True)
class PlanRequest:
    """What the controller asks the worker (all picklable).

    Attributes:
        q_start: (nv,) rad. goal: (3,) tool position, m. rotation: (3, 3) tool
            rotation, or ``None`` (position only).
        obstacles: the static obstacles (uninflated) to plan among.
        clearance_m: planned link capsules keep this from every obstacle, m (less
            where the start or the goal is nearer: :func:`plan`).
        self_clearance_m: capsules of a self-collision pair keep this apart, m.
        joint_margin_rad: planned joints keep this inside their limits, rad.
        time_s: the planner's time budget, s. seed: of OMPL's and the IK's sampling.
    """

    q_start: np.ndarray
    goal: np.ndarray
    rotation: np.ndarray | None
    obstacles: tuple
    clearance_m: float
    self_clearance_m: float
    joint_margin_rad: float
    time_s: float
    seed: int


@dataclass(frozen=True)
class Plan:
    """A planner's answer.

    Attributes:
        found: whether ``path`` leads from the start to a goal configuration.
        reason: why not (``""`` when found).
        path: (k, nv) joint waypoints, rad, every :data:`WAYPOINT_SPACING_RAD`.
        tool: (k, 3) the tool's positions at them, m; rotations: (k, 3, 3).
        q_goal: (nv,) the goal configuration (``None`` when none was found).
        clearance_m: the clearance the path was planned with, m.
        ik_s, plan_s: time spent in IK and in planning + smoothing, s.
    """

    found: bool
    reason: str
    path: np.ndarray
    tool: np.ndarray
    rotations: np.ndarray
    q_goal: np.ndarray | None
    clearance_m: float
    ik_s: float
    plan_s: float

    @classmethod
    def failed(cls, reason: str, nv: int, ik_s: float = 0.0, plan_s: float = 0.0) -> Plan:
        empty = np.zeros((0, nv))
        return cls(False, reason, empty, np.zeros((0, 3)), np.zeros((0, 3, 3)), None, 0.0,
                   ik_s, plan_s)  # fmt: skip


def plan(robot: object, request: PlanRequest) -> Plan:
    """The path of ``request`` (module docstring), or why there is none."""
    from ompl import base as ob  # noqa: PLC0415  (the optional extra swqp[guide])
    from ompl import geometric as og  # noqa: PLC0415
    from ompl import util as ou  # noqa: PLC0415

    nv = robot.nv
    t0 = time.perf_counter()
    clearance = Clearance(robot, request.obstacles, request.self_clearance_m)
    start_clear = clearance(request.q_start)
    if start_clear < 0.0:
        return Plan.failed("start_in_collision", nv)
    rng = np.random.default_rng(request.seed)
    goals: list = []
    for margin in (request.joint_margin_rad + LIMIT_ROOM_RAD, request.joint_margin_rad):
        goals = sorted(goals + goal_configurations(
            robot, request.goal, request.rotation, request.q_start, clearance, rng,
            request.clearance_m, margin,
        ), key=lambda g: g[1] < request.clearance_m)  # fmt: skip
        if goals and goals[0][1] >= request.clearance_m:
            break
    ik_s = time.perf_counter() - t0
    if not goals:
        return Plan.failed("no_goal_configuration", nv, ik_s)
    q_goal, goal_clear = goals[0]
    valid = _validity(clearance, request, q_goal, start_clear, goal_clear)

    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(request.seed) % (2**31 - 1) + 1)
    space = ob.RealVectorStateSpace(nv)
    bounds = ob.RealVectorBounds(nv)
    low, high = _box(robot, request)
    for i in range(nv):  # the box holds the start and the goal
        bounds.setLow(i, float(min(low[i], request.q_start[i], q_goal[i])))
        bounds.setHigh(i, float(max(high[i], request.q_start[i], q_goal[i])))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    setup.setStateValidityChecker(lambda s: valid(np.array([s[i] for i in range(nv)])))
    setup.getSpaceInformation().setStateValidityCheckingResolution(CHECK_RESOLUTION)
    start, goal = space.allocState(), space.allocState()
    for i in range(nv):
        start[i] = float(request.q_start[i])
        goal[i] = float(q_goal[i])
    setup.setStartAndGoalStates(start, goal)
    setup.setPlanner(og.RRTConnect(setup.getSpaceInformation()))
    t1 = time.perf_counter()
    setup.solve(request.time_s)
    if not setup.haveExactSolutionPath():
        return Plan.failed("no_path", nv, ik_s, time.perf_counter() - t1)
    setup.simplifySolution(max(0.1, 0.25 * request.time_s))
    path = setup.getSolutionPath()
    count = path.getStateCount()
    states = np.array([[path.getState(k)[i] for i in range(nv)] for k in range(count)])
    waypoints = _resampled(states, WAYPOINT_SPACING_RAD)
    tool = np.empty((len(waypoints), 3))
    rotations = np.empty((len(waypoints), 3, 3))
    for k, q in enumerate(waypoints):
        robot.forward(q)
        tool[k] = robot.ee_position()
        rotations[k] = robot.ee_rotation()
    used = min(request.clearance_m, start_clear - 1e-3, goal_clear - 1e-3)
    return Plan(True, "", waypoints, tool, rotations, q_goal, max(used, 0.0), ik_s,
                time.perf_counter() - t1)  # fmt: skip


def _validity(
    clearance: Clearance, request: PlanRequest, q_goal: np.ndarray, start_clear: float,
    goal_clear: float,
):  # fmt: skip
    """The planner's state check: inside the joint box of :func:`_box` and
    ``clearance_m`` clear; within :data:`END_BALL_RAD` of an end that is nearer an
    obstacle or a joint limit, as clear as that end (less 1 mm) and anywhere inside the
    joint limits."""
    need = request.clearance_m
    low, high = _box(clearance.robot, request)
    ends = [(e, min(c - 1e-3, need)) for e, c in ((request.q_start, start_clear),
                                                   (q_goal, goal_clear))]  # fmt: skip

    def valid(q: np.ndarray) -> bool:
        near = [lo for e, lo in ends if float(np.abs(q - e).max()) < END_BALL_RAD]
        inside = bool((q >= low).all() and (q <= high).all())
        if not inside and not near:
            return False
        gap = clearance(q)
        return (inside and gap >= need) or any(gap >= lo for lo in near)

    return valid


def _box(robot: object, request: PlanRequest) -> tuple[np.ndarray, np.ndarray]:
    """The joints' box away from the ends: the limits less the joint margin."""
    return robot.q_min + request.joint_margin_rad, robot.q_max - request.joint_margin_rad


def _resampled(states: np.ndarray, spacing: float) -> np.ndarray:
    """The polyline through ``states`` (k, nv) sampled every ``spacing`` (max-norm), its
    corners kept."""
    out = [states[0]]
    for a, b in zip(states[:-1], states[1:], strict=True):
        count = max(1, math.ceil(float(np.abs(b - a).max()) / spacing))
        for j in range(1, count + 1):
            out.append(a + (b - a) * (j / count))
    return np.array(out)
