"""The tick's QP from what the stages made (docs/design.md §5): the tasks' objective
with the config's weights, the rate-limited joint box, the obstacle rows and the
self-collision rows; and the rows against a grasp target."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swqp.config import ControllerConfig
from swqp.qp import (
    BodyRepulsion,
    Damping,
    DistanceRows,
    EndEffectorVelocity,
    JointBox,
    JointRecovery,
    Kinematics,
    LinkSidestep,
    NullSpacePosture,
    OrientationHold,
    QpProblem,
    distance_rows,
    link_pairs,
    total_objective,
)
from swqp.qp.self_collision import self_collision_rows
from swqp.robots.base import RobotModel
from swqp.sets import SetPack


@dataclass(frozen=True)
class TickTargets:
    """What the controller chose for this tick's tasks: the posture and rotation targets
    and weights, and the links' repulsion weight.

    Attributes:
        posture: (nv,) the posture target, rad; posture_weight its weight.
        rotation: (3, 3) the tool's rotation target; rotation_weight its weight.
        pose_share: in [0, 1], the share of the posture in the null space of the tool's
            twist (:class:`~swqp.qp.NullSpacePosture`): 1 where a pose goal's rotation is
            tracked in full, 0 without one.
        repulsion_weight: the links' repulsion from the obstacles.
        long_way: turn to ``rotation`` the long way round (:func:`swqp.qp.tasks.long_way_round`).
    """

    posture: np.ndarray
    posture_weight: float
    rotation: np.ndarray
    rotation_weight: float
    pose_share: float
    repulsion_weight: float
    long_way: bool = False


def tick_problem(
    robot: RobotModel,
    cfg: ControllerConfig,
    q: np.ndarray,
    rotation: np.ndarray,
    v_des: np.ndarray,
    box: JointBox,
    rows: DistanceRows,
    safety: float,
    factor: float,
    segments: tuple[np.ndarray, np.ndarray],
    self_pairs: np.ndarray,
    targets: TickTargets,
    dt: float,
) -> QpProblem:
    """The tick's QP (module docstring); the tasks see only the obstacle rows, and every
    task target is faded by the settling ``factor``."""
    influence = cfg.influence_distance_m
    t = targets
    tasks = (
        EndEffectorVelocity(v_des, cfg.tracking_weight),
        OrientationHold(t.rotation, t.rotation_weight, factor * cfg.orientation_gain, t.long_way),
        NullSpacePosture(t.posture, t.posture_weight, factor * cfg.posture_gain, t.pose_share),
        JointRecovery(box, cfg.joint_recovery_weight, cfg.joint_recovery_gain),
        Damping(cfg.damping_weight),
        BodyRepulsion(rows, factor * t.repulsion_weight, safety, influence),
        LinkSidestep(rows.sidestep, cfg.sidestep_weight, cfg.sidestep_gain, safety, influence),
    )
    kin = Kinematics.of(q, robot.ee_jacobian(), rotation)
    self_rows = self_collision_rows(
        robot, segments, self_pairs, cfg.self_clearance_m, cfg.self_influence_distance_m,
        cfg.damper_gain / cfg.influence_distance_m, dt,
    )  # fmt: skip
    return QpProblem(total_objective(kin, tasks), box, rows.stacked(self_rows), cfg.slack_weight)


def target_rows(
    robot: RobotModel,
    cfg: ControllerConfig,
    pack: SetPack,
    rows: DistanceRows,
    clearance: float,
    segments: tuple[np.ndarray, np.ndarray],
    dt: float,
) -> tuple[DistanceRows, float]:
    """``rows`` with those against a grasp target (``pack``: its exact set grown by the
    margin): the grasp capsules keep its real shape (distance >= 0), the other links the
    link clearance; the clearance of those other links joins ``clearance``."""
    grasp = getattr(robot, "grasp_capsules", np.zeros(len(robot.capsule_radii), bool))
    influence = cfg.influence_distance_m
    for holding, safety in ((False, cfg.link_clearance_m - cfg.margin_m), (True, -cfg.margin_m)):
        mask = robot.capsule_movable & (grasp if holding else ~grasp)
        pairs = link_pairs(segments, robot.capsule_radii, mask, pack, safety + influence)
        rows = rows.stacked(
            distance_rows(robot, segments, pairs, pack, safety, influence, cfg.damper_gain, dt)
        )
        if not holding and pairs.distance.size:  # the grasp may be nearer than clearance
            clearance = min(clearance, float(pairs.distance.min()) + cfg.margin_m)
    return rows, clearance
