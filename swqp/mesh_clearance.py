"""Distances on a URDF arm's real collision meshes, with coal: the check of the capsules.

The controller keeps the links' *capsules* away from obstacles and from each other.
This module measures what that leaves between the *meshes* of the URDF (Pinocchio's
collision geometry model, coal's BVH models) and the obstacles, and between pairs of
links, so that a closed-loop run can be checked on the geometry the capsules stand for.

Exact distances are computed only for pairs that may be within ``exact_within_m`` of
each other. The broad phase is the gap between bounding balls (for obstacles), then
coal's distance between the links' fitted capsules, which contain the meshes: both
are lower bounds of the mesh distance (the capsules' containment is tested on every
vertex). Farther pairs count with that bound. A reported distance is therefore exact
when it is below ``exact_within_m`` and never larger than the true one.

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

#: pairs whose broad-phase bound is below this get coal's exact mesh distance, m
EXACT_WITHIN_M = 0.05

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
        exact_within_m: pairs whose capsules are closer than this get coal's exact
            mesh distance (module docstring), m.
    """

    def __init__(self, robot: UrdfRobot, exact_within_m: float = EXACT_WITHIN_M) -> None:
        self.robot = robot
        self.exact_within_m = float(exact_within_m)
        self._model = robot.model
        self._geom = robot.geometry_model
        self._data = self._model.createData()
        self._geom_data = pin.GeometryData(self._geom)
        objects = list(self._geom.geometryObjects)
        self._links = [self._model.frames[o.parentFrame].name for o in objects]
        self._joints = [int(o.parentJoint) for o in objects]
        # each link's capsules as coal shapes, with their poses in the link frame
        self._frames = {o.parentFrame for o in objects}
        self._capsules: dict[int, list[tuple[object, object]]] = {}
        for frame in self._frames:
            link = self._model.frames[frame].name
            self._capsules[frame] = [
                _capsule_shape(c.p0, c.p1, c.radius) for c in robot.capsules if c.body == link
            ]
        self._object_frame = [int(o.parentFrame) for o in objects]
        for obj in objects:
            obj.geometry.computeLocalAABB()
        # bounding balls in each geometry's frame, the first and cheapest bound
        self._ball_center = np.array([np.asarray(o.geometry.aabb_center) for o in objects])
        self._ball_radius = np.array([float(o.geometry.aabb_radius) for o in objects])
        self._request = _fcl.DistanceRequest()
        self._result = _fcl.DistanceResult()
        self.self_pairs: list[tuple[int, int]] = self._measured_pairs()

    def _place(self, q: np.ndarray) -> None:
        pin.framesForwardKinematics(self._model, self._data, self.robot.pinocchio_configuration(q))
        pin.updateGeometryPlacements(self._model, self._data, self._geom, self._geom_data)
        self._placed: dict[int, list[tuple[object, object]]] = {}

    def _link_capsules(self, frame: int) -> list[tuple[object, object]]:
        """The capsules of a link with their world poses at the placed configuration."""
        if frame not in self._placed:
            link = self._data.oMf[frame]
            self._placed[frame] = [
                (shape, _fcl.Transform3s(link.rotation @ rot, link.act(center)))
                for shape, (rot, center) in self._capsules[frame]
            ]
        return self._placed[frame]

    def _bound(self, frame: int, shape: object, pose: object) -> float:
        """Lower bound of the distance of a link's shapes to ``shape``: its capsules'."""
        return min(
            (self._distance(c, cp, shape, pose) for c, cp in self._link_capsules(frame)),
            default=-np.inf,
        )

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
        frames = self._object_frame
        centers = np.array([self._geom_data.oMg[k].act(c) for k, c in enumerate(self._ball_center)])
        best_obstacle, where = np.inf, ""
        for obstacle in obstacles:
            shape, pose = obstacle_shape(obstacle)
            balls = np.linalg.norm(centers - obstacle.center, axis=1) - self._ball_radius
            balls -= float(obstacle.bounding_radius)
            for k, obj in enumerate(objects):
                gap = float(balls[k])
                if gap < min(best_obstacle, self.exact_within_m):
                    gap = max(gap, self._bound(frames[k], shape, pose))
                if gap < min(best_obstacle, self.exact_within_m):
                    gap = self._distance(obj.geometry, self._transform(k), shape, pose)
                if gap < best_obstacle:
                    best_obstacle, where = gap, self._links[k]
        best_self, links = np.inf, ("", "")
        for i, j in self.self_pairs:
            gap = min(
                (self._bound(frames[i], c, cp) for c, cp in self._link_capsules(frames[j])),
                default=-np.inf,
            )
            if gap < min(best_self, self.exact_within_m):
                gap = self._distance(objects[i].geometry, self._transform(i),
                                     objects[j].geometry, self._transform(j))  # fmt: skip
            if gap < best_self:
                best_self, links = gap, (self._links[i], self._links[j])
        return MeshDistances(float(best_obstacle), float(best_self), where, links)


def _capsule_shape(p0: np.ndarray, p1: np.ndarray, radius: float) -> tuple[object, object]:
    """A coal capsule of the segment [p0, p1] and its pose (rotation, centre) in the
    segment's frame (coal's capsules lie along their z axis)."""
    axis = np.asarray(p1, dtype=float) - np.asarray(p0, dtype=float)
    length = float(np.linalg.norm(axis))
    z = axis / length if length > 0.0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])
    return _fcl.Capsule(float(radius), length), (rotation, 0.5 * (np.asarray(p0) + np.asarray(p1)))
