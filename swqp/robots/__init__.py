"""Robot models: the :class:`RobotModel` protocol and its MuJoCo and Pinocchio back-ends."""

from swqp.robots.base import Capsule, RobotModel
from swqp.robots.panda import Panda
from swqp.robots.urdf import UrdfRobot

__all__ = ["Capsule", "Panda", "RobotModel", "UrdfRobot"]
