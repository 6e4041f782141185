"""Convex obstacle primitives in 2-D and 3-D."""

from swqp.geometry.base import Obstacle, SegmentDistance
from swqp.geometry.sphere import Sphere

__all__ = ["Obstacle", "SegmentDistance", "Sphere"]
