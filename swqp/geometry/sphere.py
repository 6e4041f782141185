"""Sphere (a circle in 2-D): the shape the paper uses, with closed forms for every query."""

from __future__ import annotations

import numpy as np

from swqp._validation import MAX_COORDINATE_M, as_positive
from swqp.errors import InvalidObstacleError
from swqp.geometry.base import Obstacle, SegmentDistance, _pose


def _unit_or_x(vectors: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Normalise rows; a zero row becomes e_0. Returns (units, norms)."""
    norm = np.linalg.norm(vectors, axis=1)
    units = np.zeros_like(vectors)
    nz = norm > 1e-15
    units[nz] = vectors[nz] / norm[nz, None]
    units[~nz, 0] = 1.0
    return units, norm


class Sphere(Obstacle):
    """Ball {y : ||y - c|| <= r} in 2-D (a circle) or 3-D.

    Args:
        center: (n,) centre, m, n in {2, 3}.
        radius: radius, m, > 0.
        velocity: (n,) constant velocity, m/s; ``None`` for a static sphere.
    """

    __slots__ = ("center", "radius", "velocity")

    def __init__(self, center: object, radius: object, velocity: object = None) -> None:
        c, v = _pose("Sphere", center, velocity)
        try:
            r = as_positive(radius, "Sphere radius", bound=MAX_COORDINATE_M)
        except ValueError as exc:
            raise InvalidObstacleError(str(exc)) from exc
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "radius", r)
        object.__setattr__(self, "velocity", v)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Sphere is immutable; use moved_to() or inflated()")

    def __repr__(self) -> str:
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        return f"Sphere(center={self.center.tolist()}, radius={self.radius:g}{vel})"

    @property
    def bounding_radius(self) -> float:
        return self.radius

    def inflated(self, margin: float) -> Sphere:
        m = float(margin)
        if not (np.isfinite(m) and m >= 0.0):
            raise InvalidObstacleError(f"inflation margin must be finite and >= 0, got {margin!r}")
        return self._with_radius(self.radius + m)

    def deflated(self, amount: float) -> Sphere:
        """The sphere with the radius reduced by ``amount``, m (0 <= amount < radius)."""
        a = float(amount)
        if not (np.isfinite(a) and 0.0 <= a < self.radius):
            raise InvalidObstacleError(
                f"deflation must be finite, >= 0 and < the radius {self.radius:g}, got {amount!r}"
            )
        return self._with_radius(self.radius - a)

    def _with_radius(self, radius: float) -> Sphere:
        # centre and velocity are already validated read-only arrays: share them
        resized = object.__new__(Sphere)
        object.__setattr__(resized, "center", self.center)
        object.__setattr__(resized, "radius", radius)
        object.__setattr__(resized, "velocity", self.velocity)
        return resized

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Sphere:
        return Sphere(center, self.radius, self.velocity if velocity is None else velocity)

    def _signed_distance(self, points: np.ndarray) -> np.ndarray:
        return np.linalg.norm(points - self.center, axis=1) - self.radius

    def _normal(self, points: np.ndarray) -> np.ndarray:
        return _unit_or_x(points - self.center)[0]

    def _support(self, directions: np.ndarray) -> np.ndarray:
        return directions @ self.center + self.radius * np.linalg.norm(directions, axis=1)

    def _support_point(self, directions: np.ndarray) -> np.ndarray:
        return self.center + self.radius * _unit_or_x(directions)[0]

    def _ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        w = self.center - origin
        ww = float(w @ w)
        if ww <= self.radius**2:
            return np.ones(directions.shape[0], dtype=bool)
        d, norm = _unit_or_x(directions)
        tca = d @ w
        perp2 = ww - tca**2
        return (tca >= 0.0) & (perp2 <= self.radius**2) & (norm > 1e-15)

    def _radial(self, directions: np.ndarray) -> np.ndarray:
        return np.full(directions.shape[0], self.radius)

    def _segment_distance(self, a: np.ndarray, b: np.ndarray) -> SegmentDistance:
        seg = b - a
        length2 = np.einsum("ij,ij->i", seg, seg)
        safe = np.where(length2 > 0.0, length2, 1.0)
        t = np.clip(np.einsum("ij,ij->i", self.center - a, seg) / safe, 0.0, 1.0)
        t = np.where(length2 > 0.0, t, 0.0)
        witness = a + t[:, None] * seg
        n, norm = _unit_or_x(witness - self.center)
        return SegmentDistance(norm - self.radius, t, n)


def segment_sphere_distances(
    a: np.ndarray, b: np.ndarray, centers: np.ndarray, radii: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Distances between c segments and s spheres at once, in closed form.

    Args:
        a, b: (c, n) segment end points, m.
        centers: (s, n) sphere centres, m; radii: (s,) radii, m.

    Returns:
        distance (c, s) signed, m; t (c, s) witness parameters in [0, 1];
        diff (c, s, n) witness point minus centre (not normalised).
    """
    seg = b - a
    length2 = np.einsum("ij,ij->i", seg, seg)
    safe = np.where(length2 > 0.0, length2, 1.0)
    rel = centers[None, :, :] - a[:, None, :]
    # np.minimum / np.maximum: np.clip's wrapper costs ~4 us more on arrays this small
    t = np.minimum(np.maximum(np.einsum("csk,ck->cs", rel, seg) / safe[:, None], 0.0), 1.0)
    diff = t[:, :, None] * seg[:, None, :] - rel
    return np.sqrt(np.einsum("csk,csk->cs", diff, diff)) - radii[None, :], t, diff
