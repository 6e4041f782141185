"""Distances on a URDF arm's real collision meshes, with coal: the check of the capsules.

The controller keeps the links' *capsules* away from obstacles and from each other.
This module measures what that leaves between the *meshes* of the URDF (Pinocchio's
collision geometry model, coal's BVH models) and the obstacles, and between pairs of
links, so that a closed-loop run can be checked on the geometry the capsules stand for.

Exact distances are computed only for pairs whose bounding balls are within
``exact_within_m`` of each other; farther pairs count with the gap between their
bounding balls, a lower bound of their distance. A reported distance is therefore
exact when it is below ``exact_within_m`` and never larger than the true one.

The link pairs measured for self-collision are those of
:mod:`swqp.robots.collision_pairs` at the level of links and on the meshes: not on the
same rigid body, not adjacent, not disabled by the robot's SRDF, and apart at the
nominal posture.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from swqp.errors import InvalidInputError
from swqp.robots.collision_pairs import read_srdf_disabled

try:  # Pinocchio >= 3.4 ships coal; older releases call it hppfcl
    import coal as _fcl
except ImportError:  # pragma: no cover - depends on the installed Pinocchio
    import hppfcl as _fcl  # type: ignore[no-redef]

if TYPE_CHECKING:
    from swqp.geometry.base import Obstacle
    from swqp.robots.urdf import UrdfRobot


def obstacle_shape(obstacle: Obstacle) -> tuple[object, object]:
    """The coal shape of an swqp obstacle and its pose (``coal.Transform3s``).

    Spheres, boxes, cylinders, capsules and ellipsoids (the shapes' body z axis is
    the axis of cylinders and capsules, as in coal).

    Raises:
        InvalidInputError: another kind of obstacle.
    """
    kind = type(obstacle).__name__
    rotation = np.asarray(getattr(obstacle, "rotation", np.eye(3)), dtype=float)
    pose = _fcl.Transform3s(rotation, np.asarray(obstacle.center, dtype=float))
    if kind == "Sphere":
        return _fcl.Sphere(float(obstacle.radius)), pose
    if kind == "Box":
        return _fcl.Box(*(2.0 * np.asarray(obstacle.half_extents, dtype=float))), pose
    if kind == "Cylinder":
        return _fcl.Cylinder(float(obstacle.radius), 2.0 * float(obstacle.half_height)), pose
    if kind == "Capsule":
        return _fcl.Capsule(float(obstacle.radius), 2.0 * float(obstacle.half_length)), pose
    if kind == "Ellipsoid":
        return _fcl.Ellipsoid(*np.asarray(obstacle.axes, dtype=float)), pose
    raise InvalidInputError(f"no coal shape for a {kind}")


@dataclass(frozen=True)
class MeshDistances:
    """Smallest distances of one configuration, m (negative: penetration depth as
    coal reports it; ``inf`` when nothing was measured).

    Attributes:
        obstacle: between any link mesh and any obstacle.
        self: between the meshes of any measured pair of links.
        obstacle_link, self_links: the link (or pair) where the minimum is.
    """

    obstacle: float
    self: float
    obstacle_link: str
    self_links: tuple[str, str]


class MeshClearance:
    """Distances from a :class:`~swqp.robots.urdf.UrdfRobot`'s collision meshes.

    Args:
        robot: the arm; its reduced collision geometry model is used as loaded (the
            URDF's meshes and primitives, not the capsules).
        exact_within_m: pairs whose bounding balls are closer than this get coal's
            exact distance (module docstring), m.
    """

    def __init__(self, robot: UrdfRobot, exact_within_m: float = 0.05) -> None:
        self.robot = robot
        self.exact_within_m = float(exact_within_m)
        self._model = robot.model
        self._geom = robot.geometry_model
        self._data = self._model.createData()
        self._geom_data = pin.GeometryData(self._geom)
        objects = list(self._geom.geometryObjects)
        self._links = [self._model.frames[o.parentFrame].name for o in objects]
        self._joints = [int(o.parentJoint) for o in objects]
        for obj in objects:
            obj.geometry.computeLocalAABB()
        # bounding balls in each geometry's frame: centre (3,), radius
        self._ball_center = np.array([np.asarray(o.geometry.aabb_center) for o in objects])
        self._ball_radius = np.array([float(o.geometry.aabb_radius) for o in objects])
        self._request = _fcl.DistanceRequest()
        self._result = _fcl.DistanceResult()
        self.self_pairs: list[tuple[int, int]] = self._measured_pairs()

    def _place(self, q: np.ndarray) -> None:
        pin.updateGeometryPlacements(
            self._model, self._data, self._geom, self._geom_data,
            self.robot.pinocchio_configuration(q),
        )  # fmt: skip

    def _transform(self, k: int) -> object:
        placement = self._geom_data.oMg[k]
        return _fcl.Transform3s(placement.rotation, placement.translation)

    def _distance(self, a: object, ta: object, b: object, tb: object) -> float:
        self._result.clear()
        return float(_fcl.distance(a, ta, b, tb, self._request, self._result))

    def _measured_pairs(self) -> list[tuple[int, int]]:
        """Geometry pairs of non-adjacent, non-disabled links apart at q_nominal."""
        robot = self.robot
        parents = {j: int(self._model.parents[j]) for j in range(1, self._model.njoints)}
        srdf = robot.srdf_path
        disabled = frozenset() if srdf is None else read_srdf_disabled(srdf)
        self._place(robot.q_nominal)
        objects = list(self._geom.geometryObjects)
        pairs = []
        for i in range(len(objects)):
            for j in range(i + 1, len(objects)):
                ji, jj = self._joints[i], self._joints[j]
                if ji == jj or parents.get(ji) == jj or parents.get(jj) == ji:
                    continue
                if frozenset((self._links[i], self._links[j])) in disabled:
                    continue
                gap = self._distance(objects[i].geometry, self._transform(i),
                                     objects[j].geometry, self._transform(j))  # fmt: skip
                if gap > 0.0:
                    pairs.append((i, j))
        return pairs

    def __call__(self, q: np.ndarray, obstacles: Sequence[Obstacle]) -> MeshDistances:
        """The smallest mesh distances at configuration ``q`` (nv,), rad."""
        self._place(np.asarray(q, dtype=float))
        objects = list(self._geom.geometryObjects)
        placements = [self._geom_data.oMg[k] for k in range(len(objects))]
        centers = np.array(
            [p.act(c) for p, c in zip(placements, self._ball_center, strict=True)]
        ).reshape(-1, 3)
        radii = self._ball_radius
        poses: dict[int, object] = {}

        def pose(k: int) -> object:
            if k not in poses:
                poses[k] = self._transform(k)
            return poses[k]

        best_obstacle, where = np.inf, ""
        for obstacle in obstacles:
            shape, obstacle_pose = obstacle_shape(obstacle)
            bound = np.linalg.norm(centers - obstacle.center, axis=1) - radii
            bound -= float(obstacle.bounding_radius)
            for k in np.argsort(bound).tolist():
                if bound[k] >= min(best_obstacle, self.exact_within_m):
                    if bound[k] < best_obstacle:
                        best_obstacle, where = float(bound[k]), self._links[k]
                    break
                gap = self._distance(objects[k].geometry, pose(k), shape, obstacle_pose)
                if gap < best_obstacle:
                    best_obstacle, where = gap, self._links[k]
        best_self, links = np.inf, ("", "")
        for i, j in self.self_pairs:
            bound = float(np.linalg.norm(centers[i] - centers[j]) - radii[i] - radii[j])
            if bound >= min(best_self, self.exact_within_m):
                if bound < best_self:
                    best_self, links = bound, (self._links[i], self._links[j])
                continue
            gap = self._distance(objects[i].geometry, pose(i), objects[j].geometry, pose(j))
            if gap < best_self:
                best_self, links = gap, (self._links[i], self._links[j])
        return MeshDistances(float(best_obstacle), float(best_self), where, links)
