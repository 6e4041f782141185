"""Convex obstacle primitives in 2-D and 3-D."""

from swqp.geometry.base import Obstacle, SegmentDistance
from swqp.geometry.box import Box
from swqp.geometry.capsule import Capsule
from swqp.geometry.cylinder import Cylinder
from swqp.geometry.ellipsoid import Ellipsoid
from swqp.geometry.sphere import Sphere

__all__ = ["Box", "Capsule", "Cylinder", "Ellipsoid", "Obstacle", "SegmentDistance", "Sphere"]
