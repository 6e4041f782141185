r"""Capsule (a stadium in 2-D): the set of points within ``radius`` of a segment.

A capsule is exactly a segment ⊕ a ball, so every query has a closed form, inflation
is exact, and the distance to another segment is a segment-segment distance.
"""

from __future__ import annotations

import numpy as np

from swqp._validation import as_vector
from swqp.errors import InvalidInputError, InvalidObstacleError
from swqp.geometry.base import (
    Obstacle,
    SegmentDistance,
    _margin,
    _moved,
    _obstacle_frame,
    _positive_scalar,
)
from swqp.geometry.sphere import _unit_or_x


def _point_segment_t(p: np.ndarray, a: np.ndarray, e: np.ndarray) -> np.ndarray:
    """(m,) clamped parameter of the point of a + t e, t in [0, 1], closest to p (m, n)."""
    ee = np.einsum("ij,ij->i", e, e) if e.ndim == 2 else float(e @ e)
    num = np.einsum("ij,ij->i", p - a, e) if e.ndim == 2 else (p - a) @ e
    safe = np.where(ee > 0.0, ee, 1.0)
    return np.where(ee > 0.0, np.clip(num / safe, 0.0, 1.0), 0.0)


def segment_segment_closest(
    a: np.ndarray, e: np.ndarray, b: np.ndarray, f: np.ndarray, ray: bool = False
) -> tuple[np.ndarray, np.ndarray]:
    """Closest parameters of m pairs of segments ``a + s e`` and ``b + t f``.

    Args:
        a, e: (m, n) start and direction of the first segments, s in [0, 1]
            (s in [0, inf) when ``ray`` is True).
        b, f: (m, n) start and direction of the second segments, t in [0, 1].

    Returns:
        (s, t), each (m,). The squared distance ||a + s e - b - t f||^2 is a convex
        quadratic, so its minimum over the rectangle is the unconstrained stationary
        point when that is feasible, else the best of the edge minima (each a
        point-segment problem in closed form).
    """
    m = a.shape[0]
    w = a - b
    ee = np.einsum("ij,ij->i", e, e)
    ff = np.einsum("ij,ij->i", f, f)
    ef = np.einsum("ij,ij->i", e, f)
    we = np.einsum("ij,ij->i", w, e)
    wf = np.einsum("ij,ij->i", w, f)
    det = ee * ff - ef * ef
    cands_s: list[np.ndarray] = []
    cands_t: list[np.ndarray] = []
    # interior stationary point (non-parallel segments)
    ok = det > 1e-12 * np.maximum(ee * ff, 1e-300)
    safe = np.where(ok, det, 1.0)
    s_int = (ef * wf - ff * we) / safe
    t_int = (ee * wf - ef * we) / safe
    s_hi = np.inf if ray else 1.0
    feasible = ok & (s_int >= 0.0) & (s_int <= s_hi) & (t_int >= 0.0) & (t_int <= 1.0)
    cands_s.append(np.where(feasible, s_int, 0.0))
    cands_t.append(np.where(feasible, t_int, 0.0))
    # edges s = 0 (and s = 1 for a segment): point a + s e against segment 2
    for s_edge in (0.0,) if ray else (0.0, 1.0):
        s = np.full(m, s_edge)
        cands_s.append(s)
        cands_t.append(_point_segment_t(a + s_edge * e, b, f))
    # edges t = 0 and t = 1: point of segment 2 against segment (or ray) 1
    for t_edge in (0.0, 1.0):
        p = b + t_edge * f
        safe_e = np.where(ee > 0.0, ee, 1.0)
        s = np.einsum("ij,ij->i", p - a, e) / safe_e
        s = np.where(ee > 0.0, np.clip(s, 0.0, s_hi), 0.0)
        cands_s.append(s)
        cands_t.append(np.full(m, t_edge))
    s_all = np.stack(cands_s, axis=1)
    t_all = np.stack(cands_t, axis=1)
    diff = w[:, None, :] + s_all[..., None] * e[:, None, :] - t_all[..., None] * f[:, None, :]
    dist2 = np.einsum("ijk,ijk->ij", diff, diff)
    dist2 = np.where(np.isfinite(dist2), dist2, np.inf)
    best = np.argmin(dist2, axis=1)
    rows = np.arange(m)
    return s_all[rows, best], t_all[rows, best]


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
    """

    __slots__ = ("center", "half_length", "radius", "rotation", "velocity")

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

    @classmethod
    def from_endpoints(
        cls, p0: object, p1: object, radius: float, velocity: object = None
    ) -> Capsule:
        """The capsule of ``radius`` m around the segment [p0, p1] ((n,) each, m)."""
        try:
            a = as_vector(p0, "Capsule p0")
            b = as_vector(p1, "Capsule p1", a.shape[0])
        except InvalidInputError as exc:
            raise InvalidObstacleError(str(exc)) from exc
        if a.shape[0] not in (2, 3):
            raise InvalidObstacleError(
                f"Capsule end points must have 2 or 3 coordinates, got {a.shape[0]}"
            )
        axis = b - a
        length = float(np.linalg.norm(axis))
        rot = _frame_with_last_axis(axis / length if length > 0.0 else np.eye(a.shape[0])[-1])
        return cls(0.5 * (a + b), radius, 0.5 * length, rot, velocity)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Capsule is immutable; use moved_to() or inflated()")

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

    # ------------------------------------------------------------------ basics
    @property
    def axis(self) -> np.ndarray:
        """(n,) unit axis direction in the world frame."""
        return self.rotation[:, -1]

    @property
    def endpoints(self) -> tuple[np.ndarray, np.ndarray]:
        """The two (n,) end points of the axis segment, m."""
        half = self.half_length * self.axis
        return self.center - half, self.center + half

    @property
    def bounding_radius(self) -> float:
        """half_length + radius, m."""
        return self.half_length + self.radius

    def inflated(self, margin: float) -> Capsule:
        """The capsule with radius r + margin: exactly the Minkowski sum with the ball."""
        m = _margin("Capsule", margin)
        return Capsule(self.center, self.radius + m, self.half_length, self.rotation, self.velocity)

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Capsule:
        return _moved(self, center, velocity)  # type: ignore[return-value]

    # ---------------------------------------------------------------- geometry
    def _core_offset(self, points: np.ndarray) -> np.ndarray:
        """(m, n) vectors from the closest axis-segment point to each point."""
        p0, _ = self.endpoints
        e = 2.0 * self.half_length * self.axis
        t = _point_segment_t(points, p0, e)
        return points - (p0 + t[:, None] * e)

    def _unit_offset(self, offset: np.ndarray) -> np.ndarray:
        """Normalise offsets; points on the axis get the first body axis (normal to it)."""
        norm = np.linalg.norm(offset, axis=1)
        on_axis = norm <= 1e-15
        out = offset / np.where(on_axis, 1.0, norm)[:, None]
        out[on_axis] = self.rotation[:, 0]
        return out

    def _signed_distance(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(self._core_offset(points), axis=1) - self.radius

    def _normal(self, points: np.ndarray) -> np.ndarray:
        return self._unit_offset(self._core_offset(points))

    def _support(self, directions: np.ndarray) -> np.ndarray:
        # h(u) = u.c + l |u.w| + r ||u||
        return (
            directions @ self.center
            + self.half_length * np.abs(directions @ self.axis)
            + self.radius * np.linalg.norm(directions, axis=1)
        )

    def _support_point(self, directions: np.ndarray) -> np.ndarray:
        side = np.where(directions @ self.axis < 0.0, -1.0, 1.0)
        return (
            self.center
            + (side * self.half_length)[:, None] * self.axis
            + self.radius * _unit_or_x(directions)[0]
        )

    def _ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        # The ray meets the capsule iff its distance to the axis segment is <= r.
        m = directions.shape[0]
        p0, _ = self.endpoints
        e = np.broadcast_to(2.0 * self.half_length * self.axis, (m, self.dim))
        o = np.broadcast_to(origin, (m, self.dim))
        d, norm = _unit_or_x(directions)
        d = np.where((norm > 1e-300)[:, None], d, 0.0)
        s, t = segment_segment_closest(o, d, np.broadcast_to(p0, (m, self.dim)), e, ray=True)
        gap = o + s[:, None] * d - (p0 + t[:, None] * e)
        return np.einsum("ij,ij->i", gap, gap) <= self.radius**2

    def _radial(self, directions: np.ndarray) -> np.ndarray:
        # Body frame, axis coordinate u_a and lateral norm u_l of the unit direction:
        # the far exit of the central cylinder min(r / u_l, l / |u_a|), or of the end
        # ball around l sign(u_a) w, l |u_a| + sqrt(r^2 - l^2 u_l^2), whichever is larger.
        ua = np.abs(directions @ self.axis)
        ul = np.sqrt(np.maximum(1.0 - ua**2, 0.0))
        r, ell = self.radius, self.half_length
        with np.errstate(divide="ignore"):
            cyl = np.minimum(
                np.where(ul > 0.0, r / ul, np.inf),
                np.where(ua > 0.0, ell / ua, np.inf),
            )
        disc = r * r - (ell * ul) ** 2
        ball = np.where(disc >= 0.0, ell * ua + np.sqrt(np.maximum(disc, 0.0)), 0.0)
        return np.maximum(cyl, ball)

    def _segment_distance(self, a: np.ndarray, b: np.ndarray) -> SegmentDistance:
        m = a.shape[0]
        p0, _ = self.endpoints
        e = np.broadcast_to(2.0 * self.half_length * self.axis, (m, self.dim))
        seg = b - a
        t, s = segment_segment_closest(a, seg, np.broadcast_to(p0, (m, self.dim)), e)
        offset = a + t[:, None] * seg - (p0 + s[:, None] * e)
        dist = np.linalg.norm(offset, axis=1) - self.radius
        return SegmentDistance(dist, t, self._unit_offset(offset))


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
