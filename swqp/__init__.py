"""swqp: reactive, collision-free motion of robot arms among overlapping and moving obstacles."""

from swqp.errors import (
    InvalidInputError,
    InvalidObstacleError,
    RobotModelError,
    ScenarioError,
    SolverError,
    SwqpError,
    ViewerError,
)
from swqp.geometry import Obstacle, SegmentDistance, Sphere

__all__ = [
    "InvalidInputError",
    "InvalidObstacleError",
    "Obstacle",
    "RobotModelError",
    "ScenarioError",
    "SegmentDistance",
    "SolverError",
    "Sphere",
    "SwqpError",
    "ViewerError",
]
