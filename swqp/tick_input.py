"""A control tick's input, validated: :func:`validate_tick` raises
:class:`swqp.InvalidInputError` naming what is wrong, or returns a :class:`TickInput`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swqp._validation import (
    MAX_COORDINATE_M,
    MAX_JOINT_SPEED,
    MAX_PERIOD_S,
    MAX_SPEED_MPS,
    as_positive,
    as_real_array,
    as_rotation,
    as_vector,
    plain,
)
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.robots.base import RobotModel


@dataclass(frozen=True)
class TickInput:
    """A validated tick's input."""

    q: np.ndarray
    goal: np.ndarray
    obstacles: list[Obstacle]
    dt: float
    ee_velocity: np.ndarray | None
    qdot_prev: np.ndarray  # the previous command, or the measured velocity
    orientation: np.ndarray | None = None  # (3, 3) tool rotation goal, base frame
    target: int | None = None  # index in ``obstacles`` of the object being grasped


def validate_tick(
    robot: RobotModel,
    q: object,
    goal: object,
    obstacles: object,
    dt: object,
    ee_velocity: object,
    qdot_measured: object,
    qdot_prev: np.ndarray,
    known: Sequence[Obstacle] = (),
    orientation: object = None,
    target: object = None,
) -> TickInput:
    """The arguments of :meth:`swqp.Controller.step`, checked (its docstring says what
    each must be); ``qdot_prev`` is the previous command, and the ``known`` obstacles
    (last tick's, immutable) were checked then."""
    qv = as_vector(q, "q", robot.nv)
    tol = 1e-3
    outside = (qv < robot.q_min - tol) | (qv > robot.q_max + tol)
    if outside.any():
        j = int(np.flatnonzero(outside)[0])
        raise InvalidInputError(
            f"q[{j}] = {qv[j]:.4f} rad is outside the joint limits "
            f"[{robot.q_min[j]:.4f}, {robot.q_max[j]:.4f}] of {robot.joint_names[j]}"
        )
    if np.shape(goal) == (4, 4):  # a pose: position and rotation of the tool
        pose = as_real_array(goal, "goal")
        if not np.allclose(pose[3], (0.0, 0.0, 0.0, 1.0)):
            raise InvalidInputError("goal as a 4x4 pose must have the last row [0, 0, 0, 1]")
        if orientation is not None:
            raise InvalidInputError("give the goal's rotation once: a 4x4 goal or orientation")
        goal, orientation = pose[:3, 3], pose[:3, :3]
    g = as_vector(goal, "goal", 3, bound=MAX_COORDINATE_M)
    rot = None if orientation is None else plain(as_rotation(orientation, 3, "orientation"))
    step = as_positive(dt, "dt", bound=MAX_PERIOD_S)
    if isinstance(obstacles, (Obstacle, str, bytes)) or not isinstance(obstacles, Sequence):
        raise InvalidInputError("obstacles must be a list of swqp obstacles")
    known_ids = {id(o) for o in known}
    for i, obstacle in enumerate(obstacles):
        if id(obstacle) in known_ids:  # last tick's, checked then (they are immutable)
            continue
        if not isinstance(obstacle, Obstacle):
            raise InvalidInputError(
                f"obstacles[{i}] is {type(obstacle).__name__}, not an swqp obstacle"
            )
        if obstacle.dim != 3:
            raise InvalidInputError(
                f"obstacles[{i}] is {obstacle.dim}-D; the arm needs 3-D obstacles"
            )
    v = None
    if ee_velocity is not None:
        v = as_vector(ee_velocity, "ee_velocity", 3, bound=MAX_SPEED_MPS)
    prev = qdot_prev
    if qdot_measured is not None:
        prev = as_vector(qdot_measured, "qdot_measured", robot.nv, bound=MAX_JOINT_SPEED)
    # C-ordered writable copies of other layouts: the compiled kernels are loaded for
    # these, and a read-only or strided array would compile them again in the tick
    v = None if v is None else plain(v)
    index = None if target is None else _target_index(target, obstacles)
    return TickInput(plain(qv), plain(g), list(obstacles), step, v, plain(prev), rot, index)


def _target_index(target: object, obstacles: Sequence[Obstacle]) -> int:
    """The index of the grasp ``target`` (one of ``obstacles``, or the name of one)."""
    if isinstance(target, Obstacle):
        found = [i for i, o in enumerate(obstacles) if o is target]
        if not found:
            raise InvalidInputError("target must be one of the obstacles passed to step")
        return found[0]
    if not isinstance(target, str):
        raise InvalidInputError(
            f"target must be an obstacle or an obstacle's name, got {type(target).__name__}"
        )
    found = [i for i, o in enumerate(obstacles) if getattr(o, "name", None) == target]
    if len(found) != 1:
        names = sorted({str(o.name) for o in obstacles if getattr(o, "name", None)})
        what = "no obstacle" if not found else f"{len(found)} obstacles"
        raise InvalidInputError(f"target {target!r}: {what} of that name; names: {names}")
    return found[0]
