"""Work-cell furniture: shelves, cages and tables built of boxes and cylinders, with
objects on them, placed in front of the robot (its base at the origin, z up).

Each builder takes a random stream and returns the furniture's obstacles (uninflated,
static) and the places where an object stands (for goals). Sizes are those of real
cells: boards 2 cm thick, table tops 3-4 cm, cans of 3-4.5 cm radius.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swqp.geometry import Box, Cylinder, Sphere
from swqp.geometry.base import Obstacle

#: thickness of shelf boards and walls, m
BOARD_M = 0.02


@dataclass(frozen=True)
class Furniture:
    """A piece of furniture and what stands on it.

    Attributes:
        kind: ``"shelf"``, ``"cage"``, ``"table"`` or ``"cell"``.
        parts: the furniture's own obstacles (boards, walls, bars, legs, top).
        objects: the objects standing on it (cans, boxes, balls).
        surfaces: (k, 3) one point per object: the centre of the surface it stands on
            under it, m.
        yaw: azimuth of the furniture's front about the base, rad.
    """

    kind: str
    parts: tuple[Obstacle, ...]
    objects: tuple[Obstacle, ...]
    surfaces: np.ndarray
    yaw: float

    @property
    def obstacles(self) -> list[Obstacle]:
        return [*self.parts, *self.objects]


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class _Frame:
    """The furniture's frame: x away from the robot, y to the side, z up."""

    def __init__(self, distance: float, yaw: float, z: float = 0.0) -> None:
        self.rotation = _rot_z(yaw)
        self.origin = self.rotation @ np.array([distance, 0.0, z])

    def point(self, local: np.ndarray) -> np.ndarray:
        return self.origin + self.rotation @ np.asarray(local, dtype=float)

    def box(self, center: np.ndarray, half: np.ndarray) -> Box:
        return Box(self.point(center), half, self.rotation)

    def cylinder(self, center: np.ndarray, radius: float, half_height: float) -> Cylinder:
        return Cylinder(self.point(center), radius, half_height, self.rotation)


def _objects_on(
    rng: np.random.Generator,
    frame: _Frame,
    top_z: float,
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    count: int,
    max_height: float,
) -> tuple[list[Obstacle], list[np.ndarray]]:
    """Up to ``count`` objects standing on the surface ``z = top_z``, apart from each other."""
    objects: list[Obstacle] = []
    surfaces: list[np.ndarray] = []
    placed: list[tuple[float, float, float]] = []
    for _ in range(4 * count):
        if len(objects) == count:
            break
        kind = ("can", "box", "ball")[int(rng.choice(3, p=[0.55, 0.3, 0.15]))]
        if kind == "can":
            radius = rng.uniform(0.03, 0.045)
            half = min(rng.uniform(0.05, 0.09), 0.5 * max_height - 0.005)
            foot = radius
        elif kind == "box":
            half_xy = rng.uniform(0.025, 0.05, 2)
            half = min(rng.uniform(0.03, 0.07), 0.5 * max_height - 0.005)
            foot = float(np.hypot(*half_xy))
        else:
            radius = min(rng.uniform(0.03, 0.05), 0.5 * max_height - 0.005)
            half = radius
            foot = radius
        if half <= 0.01:
            continue
        x = rng.uniform(x_range[0] + foot, x_range[1] - foot)
        y = rng.uniform(y_range[0] + foot, y_range[1] - foot)
        if any(math.hypot(x - px, y - py) < foot + pf + 0.03 for px, py, pf in placed):
            continue
        center = np.array([x, y, top_z + half])
        if kind == "can":
            obstacle: Obstacle = frame.cylinder(center, radius, half)
        elif kind == "box":
            yaw = rng.uniform(-0.5, 0.5)
            rotation = frame.rotation @ _rot_z(yaw)
            obstacle = Box(frame.point(center), [*half_xy, half], rotation)
        else:
            obstacle = Sphere(frame.point(center), radius)
        objects.append(obstacle)
        surfaces.append(frame.point([x, y, top_z]))
        placed.append((x, y, foot))
    return objects, surfaces


def shelf(rng: np.random.Generator, yaw: float | None = None) -> Furniture:
    """A bookshelf facing the robot: side walls, back, 2-4 boards, objects on the boards.
    ``yaw``: azimuth of its front (random in [-0.6, 0.6] rad by default)."""
    yaw = rng.uniform(-0.6, 0.6) if yaw is None else float(yaw)
    depth = rng.uniform(0.28, 0.40)
    front = rng.uniform(0.45, 0.60)  # distance of the front edge from the base
    frame = _Frame(front + 0.5 * depth, yaw)
    width = rng.uniform(0.6, 1.0)
    boards = int(rng.integers(2, 5))
    bottom = rng.uniform(0.0, 0.25)
    spacing = rng.uniform(0.25, 0.35)
    height = bottom + spacing * boards + BOARD_M
    half_w, half_d = 0.5 * width, 0.5 * depth
    t = 0.5 * BOARD_M
    parts: list[Obstacle] = [
        frame.box([0.0, -half_w - t, 0.5 * height], [half_d, t, 0.5 * height]),
        frame.box([0.0, half_w + t, 0.5 * height], [half_d, t, 0.5 * height]),
        frame.box([half_d + t, 0.0, 0.5 * height], [t, half_w + BOARD_M, 0.5 * height]),
        frame.box([0.0, 0.0, height - t], [half_d, half_w, t]),  # the top
    ]
    objects: list[Obstacle] = []
    surfaces: list[np.ndarray] = []
    for k in range(boards):
        z = bottom + k * spacing
        parts.append(frame.box([0.0, 0.0, z + t], [half_d, half_w, t]))
        found, where = _objects_on(
            rng, frame, z + BOARD_M, (-half_d, half_d), (-half_w, half_w),
            int(rng.integers(1, 4)), spacing - BOARD_M - 0.08,
        )  # fmt: skip
        objects += found
        surfaces += where
    return Furniture("shelf", tuple(parts), tuple(objects), np.array(surfaces), yaw)


def table(
    rng: np.random.Generator,
    height: tuple[float, float] = (0.05, 0.35),
    yaw: float | None = None,
) -> Furniture:
    """A table in front of the robot: top, four legs, objects on the top. ``height``: of
    its top above the base, m; ``yaw``: azimuth (random in [-0.7, 0.7] rad by default)."""
    yaw = rng.uniform(-0.7, 0.7) if yaw is None else float(yaw)
    depth = rng.uniform(0.4, 0.8)
    width = rng.uniform(0.6, 1.2)
    near = rng.uniform(0.25, 0.45)  # distance of its near edge from the base
    frame = _Frame(near + 0.5 * depth, yaw, z=-0.4)  # the floor is 0.4 m below the base
    top_z = 0.4 + rng.uniform(*height)
    thick = rng.uniform(0.03, 0.04)
    half_w, half_d = 0.5 * width, 0.5 * depth
    top = frame.box([0.0, 0.0, top_z - 0.5 * thick], [half_d, half_w, 0.5 * thick])
    parts: list[Obstacle] = [top]
    leg = 0.5 * (top_z - thick)
    for sx in (-1.0, 1.0):
        for sy in (-1.0, 1.0):
            parts.append(
                frame.box([sx * (half_d - 0.04), sy * (half_w - 0.04), leg], [0.025, 0.025, leg])
            )
    objects, surfaces = _objects_on(
        rng, frame, top_z, (-half_d, half_d), (-half_w, half_w), int(rng.integers(2, 7)), 0.3
    )
    return Furniture("table", tuple(parts), tuple(objects), np.array(surfaces), yaw)


def cage(rng: np.random.Generator) -> Furniture:
    """A cage around a table: vertical bars on three sides and a top frame."""
    inner = table(rng, height=(0.0, 0.2))
    yaw = inner.yaw
    frame = _Frame(0.0, yaw)
    reach = rng.uniform(0.75, 0.95)  # the bars' distance from the base
    half_w = rng.uniform(0.45, 0.7)
    top = rng.uniform(0.7, 1.0)
    spacing = rng.uniform(0.15, 0.3)
    bar = rng.uniform(0.01, 0.02)
    parts: list[Obstacle] = list(inner.parts)
    z_mid = 0.5 * (top - 0.4)
    half_h = 0.5 * (top + 0.4)
    for y in np.arange(-half_w, half_w + 1e-9, spacing):  # the far side
        parts.append(frame.cylinder([reach, y, z_mid], bar, half_h))
    for side in (-1.0, 1.0):  # the two sides, from the far side back to the robot
        for x in np.arange(reach - spacing, 0.15, -spacing):
            parts.append(frame.cylinder([x, side * half_w, z_mid], bar, half_h))
        rail = [0.5 * (reach - 0.15), 0.02, 0.02]
        parts.append(frame.box([0.5 * (reach + 0.15), side * half_w, top], rail))
    parts.append(frame.box([reach, 0.0, top], [0.02, half_w, 0.02]))
    return Furniture("cage", tuple(parts), inner.objects, inner.surfaces, yaw)


def cell(rng: np.random.Generator) -> Furniture:
    """A work cell: a table in front of the robot and a shelf beside it (about 20
    obstacles), the objects of both to pick."""
    front = rng.uniform(-0.3, 0.3)
    side = 1.0 if rng.uniform() < 0.5 else -1.0
    t = table(rng, yaw=front)
    s = shelf(rng, yaw=front + side * rng.uniform(1.9, 2.3))
    return Furniture(
        "cell", t.parts + s.parts, t.objects + s.objects,
        np.concatenate([t.surfaces, s.surfaces]), front,
    )  # fmt: skip


#: the builders by kind
KINDS = {"shelf": shelf, "table": table, "cage": cage, "cell": cell}
