"""swqp: reactive, collision-free motion of robot arms among overlapping and moving obstacles."""

from swqp.command import Command
from swqp.config import ControllerConfig
from swqp.controller import Controller
from swqp.errors import (
    InvalidInputError,
    InvalidObstacleError,
    PathError,
    RobotModelError,
    ScenarioError,
    SceneError,
    SolverError,
    SwqpError,
    ViewerError,
)
from swqp.geometry import (
    Box,
    Capsule,
    Cylinder,
    Ellipsoid,
    Obstacle,
    Polytope,
    SegmentDistance,
    Sphere,
)
from swqp.metrics import SimResult, StageTiming
from swqp.motion import LinearMotion, Motion, SinusoidalMotion, StaticMotion, WaypointMotion
from swqp.robots import Panda, UrdfRobot
from swqp.scenario import Scenario, list_scenarios, load_scenario
from swqp.scenes import load_mjcf_scene, load_moveit_scene
from swqp.simulation import simulate
from swqp.starworld import Proxy, StarWorld, StarWorldParams, StarWorldUpdater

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
    "load_mjcf_scene",
    "load_moveit_scene",
    "load_scenario",
    "Motion",
    "Obstacle",
    "Panda",
    "Polytope",
    "PathError",
    "Proxy",
    "RobotModelError",
    "Scenario",
    "ScenarioError",
    "SceneError",
    "SegmentDistance",
    "SimResult",
    "simulate",
    "SinusoidalMotion",
    "SolverError",
    "Sphere",
    "StarWorld",
    "StarWorldParams",
    "StarWorldUpdater",
    "StageTiming",
    "StaticMotion",
    "SwqpError",
    "UrdfRobot",
    "ViewerError",
    "WaypointMotion",
]
