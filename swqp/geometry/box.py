"""Box (a rectangle in 2-D): an oriented box with closed forms for every query."""

from __future__ import annotations

import numpy as np

from swqp.geometry.base import Obstacle, _margin, _obstacle_frame, _positive_sizes


def _sign(x: np.ndarray) -> np.ndarray:
    """Sign with sign(0) = +1, so that every point gets a face."""
    return np.where(x < 0.0, -1.0, 1.0)


class Box(Obstacle):
    r"""Oriented box :math:`\{c + R z : |z_i| \le h_i\}` in 2-D (a rectangle) or 3-D.

    Args:
        center: (n,) centre, m, n in {2, 3}.
        half_extents: (n,) half side lengths h along the body axes, m, each > 0.
        rotation: n x n rotation whose columns are the body axes in the world frame;
            ``None`` for axis-aligned.
        velocity: (n,) constant velocity, m/s; ``None`` for a static box.
    """

    __slots__ = ("center", "half_extents", "rotation", "velocity")

    half_extents: np.ndarray
    rotation: np.ndarray

    def __init__(
        self,
        center: object,
        half_extents: object,
        rotation: object = None,
        velocity: object = None,
    ) -> None:
        c, rot, v = _obstacle_frame("Box", center, rotation, velocity)
        h = _positive_sizes("Box", "half_extents", half_extents, c.shape[0])
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "half_extents", h)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Box is immutable; use moved_to() or inflated()")

    def __repr__(self) -> str:
        rot = (
            ""
            if np.array_equal(self.rotation, np.eye(self.dim))
            else f", rotation={self.rotation.tolist()}"
        )
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        sizes = self.half_extents.tolist()
        return f"Box(center={self.center.tolist()}, half_extents={sizes}{rot}{vel})"

    # ------------------------------------------------------------------ basics
    @property
    def bounding_radius(self) -> float:
        """Half the diagonal, ||h||, m."""
        return float(np.linalg.norm(self.half_extents))

    def inflated(self, margin: float) -> Box:
        """The box with half-extents h + margin.

        This is the smallest box containing the Minkowski sum with the ball of radius
        ``margin`` (the sum has rounded edges; the box adds the corners), so it is
        conservative: its signed distance is never larger than ``sd(p) - margin``.
        """
        m = _margin("Box", margin)
        return Box(self.center, self.half_extents + m, self.rotation, self.velocity)

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Box:
        vel = self.velocity if velocity is None else velocity
        return Box(center, self.half_extents, self.rotation, vel)

    # ---------------------------------------------------------------- geometry
    def _local(self, points: np.ndarray) -> np.ndarray:
        """Body-frame coordinates R^T (p - c) of (m, n) points."""
        return (points - self.center) @ self.rotation

    def _signed_distance(self, points: np.ndarray) -> np.ndarray:
        # Exact: q = |z| - h; sd = ||max(q, 0)|| + min(max_i q_i, 0).
        q = np.abs(self._local(points)) - self.half_extents
        outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
        return outside + np.minimum(q.max(axis=1), 0.0)

    def _normal(self, points: np.ndarray) -> np.ndarray:
        # Outside: direction from the closest point. Inside and on the boundary: the
        # normal of the nearest face (first one on ties, e.g. on the medial planes).
        z = self._local(points)
        q = np.abs(z) - self.half_extents
        qp = np.maximum(q, 0.0)
        norm = np.linalg.norm(qp, axis=1)
        out = norm > 0.0
        n_local = np.zeros_like(z)
        n_local[out] = _sign(z[out]) * qp[out] / norm[out, None]
        rows = np.flatnonzero(~out)
        k = np.argmax(q[rows], axis=1)
        n_local[rows, k] = _sign(z[rows, k])
        return n_local @ self.rotation.T

    def _support(self, directions: np.ndarray) -> np.ndarray:
        # h(u) = u.c + sum_i h_i |(R^T u)_i|
        return directions @ self.center + np.abs(directions @ self.rotation) @ self.half_extents

    def _support_point(self, directions: np.ndarray) -> np.ndarray:
        corner = _sign(directions @ self.rotation) * self.half_extents
        return self.center + corner @ self.rotation.T

    def _ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        # Slab test in the body frame: intersect the parameter intervals of the n slabs
        # |o_i + t d_i| <= h_i with t >= 0.
        o = (origin - self.center) @ self.rotation
        d = directions @ self.rotation
        h = self.half_extents
        parallel = np.abs(d) <= 1e-15 * np.linalg.norm(d, axis=1, keepdims=True)
        parallel |= d == 0.0
        safe = np.where(parallel, 1.0, d)
        t1 = (-h - o) / safe
        t2 = (h - o) / safe
        inside_slab = np.abs(o) <= h  # (n,) for parallel axes
        lo = np.where(parallel, np.where(inside_slab, -np.inf, np.inf), np.minimum(t1, t2))
        hi = np.where(parallel, np.where(inside_slab, np.inf, -np.inf), np.maximum(t1, t2))
        t_enter = np.maximum(lo.max(axis=1), 0.0)
        t_exit = hi.min(axis=1)
        return t_exit >= t_enter

    def _radial(self, directions: np.ndarray) -> np.ndarray:
        # rho(u) = 1 / max_i |(R^T u)_i| / h_i: the first slab the ray leaves.
        return 1.0 / np.max(np.abs(directions @ self.rotation) / self.half_extents, axis=1)
