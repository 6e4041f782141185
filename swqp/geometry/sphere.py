"""Sphere (a circle in 2-D): the shape the paper uses."""

from __future__ import annotations

import numpy as np

from swqp.geometry._kinds import SPHERE
from swqp.geometry.base import Obstacle, _margin, _name, _pose, _positive_scalar, _rebuilt
from swqp.geometry.table import Row, embed_point

_EYE = np.eye(3)


class Sphere(Obstacle):
    """Ball {y : ||y - c|| <= r} in 2-D (a circle) or 3-D.

    Args:
        center: (n,) centre, m, n in {2, 3}.
        radius: radius, m, > 0.
        velocity: (n,) constant velocity, m/s; ``None`` for a static sphere.
        name: optional name.
    """

    __slots__ = ("center", "radius", "velocity", "name")

    radius: float

    def __init__(
        self, center: object, radius: object, velocity: object = None, name: str | None = None
    ) -> None:
        c, v = _pose("Sphere", center, velocity)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", _positive_scalar("Sphere", "radius", radius))
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "name", _name("Sphere", name))

    def __repr__(self) -> str:
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        return f"Sphere(center={self.center.tolist()}, radius={self.radius:g}{vel})"

    @property
    def bounding_radius(self) -> float:
        return self.radius

    def inflated(self, margin: float) -> Sphere:
        """The sphere of radius r + margin: exactly the grown sphere."""
        return self._with_radius(self.radius + _margin("Sphere", margin))

    def _with_radius(self, radius: float) -> Sphere:
        return _rebuilt(  # type: ignore[return-value]
            Sphere, center=self.center, radius=radius, velocity=self.velocity, name=self.name
        )

    def _make_row(self) -> Row:
        return Row(SPHERE, embed_point(self.center), _EYE, np.array([self.radius, 0.0, 0.0]))
