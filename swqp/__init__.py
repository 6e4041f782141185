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
from swqp.metrics import SimResult, StageTiming
from swqp.motion import LinearMotion, Motion, SinusoidalMotion, StaticMotion, WaypointMotion
from swqp.scenario import Scenario, list_scenarios, load_scenario
from swqp.simulation import simulate

__all__ = [
    "Box",
    "Capsule",
    "Command",
    "Controller",
    "ControllerConfig",
    "Cylinder",
    "Ellipsoid",
    "InvalidInputError",
    "InvalidObstacleError",
    "LinearMotion",
    "list_scenarios",
    "load_scenario",
    "Motion",
    "Obstacle",
    "Panda",
    "RobotModelError",
    "Scenario",
    "ScenarioError",
    "SegmentDistance",
    "SimResult",
    "simulate",
    "SinusoidalMotion",
    "SolverError",
    "Sphere",
    "StageTiming",
    "StaticMotion",
    "SwqpError",
    "UrdfRobot",
    "ViewerError",
    "WaypointMotion",
]
