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
from swqp.config import ControllerConfig
from swqp.controller import Command, Controller
from swqp.geometry import Box, Capsule, Cylinder, Ellipsoid, Obstacle, SegmentDistance, Sphere
from swqp.robots import Panda, UrdfRobot

__all__ = [
    "Box",
    "Command",
    "Controller",
    "ControllerConfig",
    "Capsule",
    "Cylinder",
    "Ellipsoid",
    "InvalidInputError",
    "InvalidObstacleError",
    "Obstacle",
    "Panda",
    "RobotModelError",
    "ScenarioError",
    "SegmentDistance",
    "SolverError",
    "Sphere",
    "SwqpError",
    "UrdfRobot",
    "ViewerError",
]
