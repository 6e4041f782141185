"""The whole-body differential-IK QP: tasks (objective), limits, distance rows, back-ends."""

from swqp.qp.distance import Pairs, distance_rows, link_pairs, pair_distances
from swqp.qp.limits import joint_box
from swqp.qp.problem import DistanceRows, JointBox, Objective, QpProblem
from swqp.qp.solvers import (
    DaqpBackend,
    OsqpBackend,
    QpSolution,
    QpsolversBackend,
    make_backend,
    solve,
)
from swqp.qp.tasks import (
    BodyRepulsion,
    Damping,
    EndEffectorVelocity,
    JointRecovery,
    Kinematics,
    LinkSidestep,
    NullSpacePosture,
    OrientationHold,
    null_space_projector,
    rotation_error,
    total_objective,
)

__all__ = [
    "BodyRepulsion",
    "DaqpBackend",
    "Damping",
    "DistanceRows",
    "EndEffectorVelocity",
    "JointBox",
    "JointRecovery",
    "LinkSidestep",
    "Kinematics",
    "NullSpacePosture",
    "Objective",
    "OrientationHold",
    "OsqpBackend",
    "Pairs",
    "QpProblem",
    "QpSolution",
    "QpsolversBackend",
    "distance_rows",
    "joint_box",
    "link_pairs",
    "make_backend",
    "null_space_projector",
    "pair_distances",
    "rotation_error",
    "solve",
    "total_objective",
]
