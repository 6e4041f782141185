"""The last stage of a tick: the QP's answer checked against every constraint, or a
command that brakes within the joint limits."""

from __future__ import annotations

import math
import time

import numpy as np

from swqp.command import (
    FLAG_INTERNAL_ERROR,
    STATUS_FALLBACK,
    STATUS_JOINT_RECOVERY,
    STATUS_SLACK,
    Command,
)
from swqp.qp import JointBox, QpProblem, joint_box, solve
from swqp.robots.base import RobotModel
from swqp.tick_input import TickInput


def tick_box(
    robot: RobotModel,
    tick: TickInput,
    joint_margin_rad: float,
    jerk: np.ndarray | None,
    accel_prev: np.ndarray,
    flags: set,
) -> JointBox:
    """The tick's rate-limited joint box (:func:`swqp.qp.joint_box`); a joint in its
    margin band, or pinned, flags ``"joint_limit_recovery"``."""
    box = joint_box(
        tick.q, tick.qdot_prev, tick.dt, robot.q_min, robot.q_max, robot.v_max,
        robot.a_max, joint_margin_rad, jerk, accel_prev,
    )  # fmt: skip
    if box.pinned.any() or box.recovering.any():
        flags.add(STATUS_JOINT_RECOVERY)
    return box


def checked_solution(
    problem: QpProblem,
    backend: object,
    qdot_prev: np.ndarray,
    tolerance: float,
    flags: set,
) -> tuple[np.ndarray, float]:
    """The QP's answer, checked, as (qdot, largest slack); the brake if it fails.

    Args:
        tolerance: largest constraint violation accepted (``constraint_tolerance``);
            a slack above it flags ``"distance_slack"``.
    """
    solution = solve(problem, backend)
    box = problem.box
    if solution.ok:
        qdot = np.clip(solution.qdot, box.lower, box.upper)
        _, violation = problem.residuals(qdot, solution.slack)
        if np.isfinite(qdot).all() and violation <= tolerance:
            slack = float(solution.slack.max()) if solution.slack.size else 0.0
            if slack > tolerance:
                flags.add(STATUS_SLACK)
            return qdot, slack
    flags.add(STATUS_FALLBACK)
    return brake(qdot_prev, box), 0.0


def brake(qdot_prev: np.ndarray, box: JointBox) -> np.ndarray:
    """Toward rest as fast as the box (which holds the rate limit) allows."""
    return np.clip(np.zeros_like(qdot_prev), box.lower, box.upper)


def emergency_brake(
    robot: RobotModel, q: np.ndarray, qdot_prev: np.ndarray, dt: float, joint_margin_rad: float
) -> np.ndarray:
    """The answer to an unexpected error in a tick: brake within the joint limits (the
    acceleration limits alone, if even the joint box fails); finite."""
    try:
        box = joint_box(
            q, qdot_prev, dt, robot.q_min, robot.q_max, robot.v_max, robot.a_max,
            joint_margin_rad,
        )  # fmt: skip
        qdot = brake(qdot_prev, box)
    except Exception:  # noqa: BLE001 - the limits alone, if even the box fails
        step = robot.a_max * dt
        qdot = np.sign(qdot_prev) * np.maximum(np.abs(qdot_prev) - step, 0.0)
    if not np.isfinite(qdot).all():
        qdot = np.zeros(robot.nv)
    return qdot


def braking_command(
    robot: RobotModel, tick: TickInput, joint_margin_rad: float, t_start: float
) -> Command:
    """The :class:`Command` answering an unexpected error in a tick: the
    :func:`emergency_brake`, flags ``"internal_error"`` and ``"solver_failure"``."""
    qdot = emergency_brake(robot, tick.q, tick.qdot_prev, tick.dt, joint_margin_rad)
    flags = (FLAG_INTERNAL_ERROR, STATUS_FALLBACK)
    return Command(
        qdot=qdot,
        ee_velocity=np.zeros(3),
        world=None,
        obstacles=(),
        status="+".join(flags),
        flags=flags,
        timings={"total": time.perf_counter() - t_start},
        min_distance=math.inf,
        clearance=math.inf,
        slack=0.0,
        active_pairs=0,
    )
