"""Robot models: the :class:`RobotModel` protocol and its MuJoCo and Pinocchio back-ends,
and the arms of example-robot-data (:func:`example_arm`)."""

from swqp.robots.base import Capsule, RobotModel
from swqp.robots.library import ARMS, example_arm
from swqp.robots.panda import Panda
from swqp.robots.urdf import UrdfRobot

__all__ = ["ARMS", "Capsule", "Panda", "RobotModel", "UrdfRobot", "example_arm"]
