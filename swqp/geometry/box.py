"""Box (a rectangle in 2-D): an oriented box with closed forms for every query."""

from __future__ import annotations

import itertools
from functools import cache

import numpy as np

from swqp.geometry.base import (
    Obstacle,
    SegmentDistance,
    _margin,
    _moved,
    _obstacle_frame,
    _positive_sizes,
    _rebuilt,
)


def _sign(x: np.ndarray) -> np.ndarray:
    """Sign with sign(0) = +1, so that every point gets a face."""
    return np.where(x < 0.0, -1.0, 1.0)


@cache
def _segment_candidates(n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r"""Constant matrices of :meth:`Box._segment_distance` in dimension n.

    Returns (H, B, P, |P|): the candidates :math:`t = (h^T H - z_0^T B) / (e^T B)` of
    the planes :math:`\sigma z_i = h_i`, the planes :math:`z_i = 0` and the crossings
    :math:`\sigma_i z_i - h_i = \sigma_j z_j - h_j` (columns of H, B), and the sign
    patterns P (rows, entries in {-1, 0, 1}, not all 0) of the outside pieces.
    """
    eye = np.eye(n)
    h_cols: list[np.ndarray] = []
    b_cols: list[np.ndarray] = []
    for i in range(n):
        for sign in (-1.0, 1.0):  # faces z_i = sign h_i
            h_cols.append(sign * eye[i])
            b_cols.append(eye[i])
        h_cols.append(np.zeros(n))  # kink of |z_i| at z_i = 0
        b_cols.append(eye[i])
    for i, j in itertools.combinations(range(n), 2):
        for si, sj in itertools.product((-1.0, 1.0), repeat=2):
            h_cols.append(eye[i] - eye[j])
            b_cols.append(si * eye[i] - sj * eye[j])
    patterns = np.array([p for p in itertools.product((-1.0, 0.0, 1.0), repeat=n) if any(p)])
    return np.array(h_cols).T, np.array(b_cols).T, patterns.T, np.abs(patterns).T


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
        return _rebuilt(  # type: ignore[return-value]
            Box,
            center=self.center,
            half_extents=self.half_extents + m,
            rotation=self.rotation,
            velocity=self.velocity,
        )

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Box:
        return _moved(self, center, velocity)  # type: ignore[return-value]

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
        return self._normal_local(self._local(points)) @ self.rotation.T

    def _normal_local(self, z: np.ndarray) -> np.ndarray:
        # Outside: direction from the closest point. Inside and on the boundary: the
        # normal of the nearest face (first one on ties, e.g. on the medial planes).
        q = np.abs(z) - self.half_extents
        qp = np.maximum(q, 0.0)
        norm = np.sqrt(np.einsum("ij,ij->i", qp, qp))
        nearest_face = np.arange(z.shape[1]) == np.argmax(q, axis=1)[:, None]
        with np.errstate(invalid="ignore", divide="ignore"):
            direction = np.where((norm > 0.0)[:, None], qp / norm[:, None], nearest_face)
        return _sign(z) * direction

    def _segment_distance(self, a: np.ndarray, b: np.ndarray) -> SegmentDistance:
        r"""Exact, in closed form: the best of a finite set of candidate parameters.

        In the body frame, with :math:`z(t) = z_0 + t e`, f(t) = sd(z(t)) is convex and,
        between consecutive breakpoints (the faces :math:`z_i = \pm h_i`, the kinks
        :math:`z_i = 0` of :math:`|z_i|` and the crossings of two
        :math:`|z_i| - h_i`), either linear (inside: the largest
        :math:`|z_i| - h_i`) or the root of a quadratic (outside: the sum of
        :math:`(\sigma_i z_i - h_i)^2` over a fixed set of axes and signs). So the
        minimum over [0, 1] is at 0, 1, a breakpoint, or the stationary point of one of
        those quadratics: 49 candidates in 3-D (20 in 2-D), evaluated at once. Exact to
        rounding; ties (a segment parallel to a face) give any of the minimisers.
        """
        rot = self.rotation
        h = self.half_extents
        z0 = (a - self.center) @ rot
        e = (b - a) @ rot
        hc, bc, pat, pat_abs = _segment_candidates(self.dim)
        with np.errstate(invalid="ignore", divide="ignore"):
            planes = (h @ hc - z0 @ bc) / (e @ bc)
            pieces = ((h * e) @ pat - (z0 * e) @ pat_abs) / ((e * e) @ pat_abs)
        ends = np.zeros((a.shape[0], 2))
        ends[:, 1] = 1.0
        # fmin/fmax also map the 0/0 of directions parallel to a plane to t = 1
        t = np.fmax(np.fmin(np.concatenate([ends, planes, pieces], axis=1), 1.0), 0.0)
        q = np.abs(z0[:, None, :] + t[:, :, None] * e[:, None, :]) - h
        qp = np.maximum(q, 0.0)
        sd = np.sqrt(np.einsum("mkn,mkn->mk", qp, qp)) + np.minimum(q.max(axis=2), 0.0)
        best = np.argmin(sd, axis=1)
        rows = np.arange(a.shape[0])
        t_best = t[rows, best]
        normal = self._normal_local(z0 + t_best[:, None] * e) @ rot.T
        return SegmentDistance(sd[rows, best], t_best, normal)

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
