"""The whole-body differential-IK QP: objective, joint limits, distance dampers, back-ends."""

from swqp.qp.distance import Pairs, distance_rows, pair_distances
from swqp.qp.limits import joint_velocity_bounds
from swqp.qp.objective import (
    body_repulsion,
    null_space_projector,
    rotation_error,
    tick_objective,
    tracking_objective,
)
from swqp.qp.problem import DistanceRows, JointBounds, Objective, QpProblem
from swqp.qp.solver import OsqpWorkspace, QpSolution, QpsolversBackend, make_backend

__all__ = [
    "DistanceRows",
    "JointBounds",
    "Objective",
    "Pairs",
    "OsqpWorkspace",
    "QpProblem",
    "QpSolution",
    "QpsolversBackend",
    "body_repulsion",
    "distance_rows",
    "joint_velocity_bounds",
    "make_backend",
    "null_space_projector",
    "pair_distances",
    "rotation_error",
    "tick_objective",
    "tracking_objective",
]
