"""Box (a rectangle in 2-D): an oriented box."""

from __future__ import annotations

import numpy as np

from swqp.geometry._kinds import BOX
from swqp.geometry.base import Obstacle, _margin, _name, _obstacle_frame, _positive_sizes, _rebuilt
from swqp.geometry.table import Row, embed_point, embed_rotation


class Box(Obstacle):
    r"""Oriented box :math:`\{c + R z : |z_i| \le h_i\}` in 2-D (a rectangle) or 3-D.

    Args:
        center: (n,) centre, m, n in {2, 3}.
        half_extents: (n,) half side lengths h along the body axes, m, each > 0.
        rotation: n x n rotation whose columns are the body axes in the world frame;
            ``None`` for axis-aligned.
        velocity: (n,) constant velocity, m/s; ``None`` for a static box.
        name: optional name.
    """

    __slots__ = ("center", "half_extents", "rotation", "velocity", "name")

    half_extents: np.ndarray
    rotation: np.ndarray

    def __init__(
        self,
        center: object,
        half_extents: object,
        rotation: object = None,
        velocity: object = None,
        name: str | None = None,
    ) -> None:
        c, rot, v = _obstacle_frame("Box", center, rotation, velocity)
        object.__setattr__(self, "center", c)
        object.__setattr__(
            self, "half_extents", _positive_sizes("Box", "half_extents", half_extents, c.shape[0])
        )
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "name", _name("Box", name))

    def __repr__(self) -> str:
        rot = (
            ""
            if np.array_equal(self.rotation, np.eye(self.dim))
            else f", rotation={self.rotation.tolist()}"
        )
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        sizes = self.half_extents.tolist()
        return f"Box(center={self.center.tolist()}, half_extents={sizes}{rot}{vel})"

    @property
    def bounding_radius(self) -> float:
        """Half the diagonal, ||h||, m."""
        return float(np.linalg.norm(self.half_extents))

    def inflated(self, margin: float) -> Box:
        """The box with half-extents h + margin: the smallest box containing the box
        grown by the ball of radius ``margin`` (which has rounded edges)."""
        m = _margin("Box", margin)
        return _rebuilt(  # type: ignore[return-value]
            Box, center=self.center, half_extents=self.half_extents + m, rotation=self.rotation,
            velocity=self.velocity, name=self.name,
        )  # fmt: skip

    def _make_row(self) -> Row:
        size = np.empty(3)
        size[: self.dim] = self.half_extents
        if self.dim == 2:  # a z extent larger than any in-plane depth is never nearest
            size[2] = 2.0 * float(self.half_extents.max())
        return Row(BOX, embed_point(self.center), embed_rotation(self.rotation), size)
