"""The MuJoCo world of a simulation: the robot's MJCF with a floor, a goal marker and
one visual-only mocap body per obstacle (:func:`build_world`)."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from swqp.geometry.base import Obstacle
from swqp.scenario import Scenario
from swqp.tracking import TrackingGains, add_tracking_actuators

#: physics time step, s (the Franka's own control loop runs at 1 kHz)
PHYSICS_TIMESTEP_S = 0.001
#: RGBA of obstacles and of their inflated shells
OBSTACLE_RGBA = (0.85, 0.25, 0.2, 0.55)
INFLATED_RGBA = (0.95, 0.6, 0.2, 0.12)
GOAL_RGBA = (0.1, 0.8, 0.2, 0.8)


def _obstacle_geom(obstacle: Obstacle) -> tuple[int, list[float]]:
    """MuJoCo geom type and size of an obstacle's shape."""
    name = type(obstacle).__name__
    g = mujoco.mjtGeom
    if name == "Sphere":
        return g.mjGEOM_SPHERE, [obstacle.radius, 0.0, 0.0]
    if name == "Ellipsoid":
        return g.mjGEOM_ELLIPSOID, [float(a) for a in obstacle.axes]
    if name == "Box":
        return g.mjGEOM_BOX, [float(h) for h in obstacle.half_extents]
    if name == "Cylinder":
        return g.mjGEOM_CYLINDER, [obstacle.radius, obstacle.half_height, 0.0]
    if name == "Capsule":
        return g.mjGEOM_CAPSULE, [obstacle.radius, obstacle.half_length, 0.0]
    # any other convex shape: show its bounding sphere
    return g.mjGEOM_SPHERE, [obstacle.bounding_radius, 0.0, 0.0]


def _rotation_quat(obstacle: Obstacle) -> np.ndarray:
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    rot = getattr(obstacle, "rotation", None)
    if rot is not None:
        mujoco.mju_mat2Quat(quat, np.asarray(rot, dtype=float).reshape(9))
    return quat


def build_world(
    scenario: Scenario,
    xml_path: str | Path,
    show_inflated: bool = True,
    tracking_gains: TrackingGains | None = None,
) -> mujoco.MjModel:
    """Compile the Panda model with a floor, a goal marker and the scenario's obstacles.

    Obstacle ``i`` is the mocap body ``obstacle_{i}`` (geoms ``obstacle_{i}`` and,
    with ``show_inflated``, ``obstacle_{i}_inflated``), placed at t = 0. With
    ``tracking_gains``, the tracking law is built in (:func:`add_tracking_actuators`).
    """
    spec = mujoco.MjSpec.from_file(str(xml_path))
    spec.option.timestep = PHYSICS_TIMESTEP_S
    if tracking_gains is not None:
        add_tracking_actuators(spec, tracking_gains)
    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.5, 1.5, 0.05],
        rgba=[0.55, 0.57, 0.6, 1.0],
        contype=0,
        conaffinity=0,
    )
    world.add_geom(
        name="goal",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.015, 0.0, 0.0],
        pos=[float(v) for v in scenario.goal],
        rgba=list(GOAL_RGBA),
        contype=0,
        conaffinity=0,
    )
    for i, (obstacle, _) in enumerate(scenario.obstacles):
        body = world.add_body(
            name=f"obstacle_{i}",
            mocap=True,
            pos=[float(v) for v in obstacle.center],
            quat=_rotation_quat(obstacle).tolist(),
        )
        shapes = [(f"obstacle_{i}", obstacle, OBSTACLE_RGBA, 0)]
        if show_inflated and scenario.margin_m > 0:
            inflated = obstacle.inflated(scenario.margin_m)
            shapes.append((f"obstacle_{i}_inflated", inflated, INFLATED_RGBA, 1))
        for name, shape, rgba, group in shapes:
            gtype, size = _obstacle_geom(shape)
            body.add_geom(
                name=name,
                type=gtype,
                size=size,
                rgba=list(rgba),
                contype=0,
                conaffinity=0,
                group=group,
            )
    return spec.compile()
