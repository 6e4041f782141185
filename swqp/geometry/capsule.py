"""Capsule (a stadium in 2-D): the points within ``radius`` of a segment."""

from __future__ import annotations

import numpy as np

from swqp._validation import MAX_COORDINATE_M, as_vector
from swqp.errors import InvalidInputError, InvalidObstacleError
from swqp.geometry._kinds import CAPSULE
from swqp.geometry.base import (
    Obstacle,
    _margin,
    _name,
    _obstacle_frame,
    _positive_scalar,
    _rebuilt,
)
from swqp.geometry.table import Row, embed_point, embed_rotation


class Capsule(Obstacle):
    r"""Capsule :math:`\{y : \operatorname{dist}(y, [c - \ell w, c + \ell w]) \le r\}`.

    The axis w is the last column of ``rotation`` (the body z axis in 3-D, the body y
    axis in 2-D). In 2-D this is a stadium.

    Args:
        center: (n,) midpoint of the axis segment, m, n in {2, 3}.
        radius: radius r, m, > 0.
        half_length: half the length of the axis segment, m, >= 0 (0 gives a ball).
        rotation: n x n rotation whose columns are the body axes in the world frame;
            ``None`` for a capsule along the last world axis.
        velocity: (n,) constant velocity, m/s; ``None`` for a static capsule.
        name: optional name.
    """

    __slots__ = ("center", "half_length", "radius", "rotation", "velocity", "name")

    radius: float
    half_length: float
    rotation: np.ndarray

    def __init__(
        self,
        center: object,
        radius: object,
        half_length: object,
        rotation: object = None,
        velocity: object = None,
        name: str | None = None,
    ) -> None:
        c, rot, v = _obstacle_frame("Capsule", center, rotation, velocity)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", _positive_scalar("Capsule", "radius", radius))
        object.__setattr__(
            self,
            "half_length",
            _positive_scalar("Capsule", "half_length", half_length, allow_zero=True),
        )
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "name", _name("Capsule", name))

    @classmethod
    def from_endpoints(
        cls, p0: object, p1: object, radius: float, velocity: object = None, name: str | None = None
    ) -> Capsule:
        """The capsule of ``radius`` m around the segment [p0, p1] ((n,) each, m)."""
        try:
            a = as_vector(p0, "Capsule p0", bound=MAX_COORDINATE_M)
            b = as_vector(p1, "Capsule p1", a.shape[0], bound=MAX_COORDINATE_M)
        except InvalidInputError as exc:
            raise InvalidObstacleError(str(exc)) from exc
        if a.shape[0] not in (2, 3):
            raise InvalidObstacleError(
                f"Capsule end points must have 2 or 3 coordinates, got {a.shape[0]}"
            )
        axis = b - a
        length = float(np.linalg.norm(axis))
        rot = _frame_with_last_axis(axis / length if length > 0.0 else np.eye(a.shape[0])[-1])
        return cls(0.5 * (a + b), radius, 0.5 * length, rot, velocity, name)

    def __repr__(self) -> str:
        rot = (
            ""
            if np.array_equal(self.rotation, np.eye(self.dim))
            else f", rotation={self.rotation.tolist()}"
        )
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        return (
            f"Capsule(center={self.center.tolist()}, radius={self.radius:g}, "
            f"half_length={self.half_length:g}{rot}{vel})"
        )

    @property
    def axis(self) -> np.ndarray:
        """(n,) unit axis direction in the world frame."""
        return self.rotation[:, -1]

    @property
    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """The axis segment's end points, (n,) each, m."""
        half = self.half_length * self.axis
        return self.center - half, self.center + half

    @property
    def bounding_radius(self) -> float:
        """half_length + radius, m."""
        return self.half_length + self.radius

    def inflated(self, margin: float) -> Capsule:
        """The capsule with radius r + margin: exactly the grown capsule."""
        m = _margin("Capsule", margin)
        return _rebuilt(  # type: ignore[return-value]
            Capsule, center=self.center, radius=self.radius + m, half_length=self.half_length,
            rotation=self.rotation, velocity=self.velocity, name=self.name,
        )  # fmt: skip

    def _make_row(self) -> Row:
        size = np.array([self.radius, self.half_length, 0.0])
        rotation = embed_rotation(self.rotation, axis_last=True)
        return Row(CAPSULE, embed_point(self.center), rotation, size)


def _frame_with_last_axis(axis: np.ndarray) -> np.ndarray:
    """A proper rotation whose last column is the unit ``axis`` (n = 2 or 3)."""
    n = axis.shape[0]
    if n == 2:
        return np.array([[axis[1], axis[0]], [-axis[0], axis[1]]])
    helper = np.eye(3)[int(np.argmin(np.abs(axis)))]
    x = np.cross(helper, axis)
    x /= np.linalg.norm(x)
    y = np.cross(axis, x)
    return np.column_stack([x, y, axis])
