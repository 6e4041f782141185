"""Cylinder (3-D only): a solid circular cylinder with closed forms for every query."""

from __future__ import annotations

import math

import numpy as np

from swqp.geometry.base import (
    Obstacle,
    SegmentDistance,
    _convex_segment_minimum,
    _margin,
    _moved,
    _obstacle_frame,
    _positive_scalar,
    _rebuilt,
)


def _sign(x: np.ndarray) -> np.ndarray:
    """Sign with sign(0) = +1."""
    return np.where(x < 0.0, -1.0, 1.0)


class Cylinder(Obstacle):
    r"""Solid cylinder :math:`\{c + R z : z_1^2 + z_2^2 \le r^2, |z_3| \le h\}` in 3-D.

    The axis is the third column of ``rotation`` (the body z axis).

    Args:
        center: (3,) centre of the axis segment, m.
        radius: radius r, m, > 0.
        half_height: half the length h of the axis, m, > 0.
        rotation: 3 x 3 rotation whose columns are the body axes in the world frame;
            ``None`` for a cylinder along the world z axis.
        velocity: (3,) constant velocity, m/s; ``None`` for a static cylinder.
    """

    __slots__ = ("center", "half_height", "radius", "rotation", "velocity")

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
    ) -> None:
        c, rot, v = _obstacle_frame("Cylinder", center, rotation, velocity, dims=(3,))
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", _positive_scalar("Cylinder", "radius", radius))
        object.__setattr__(
            self, "half_height", _positive_scalar("Cylinder", "half_height", half_height)
        )
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Cylinder is immutable; use moved_to() or inflated()")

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

    # ------------------------------------------------------------------ basics
    @property
    def axis(self) -> np.ndarray:
        """(3,) unit axis direction in the world frame."""
        return self.rotation[:, 2]

    @property
    def bounding_radius(self) -> float:
        """Distance from the centre to a rim point, sqrt(r^2 + h^2), m."""
        return float(np.hypot(self.radius, self.half_height))

    def inflated(self, margin: float) -> Cylinder:
        """The cylinder with radius r + margin and half-height h + margin.

        The exact Minkowski sum with a ball has rounded rims; this is the smallest
        cylinder containing it, hence conservative.
        """
        m = _margin("Cylinder", margin)
        return _rebuilt(  # type: ignore[return-value]
            Cylinder,
            center=self.center,
            radius=self.radius + m,
            half_height=self.half_height + m,
            rotation=self.rotation,
            velocity=self.velocity,
        )

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Cylinder:
        return _moved(self, center, velocity)  # type: ignore[return-value]

    # ---------------------------------------------------------------- geometry
    def _local(self, points: np.ndarray) -> np.ndarray:
        return (points - self.center) @ self.rotation

    def _excess(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(rho - r, |z_3| - h, rho): a 2-D box problem in the (rho, z_3) half-plane."""
        rho = np.hypot(z[:, 0], z[:, 1])
        return rho - self.radius, np.abs(z[:, 2]) - self.half_height, rho

    def _signed_distance(self, points: np.ndarray) -> np.ndarray:
        # Exact: sd = ||(max(dr, 0), max(dz, 0))|| + min(max(dr, dz), 0).
        dr, dz, _ = self._excess(self._local(points))
        outside = np.hypot(np.maximum(dr, 0.0), np.maximum(dz, 0.0))
        return outside + np.minimum(np.maximum(dr, dz), 0.0)

    def _normal(self, points: np.ndarray) -> np.ndarray:
        z = self._local(points)
        dr, dz, rho = self._excess(z)
        on_axis = rho <= 1e-15
        safe = np.where(on_axis, 1.0, rho)
        e_rho = np.zeros_like(z)
        e_rho[:, 0] = np.where(on_axis, 1.0, z[:, 0] / safe)
        e_rho[:, 1] = np.where(on_axis, 0.0, z[:, 1] / safe)
        e_ax = np.zeros_like(z)
        e_ax[:, 2] = _sign(z[:, 2])
        wr = np.maximum(dr, 0.0)
        wz = np.maximum(dz, 0.0)
        norm = np.hypot(wr, wz)
        out = norm > 0.0
        # inside: the nearest of the side (dr) and the caps (dz)
        wr = np.where(out, wr / np.where(out, norm, 1.0), (dr >= dz).astype(float))
        wz = np.where(out, wz / np.where(out, norm, 1.0), (dr < dz).astype(float))
        n_local = wr[:, None] * e_rho + wz[:, None] * e_ax
        return n_local @ self.rotation.T

    def _sd_normal_one(
        self, x: float, y: float, z: float, hint: object
    ) -> tuple[float, float, float, float, None]:
        """Signed distance and body-frame outward normal of one body-frame point.

        The same closed forms as :meth:`_signed_distance` and :meth:`_normal`, on floats.
        """
        rho = math.hypot(x, y)
        dr, dz = rho - self.radius, abs(z) - self.half_height
        ex, ey = (x / rho, y / rho) if rho > 1e-15 else (1.0, 0.0)
        sz = -1.0 if z < 0.0 else 1.0
        wr, wz = max(dr, 0.0), max(dz, 0.0)
        if wr > 0.0 or wz > 0.0:
            norm = math.hypot(wr, wz)
            wr, wz = wr / norm, wz / norm
            return norm, wr * ex, wr * ey, wz * sz, None
        if dr >= dz:  # inside: the nearest of the side and the caps
            return dr, ex, ey, 0.0, None
        return dz, 0.0, 0.0, sz, None

    def _segment_distance(self, a: np.ndarray, b: np.ndarray) -> SegmentDistance:
        """Root search on the derivative along each segment (:func:`_convex_segment_minimum`).

        In the body frame, with the closed-form distance and normal; distance within
        1e-12 m of the exact minimum.
        """
        rot = self.rotation
        res = _convex_segment_minimum(self._sd_normal_one, (a - self.center) @ rot, (b - a) @ rot)
        return SegmentDistance(res.distance, res.t, res.normal @ rot.T)

    def _support(self, directions: np.ndarray) -> np.ndarray:
        # h(u) = u.c + r ||(R^T u)_{12}|| + h |(R^T u)_3|
        w = directions @ self.rotation
        return (
            directions @ self.center
            + self.radius * np.hypot(w[:, 0], w[:, 1])
            + self.half_height * np.abs(w[:, 2])
        )

    def _support_point(self, directions: np.ndarray) -> np.ndarray:
        w = directions @ self.rotation
        lat = np.hypot(w[:, 0], w[:, 1])
        flat = lat <= 1e-15
        safe = np.where(flat, 1.0, lat)
        z = np.zeros_like(w)
        z[:, 0] = self.radius * np.where(flat, 1.0, w[:, 0] / safe)
        z[:, 1] = self.radius * np.where(flat, 0.0, w[:, 1] / safe)
        z[:, 2] = self.half_height * _sign(w[:, 2])
        return self.center + z @ self.rotation.T

    def _ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        # Intersect the t-interval inside the infinite cylinder (a quadratic in t)
        # with the t-interval inside the cap slab |o_3 + t d_3| <= h, and with t >= 0.
        o = (origin - self.center) @ self.rotation
        d = directions @ self.rotation
        dn = np.linalg.norm(d, axis=1)
        zero = dn <= 1e-300
        d = d / np.where(zero, 1.0, dn)[:, None]
        r, h = self.radius, self.half_height
        # lateral: ||o_xy + t d_xy||^2 <= r^2; closest approach at t* = -o.d / a
        a = d[:, 0] ** 2 + d[:, 1] ** 2
        o2 = o[0] ** 2 + o[1] ** 2
        lateral = a > 1e-24
        safe_a = np.where(lateral, a, 1.0)
        od = o[0] * d[:, 0] + o[1] * d[:, 1]
        t_mid = -od / safe_a
        perp2 = o2 - od**2 / safe_a
        half = np.sqrt(np.maximum(r * r - perp2, 0.0) / safe_a)
        meets = perp2 <= r * r
        inside_xy = o2 <= r * r
        lo = np.where(
            lateral, np.where(meets, t_mid - half, np.inf), np.where(inside_xy, -np.inf, np.inf)
        )
        hi = np.where(
            lateral, np.where(meets, t_mid + half, -np.inf), np.where(inside_xy, np.inf, -np.inf)
        )
        # axial slab
        axial = np.abs(d[:, 2]) > 1e-15
        safe_d = np.where(axial, d[:, 2], 1.0)
        t1 = (-h - o[2]) / safe_d
        t2 = (h - o[2]) / safe_d
        in_slab = abs(o[2]) <= h
        lo_z = np.where(axial, np.minimum(t1, t2), -np.inf if in_slab else np.inf)
        hi_z = np.where(axial, np.maximum(t1, t2), np.inf if in_slab else -np.inf)
        t_enter = np.maximum(np.maximum(lo, lo_z), 0.0)
        t_exit = np.minimum(hi, hi_z)
        hit = t_exit >= t_enter
        # a zero direction is the single point origin
        return np.where(zero, inside_xy and in_slab, hit)

    def _radial(self, directions: np.ndarray) -> np.ndarray:
        # rho(u) = min(r / ||u_12||, h / |u_3|) in the body frame.
        w = directions @ self.rotation
        lat = np.hypot(w[:, 0], w[:, 1])
        ax = np.abs(w[:, 2])
        with np.errstate(divide="ignore"):
            return np.minimum(
                np.where(lat > 0.0, self.radius / lat, np.inf),
                np.where(ax > 0.0, self.half_height / ax, np.inf),
            )
