"""URDF collision geometry read as capsules fixed to the links (the capsules of a
:class:`~swqp.robots.urdf.UrdfRobot`).

* a cylinder with a sphere of its radius at each end of its axis (the way
  ``panda_collision.urdf`` of example-robot-data writes a capsule) is that capsule,
  exactly; a lone sphere is a capsule of zero length, a capsule itself;
* any other cylinder, a box, or a mesh gets the smallest capsules that contain it
  (:mod:`swqp.robots.capsule_fit`; a mesh's fit cached by :mod:`swqp.robots.mesh_files`).

Each element's :class:`GeometryFit` records how it was read, and its surface points
are kept for plots and mesh clearance.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from swqp.errors import RobotModelError
from swqp.robots.base import Capsule
from swqp.robots.capsule_fit import (
    CapsuleFit,
    FitParams,
    FittedCapsule,
    capsule_volume,
    fit_capsules,
    fit_cylinder,
)
from swqp.robots.mesh_files import mesh_capsules, mesh_vertices

try:  # Pinocchio >= 3.4 ships coal; older releases call it hppfcl
    import coal as _fcl
except ImportError:  # pragma: no cover - depends on the installed Pinocchio
    import hppfcl as _fcl  # type: ignore[no-redef]

#: two sphere centres closer than this to a cylinder's axis end points, m, make
#: that cylinder a capsule (URDF files round angles, e.g. 1.57 for pi/2)
_END_TOLERANCE_M = 1e-3

#: two sphere centres closer than this to a cylinder's axis end points, m, make
#: that cylinder a capsule (URDF files round angles, e.g. 1.57 for pi/2)
_END_TOLERANCE_M = 1e-3
#: points per circle of the sampled surfaces of spheres and cylinders (plots)
_CIRCLE_POINTS = 24


@dataclass(frozen=True)
class GeometryFit:
    """How one URDF collision element became capsules.

    Attributes:
        link: the link it belongs to.
        geometry: its name in Pinocchio's geometry model (``<link>_<k>``).
        kind: ``"capsule"`` (a cylinder with end spheres, or a sphere: exact),
            ``"cylinder"``, ``"box"`` or ``"mesh"``.
        shape_volume: the element's volume, m^3: exact for a primitive, the convex
            hull's for a mesh (a mesh need not be closed).
        capsule_volume: total volume of its capsules, m^3.
        capsules: how many capsules it became.
    """

    link: str
    geometry: str
    kind: str
    shape_volume: float
    capsule_volume: float
    capsules: int

    @property
    def added_fraction(self) -> float:
        """Volume the capsules add, as a fraction of the element's volume."""
        if self.shape_volume <= 0.0:
            return math.inf
        return self.capsule_volume / self.shape_volume - 1.0


class LinkCapsules(NamedTuple):
    """The capsules of a URDF's collision geometry, and how they were read.

    Attributes:
        capsules: every capsule, in the link frame; fits: one :class:`GeometryFit`
            per collision element; collision_points: per link, (m, 3) points of its
            collision surfaces in the link frame.
        joints: (c,) each capsule's parent joint; p0_joint, p1_joint: (c, 3) its end
            points in that joint's frame, m.
    """

    capsules: tuple[Capsule, ...]
    fits: tuple[GeometryFit, ...]
    collision_points: dict[str, np.ndarray]
    joints: np.ndarray
    p0_joint: np.ndarray
    p1_joint: np.ndarray


def read_capsules(
    model: pin.Model, geom: pin.GeometryModel, fit_params: FitParams, urdf_name: str
) -> LinkCapsules:
    """Turn each link's collision elements into capsules (module docstring); name
    them ``<link>``, ``<link>_b``, ...

    Raises:
        RobotModelError: the URDF (file ``urdf_name``) has no collision geometry, or
            an element of a kind that cannot be read.
    """
    by_frame: dict[int, list[pin.GeometryObject]] = {}
    for obj in geom.geometryObjects:
        by_frame.setdefault(obj.parentFrame, []).append(obj)

    capsules: list[Capsule] = []
    joints: list[int] = []
    points_joint: list[tuple[np.ndarray, np.ndarray]] = []
    fits: list[GeometryFit] = []
    clouds: dict[str, list[np.ndarray]] = {}
    for frame_id, objs in by_frame.items():
        frame = model.frames[frame_id]
        spheres = []
        cylinders = []
        others = []
        for obj in objs:
            shape = obj.geometry
            if isinstance(shape, _fcl.Sphere):
                spheres.append((obj.placement.translation.copy(), float(shape.radius), obj))
            elif isinstance(shape, _fcl.Cylinder):
                cylinders.append(obj)
            else:
                others.append(obj)
        segments: list[tuple[np.ndarray, np.ndarray, float]] = []
        cloud: list[np.ndarray] = []
        used = [False] * len(spheres)
        centres = [(c, r) for c, r, _ in spheres]
        for obj in cylinders:
            placement = obj.placement
            radius = float(obj.geometry.radius)
            half = float(obj.geometry.halfLength)
            ends = [placement.act(np.array([0.0, 0.0, s * half])) for s in (-1.0, 1.0)]
            caps = [_sphere_at(end, radius, centres, used) for end in ends]
            if caps[0] is not None and caps[1] is not None:
                used[caps[0]] = used[caps[1]] = True
                segments.append((centres[caps[0]][0], centres[caps[1]][0], radius))
                fits.append(
                    GeometryFit(frame.name, obj.name, "capsule",
                                capsule_volume(2 * half, radius),
                                capsule_volume(2 * half, radius), 1)
                )  # fmt: skip
                local = _capsule_points(half, radius)
                cloud.append(local @ placement.rotation.T + placement.translation)
            else:
                others.append(obj)
        for (centre, radius, obj), u in zip(spheres, used, strict=True):
            if u:
                continue
            segments.append((centre, centre, radius))
            volume = 4.0 / 3.0 * math.pi * radius**3
            fits.append(GeometryFit(frame.name, obj.name, "capsule", volume, volume, 1))
            cloud.append(centre + radius * _sphere_directions())
        for obj in others:
            fitted, record, points = _fit_element(obj, frame.name, fit_params)
            segments.extend((c.p0, c.p1, c.radius) for c in fitted)
            fits.append(record)
            cloud.append(points)

        # geometry placements are relative to the parent joint; Capsule wants the link frame
        joint_to_frame = frame.placement
        for k, (p0, p1, radius) in enumerate(segments):
            suffix = "" if k == 0 else "_" + chr(ord("a") + k)
            capsules.append(
                Capsule(
                    name=frame.name + suffix,
                    body=frame.name,
                    p0=_frozen(joint_to_frame.actInv(np.asarray(p0, float))),
                    p1=_frozen(joint_to_frame.actInv(np.asarray(p1, float))),
                    radius=float(radius),
                )
            )
            joints.append(int(frame.parentJoint))
            points_joint.append((np.asarray(p0, float), np.asarray(p1, float)))
        if cloud:
            joined = np.vstack(cloud)
            rot, trans = joint_to_frame.rotation, joint_to_frame.translation
            clouds.setdefault(frame.name, []).append((joined - trans) @ rot)

    if not capsules:
        raise RobotModelError(f"{urdf_name} has no collision geometry")
    return LinkCapsules(
        capsules=tuple(capsules),
        fits=tuple(fits),
        collision_points={link: np.vstack(parts) for link, parts in clouds.items()},
        joints=np.array(joints, dtype=int),
        p0_joint=np.array([p[0] for p in points_joint]),
        p1_joint=np.array([p[1] for p in points_joint]),
    )


def _fit_element(
    obj: pin.GeometryObject, link: str, fit_params: FitParams
) -> tuple[list[FittedCapsule], GeometryFit, np.ndarray]:
    """Capsules of one collision element that is not part of a written capsule, in
    its parent joint's frame, its :class:`GeometryFit`, and its points (joint frame)."""
    shape = obj.geometry
    rot, trans = obj.placement.rotation, obj.placement.translation
    pad = fit_params.radius_pad_m
    if isinstance(shape, _fcl.Capsule):
        half, radius = float(shape.halfLength), float(shape.radius)
        fit = CapsuleFit(
            (FittedCapsule(np.array([0, 0, -half]), np.array([0, 0, half]), radius),),
            capsule_volume(2 * half, radius),
        )
        kind, local = "capsule", _capsule_points(half, radius)
    elif isinstance(shape, _fcl.Cylinder):
        half, radius = float(shape.halfLength), float(shape.radius)
        fit = CapsuleFit((fit_cylinder(radius, half, pad),), math.pi * radius**2 * 2 * half)
        kind, local = "cylinder", _cylinder_points(half, radius)
    elif isinstance(shape, _fcl.Box):
        half_sides = np.asarray(shape.halfSide, dtype=float)
        local = np.array(np.meshgrid(*[[-h, h] for h in half_sides])).reshape(3, -1).T
        fit = fit_capsules(local, fit_params)
        kind = "box"
    elif isinstance(shape, (_fcl.BVHModelBase, _fcl.ConvexBase)) and obj.meshPath:
        fit = mesh_capsules(obj.meshPath, obj.meshScale, fit_params)
        kind, local = "mesh", mesh_vertices(obj.meshPath, obj.meshScale)
    else:
        raise RobotModelError(
            f"collision geometry {obj.name!r} of link {link!r} is a "
            f"{type(shape).__name__}; UrdfRobot reads boxes, cylinders, spheres, "
            "capsules and meshes"
        )
    capsules = [c.transformed(rot, trans) for c in fit.capsules]
    record = GeometryFit(link, obj.name, kind, fit.hull_volume, fit.capsule_volume,
                         len(capsules))  # fmt: skip
    return capsules, record, local @ rot.T + trans


def _sphere_at(
    point: np.ndarray, radius: float, spheres: list[tuple[np.ndarray, float]], used: list[bool]
) -> int | None:
    """Index of an unused sphere of ``radius`` centred at ``point``, if any."""
    for k, (centre, r) in enumerate(spheres):
        close = np.linalg.norm(centre - point) < _END_TOLERANCE_M
        if not used[k] and abs(r - radius) < 1e-9 and close:
            return k
    return None


def _frozen(array: np.ndarray) -> np.ndarray:
    """A read-only float copy: capsules are shared values, not scratch space."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


def _sphere_directions() -> np.ndarray:
    """(m, 3) unit vectors spread over the sphere (a latitude-longitude grid)."""
    polar = np.linspace(0.0, math.pi, _CIRCLE_POINTS // 2 + 1)
    azimuth = np.linspace(0.0, 2.0 * math.pi, _CIRCLE_POINTS, endpoint=False)
    p, a = np.meshgrid(polar, azimuth)
    return np.column_stack([
        (np.sin(p) * np.cos(a)).ravel(), (np.sin(p) * np.sin(a)).ravel(), np.cos(p).ravel()
    ])  # fmt: skip


def _cylinder_points(half: float, radius: float) -> np.ndarray:
    """Points of the two rims of a cylinder on the z axis."""
    a = np.linspace(0.0, 2.0 * math.pi, _CIRCLE_POINTS, endpoint=False)
    ring = np.column_stack([radius * np.cos(a), radius * np.sin(a), np.zeros_like(a)])
    return np.vstack([ring + [0.0, 0.0, -half], ring + [0.0, 0.0, half]])


def _capsule_points(half: float, radius: float) -> np.ndarray:
    """Points of the surface of a capsule on the z axis (its two end balls)."""
    d = radius * _sphere_directions()
    return np.vstack([d[d[:, 2] <= 0] + [0.0, 0.0, -half], d[d[:, 2] >= 0] + [0.0, 0.0, half]])
