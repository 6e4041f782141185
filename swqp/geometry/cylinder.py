"""Cylinder (3-D): a solid circular cylinder of any orientation."""

from __future__ import annotations

import numpy as np

from swqp.geometry._kinds import CYLINDER
from swqp.geometry.base import (
    Obstacle,
    _margin,
    _name,
    _obstacle_frame,
    _positive_scalar,
    _rebuilt,
)
from swqp.geometry.table import Row


class Cylinder(Obstacle):
    r"""Cylinder :math:`\{c + R z : z_1^2 + z_2^2 \le r^2, |z_3| \le h\}` (3-D only).

    Args:
        center: (3,) centre, m.
        radius: radius r, m, > 0.
        half_height: half the height h along the body z axis, m, > 0.
        rotation: 3 x 3 rotation; its last column is the axis. ``None``: along world z.
        velocity: (3,) constant velocity, m/s; ``None`` for a static cylinder.
        name: optional name.
    """

    __slots__ = ("center", "half_height", "radius", "rotation", "velocity", "name")

    radius: float
    half_height: float
    rotation: np.ndarray

    def __init__(
        self,
        center: object,
        radius: object,
        half_height: object,
        rotation: object = None,
        velocity: object = None,
        name: str | None = None,
    ) -> None:
        c, rot, v = _obstacle_frame("Cylinder", center, rotation, velocity, dims=(3,))
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", _positive_scalar("Cylinder", "radius", radius))
        object.__setattr__(
            self, "half_height", _positive_scalar("Cylinder", "half_height", half_height)
        )
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "name", _name("Cylinder", name))

    def __repr__(self) -> str:
        rot = (
            ""
            if np.array_equal(self.rotation, np.eye(3))
            else f", rotation={self.rotation.tolist()}"
        )
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        return (
            f"Cylinder(center={self.center.tolist()}, radius={self.radius:g}, "
            f"half_height={self.half_height:g}{rot}{vel})"
        )

    @property
    def axis(self) -> np.ndarray:
        """(3,) unit axis direction in the world frame."""
        return self.rotation[:, 2]

    @property
    def bounding_radius(self) -> float:
        """Distance from the centre to a rim point, sqrt(r^2 + h^2), m."""
        return float(np.hypot(self.radius, self.half_height))

    def inflated(self, margin: float) -> Cylinder:
        """The cylinder with radius r + margin and half-height h + margin: the smallest
        cylinder containing the grown one (which has rounded rims)."""
        m = _margin("Cylinder", margin)
        return _rebuilt(  # type: ignore[return-value]
            Cylinder, center=self.center, radius=self.radius + m,
            half_height=self.half_height + m, rotation=self.rotation, velocity=self.velocity,
            name=self.name,
        )  # fmt: skip

    def _make_row(self) -> Row:
        size = np.array([self.radius, self.half_height, 0.0])
        return Row(CYLINDER, self.center, self.rotation, size)
