"""Collision-free inverse kinematics: configurations of a robot arm that put its tool at
a pose with every link clear of the obstacles.

Used by the global guide (:mod:`swqp.guide`) for its goal configuration and by the
work-cell families (:mod:`swqp.campaign.workcell_families`), whose pre-grasp goals are
poses the arm can take without touching the furniture.
"""

from __future__ import annotations

import math

import numpy as np

from swqp.geometry.table import ShapeTable
from swqp.qp.self_collision import robot_self_pairs, self_distances
from swqp.qp.tasks import rotation_error

#: IK: seeds tried (the start, the nominal posture, then random), iterations per seed
IK_SEEDS, IK_ITERATIONS = 40, 150
#: IK: a goal configuration is within these of the goal pose, m and rad
IK_POSITION_TOL_M, IK_ROTATION_TOL_RAD = 2e-3, 0.02
#: IK: damping of the least squares, and the largest joint step of an iteration, rad
IK_DAMPING, IK_STEP_RAD = 0.05, 0.2
#: IK: goal configurations collected before the one nearest the start is chosen
IK_KEEP = 4
#: a goal configuration nearer an obstacle than this is not used, m
MIN_CLEARANCE_M = 0.005


class Clearance:
    """The smallest distance of a configuration's link capsules to the obstacles and of
    its self-collision pairs (less their required gap), m."""

    def __init__(self, robot: object, obstacles: tuple, self_clearance_m: float) -> None:
        self.robot = robot
        self.table = ShapeTable(list(obstacles)) if obstacles else None
        self.movable = np.flatnonzero(robot.capsule_movable)
        self.radii = np.ascontiguousarray(robot.capsule_radii, dtype=float)
        self.pairs = robot_self_pairs(robot)
        self.self_clearance_m = self_clearance_m

    def __call__(self, q: np.ndarray, reach_m: float = 0.1) -> float:
        """min(link-obstacle distance, self distance - self clearance), capped at
        ``reach_m``, m."""
        robot = self.robot
        robot.forward(q)
        p0, p1 = robot.capsule_segments()
        best = reach_m
        if self.table is not None:
            m = self.movable
            dist = self.table.capsule_pairs(p0[m], p1[m], self.radii[m], reach_m)[2]
            if dist.size:
                best = min(best, float(dist.min()))
        gaps = self_distances(p0, p1, self.radii, self.pairs, self.self_clearance_m + reach_m)
        if gaps.size:
            best = min(best, float(gaps.min()) - self.self_clearance_m)
        return best


def goal_configurations(
    robot: object,
    goal: np.ndarray,
    rotation: np.ndarray | None,
    q_start: np.ndarray,
    clearance: Clearance,
    rng: np.random.Generator,
    wanted_m: float,
    joint_margin_rad: float = 0.05,
    keep: int = IK_KEEP,
) -> list[tuple[np.ndarray, float]]:
    """IK solutions of the goal pose with their clearance (module docstring), at most
    ``keep`` of those at least :data:`MIN_CLEARANCE_M` clear: the ones clear by
    the planning clearance first, each group nearest the start first."""
    low = robot.q_min + joint_margin_rad
    high = robot.q_max - joint_margin_rad
    seeds = [np.clip(q_start, low, high), np.clip(robot.q_nominal, low, high)]
    found: list[tuple[np.ndarray, float]] = []
    for k in range(IK_SEEDS):
        seed = seeds[k] if k < len(seeds) else rng.uniform(low, high)
        q = solve_ik(robot, seed, goal, rotation, low, high)
        gap = -math.inf if q is None else clearance(q)
        if gap < MIN_CLEARANCE_M:
            continue
        found.append((q, gap))
        if sum(g >= wanted_m for _, g in found) >= keep:
            break
    return sorted(
        found,
        key=lambda s: (s[1] < wanted_m, float(np.abs(s[0] - q_start).max())),
    )


def solve_ik(
    robot: object,
    q: np.ndarray,
    goal: np.ndarray,
    rotation: np.ndarray | None,
    low: np.ndarray,
    high: np.ndarray,
) -> np.ndarray | None:
    """Damped least squares of the tool pose from ``q`` (rotation ``None``: the position
    only); the solution inside [low, high], or ``None`` after :data:`IK_ITERATIONS`."""
    q = q.copy()
    rows = 3 if rotation is None else 6
    eye = np.eye(rows) * IK_DAMPING**2
    for _ in range(IK_ITERATIONS):
        robot.forward(q)
        error = np.empty(rows)
        error[:3] = goal - robot.ee_position()
        if rotation is not None:
            error[3:] = rotation_error(rotation, robot.ee_rotation())
        close = float(np.linalg.norm(error[:3])) < IK_POSITION_TOL_M
        if close and (rotation is None or np.linalg.norm(error[3:]) < IK_ROTATION_TOL_RAD):
            return q
        jac = robot.ee_jacobian()[:rows]
        step = jac.T @ np.linalg.solve(jac @ jac.T + eye, error)
        largest = float(np.abs(step).max())
        if largest > IK_STEP_RAD:
            step *= IK_STEP_RAD / largest
        q = np.clip(q + step, low, high)
    return None
