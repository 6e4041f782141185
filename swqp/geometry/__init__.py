"""Convex obstacle primitives in 2-D and 3-D, and the shape table their queries run on."""

from swqp.geometry.base import Obstacle, SegmentDistance
from swqp.geometry.box import Box
from swqp.geometry.capsule import Capsule
from swqp.geometry.cylinder import Cylinder
from swqp.geometry.ellipsoid import Ellipsoid
from swqp.geometry.polytope import Polytope
from swqp.geometry.sphere import Sphere
from swqp.geometry.table import ShapeTable

__all__ = [
    "Box",
    "Capsule",
    "Cylinder",
    "Ellipsoid",
    "Obstacle",
    "Polytope",
    "SegmentDistance",
    "ShapeTable",
    "Sphere",
]
