"""The obstacle interface every convex primitive implements.

An obstacle is an immutable value: a convex set in R^n (n = 2 or 3) with an
optional constant velocity. Everything the reshaper, the modulation and the QP
need is a vectorised query on it:

* :meth:`Obstacle.signed_distance` / :meth:`Obstacle.normal` -- Euclidean signed
  distance (negative inside) and its gradient, the outward unit normal;
* :meth:`Obstacle.support` -- the support function h(u) = max_{y in O} u.y, from
  which conservative polytopes of convex hulls are built (DESIGN 3.2);
* :meth:`Obstacle.ray_hits` -- whether a ray meets the set, which is the exact
  shadow test of the admissible kernel (DESIGN 3.1);
* :meth:`Obstacle.radial` / :meth:`Obstacle.gamma` -- the star-shaped view from the
  reference point (the centre) used by the modulation;
* :meth:`Obstacle.segment_distance` -- distance to a segment, for link capsules.

Shapes must be *conservative* wherever they are not exact: a reported distance
is never larger than the true Euclidean distance outside the set.
"""

from __future__ import annotations

import abc
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from swqp._validation import (
    MAX_COORDINATE_M,
    MAX_SPEED_MPS,
    as_points,
    as_positive,
    as_rotation,
    as_vector,
)
from swqp.errors import InvalidInputError, InvalidObstacleError

_GOLDEN = (math.sqrt(5.0) - 1.0) / 2.0
#: :func:`_convex_segment_minimum` stops when the best value is within this of a
#: certified lower bound of the minimum, m.
_SEGMENT_GAP_M = 1e-12
#: Iteration cap of :func:`_convex_segment_minimum` (typically 3-8 are used).
_SEGMENT_MAX_ITER = 60

#: ``(x, y, z, hint | None) -> (sd, nx, ny, nz, hint)``: signed distance and outward unit
#: normal (sd gradient; a subgradient where sd has a kink) of one point, on floats (2-D
#: shapes get z = 0 and return nz = 0). The hint is shape-defined warm-start data for
#: the next call at a point nearby.
SdNormal = Callable[..., tuple[float, float, float, float, Any]]


@dataclass(frozen=True)
class SegmentDistance:
    """Distances between ``m`` segments and one set.

    Attributes:
        distance: (m,) signed distance, m; negative when the segment penetrates.
        t: (m,) parameter in [0, 1] of the witness point p0 + t (p1 - p0).
        normal: (m, n) unit normal at the witness point, pointing away from the set:
            moving the segment along it increases the distance at unit rate (for a
            hull proxy, its certified bound, at a rate <= 1 at a kink of the bound:
            :meth:`swqp.starworld.Proxy.segment_distance`).
    """

    distance: np.ndarray
    t: np.ndarray
    normal: np.ndarray


class Obstacle(abc.ABC):
    """A convex obstacle in 2-D or 3-D. Subclasses are immutable values."""

    #: (n,) centre, m. It is the reference point of the shape seen as a star.
    center: np.ndarray
    #: (n,) constant linear velocity, m/s (zeros when static).
    velocity: np.ndarray

    # ------------------------------------------------------------------ basics
    @property
    def dim(self) -> int:
        """Dimension n of the space (2 or 3)."""
        return int(self.center.shape[0])

    @property
    def reference_point(self) -> np.ndarray:
        """(n,) point the set is star-shaped about (the centre, for convex sets)."""
        return self.center

    @property
    def is_moving(self) -> bool:
        """True when the velocity is non-zero."""
        return bool(self.velocity.any())  # the method: np.any(v != 0) costs ~2 us more

    @property
    @abc.abstractmethod
    def bounding_radius(self) -> float:
        """Radius of a ball about :attr:`center` that contains the set, m."""

    @abc.abstractmethod
    def inflated(self, margin: float) -> Obstacle:
        """The same type of shape grown by ``margin`` metres (conservatively)."""

    @abc.abstractmethod
    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Obstacle:
        """A copy with another centre (and velocity, if given)."""

    def translated(self, offset: np.ndarray) -> Obstacle:
        """A copy moved by ``offset`` (n,), m."""
        return self.moved_to(self.center + np.asarray(offset, dtype=float))

    def predicted(self, dt: float) -> Obstacle:
        """Where the obstacle is after ``dt`` seconds at constant velocity."""
        return self.moved_to(self.center + self.velocity * dt)

    # --------------------------------------------------------------- geometry
    @abc.abstractmethod
    def _signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed distance of validated (m, n) points."""

    @abc.abstractmethod
    def _normal(self, points: np.ndarray) -> np.ndarray:
        """Outward unit normals at validated (m, n) points."""

    @abc.abstractmethod
    def _support(self, directions: np.ndarray) -> np.ndarray:
        """Support function of validated (m, n) directions (any length)."""

    @abc.abstractmethod
    def _ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """Whether rays ``origin + t d, t >= 0`` meet the closed set."""

    @abc.abstractmethod
    def _radial(self, directions: np.ndarray) -> np.ndarray:
        """Distance from the centre to the boundary along unit ``directions``."""

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Signed Euclidean distance, m, of (m, n) points; negative inside."""
        return self._signed_distance(as_points(points, "points", self.dim))

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Alias of :meth:`signed_distance` (the star-shaped protocol's name)."""
        return self.signed_distance(points)

    def normal(self, points: np.ndarray) -> np.ndarray:
        """(m, n) outward unit normal: gradient of the signed distance."""
        return self._normal(as_points(points, "points", self.dim))

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points in the closed set."""
        return self.signed_distance(points) <= 0.0

    def support(self, directions: np.ndarray) -> np.ndarray:
        """Support function h(u) = max_{y in O} u.y for (m, n) directions ``u``."""
        return self._support(as_points(directions, "directions", self.dim))

    def support_point(self, directions: np.ndarray) -> np.ndarray:
        """(m, n) a point of the set attaining :meth:`support` (unit directions)."""
        return self._support_point(as_points(directions, "directions", self.dim))

    def _support_point(self, directions: np.ndarray) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__} has no support_point")

    def ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(m,) whether the rays from ``origin`` (n,) along (m, n) ``directions`` meet the set.

        This is the exact shadow test of DESIGN 3.1: a kernel point k is forbidden
        for the excluded point x iff ``ray_hits(x, x - k)``.
        """
        o = as_vector(origin, "origin", self.dim)
        return self._ray_hits(o, as_points(directions, "directions", self.dim))

    def radial(self, directions: np.ndarray) -> np.ndarray:
        """(m,) distance from the centre to the boundary along unit (m, n) directions."""
        d = as_points(directions, "directions", self.dim)
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        return self._radial(d)

    def gamma(self, points: np.ndarray) -> np.ndarray:
        r"""Huber's distance function :math:`\Gamma(x) = \|x - x_r\| / \rho(u)`.

        Γ = 1 on the boundary, < 1 inside, > 1 outside; x_r is the centre and ρ the
        radial function. Points at the centre give Γ = 0.
        """
        return self._gamma(as_points(points, "points", self.dim))

    def _gamma(self, p: np.ndarray) -> np.ndarray:
        """:meth:`gamma` of validated (m, n) points."""
        rel = p - self.center
        norm = np.linalg.norm(rel, axis=1)
        safe = np.where(norm > 0.0, norm, 1.0)
        rho = self._radial(rel / safe[:, None])
        return np.where(norm > 0.0, norm / rho, 0.0)

    def segment_distance(self, p0: np.ndarray, p1: np.ndarray) -> SegmentDistance:
        """Signed distance from each of m segments [p0, p1] (m, n) to the set.

        The generic version minimises the convex function t -> sd(p0 + t (p1 - p0))
        by golden-section search (40 iterations, precision 1e-8 of the length).
        Sphere, Capsule and Box override it with closed forms; Ellipsoid and Cylinder
        with a root search on its derivative (:func:`_convex_segment_minimum`).
        """
        a = as_points(p0, "p0", self.dim)
        b = as_points(p1, "p1", self.dim)
        return self._segment_distance(a, b)

    def _segment_distance(self, a: np.ndarray, b: np.ndarray) -> SegmentDistance:
        """Generic fallback: golden-section search on sd along the segment.

        It needs only :meth:`_signed_distance` (~43 evaluations). Shapes with a cheap
        signed-distance gradient use :func:`minimise_along_segments` instead, and
        shapes with a closed form override this method.
        """
        seg = b - a
        lo = np.zeros(a.shape[0])
        hi = np.ones(a.shape[0])
        x1 = hi - _GOLDEN * (hi - lo)
        x2 = lo + _GOLDEN * (hi - lo)
        f1 = self._signed_distance(a + x1[:, None] * seg)
        f2 = self._signed_distance(a + x2[:, None] * seg)
        for _ in range(40):
            left = f1 < f2  # the minimum lies in [lo, x2]
            hi = np.where(left, x2, hi)
            lo = np.where(left, lo, x1)
            keep = np.where(left, x1, x2)  # interior point carried over
            f_keep = np.where(left, f1, f2)
            new = np.where(left, hi - _GOLDEN * (hi - lo), lo + _GOLDEN * (hi - lo))
            f_new = self._signed_distance(a + new[:, None] * seg)
            x1 = np.where(left, new, keep)
            f1 = np.where(left, f_new, f_keep)
            x2 = np.where(left, keep, new)
            f2 = np.where(left, f_keep, f_new)
        t = 0.5 * (lo + hi)
        # the end points may be better than the interior minimum found
        cand_t = np.stack([np.zeros_like(t), t, np.ones_like(t)], axis=1)
        cand_d = np.stack(
            [
                self._signed_distance(a),
                self._signed_distance(a + t[:, None] * seg),
                self._signed_distance(b),
            ],
            axis=1,
        )
        best = np.argmin(cand_d, axis=1)
        rows = np.arange(a.shape[0])
        t = cand_t[rows, best]
        witness = a + t[:, None] * seg
        return SegmentDistance(cand_d[rows, best], t, self._normal(witness))


# ----------------------------------------------------------------- helpers
def _convex_segment_minimum(sd_normal: SdNormal, a: np.ndarray, e: np.ndarray) -> SegmentDistance:
    r"""Minimise :math:`f(t) = \operatorname{sd}(a + t e)` over t in [0, 1] for m segments.

    f is convex (sd of a convex set is) and :math:`f'(t) = n(a + t e) \cdot e`, with n
    the outward normal that ``sd_normal`` returns with sd (at a kink of sd, any
    subgradient n keeps everything below valid). Method, per segment:

    1. End points: :math:`f'(0) \ge 0` gives t = 0 and :math:`f'(1) \le 0` gives t = 1
       (this covers degenerate segments, e = 0).
    2. Otherwise keep a bracket [lo, hi] with :math:`f'(lo) < 0 \le f'(hi)`, which holds
       the minimiser, and evaluate at the minimiser of the cubic Hermite interpolant of
       f on it (Nocedal & Wright eq. 3.59; exact for a quadratic f, superlinear for a
       smooth one). A point with :math:`f' \ge 0` replaces hi, else lo, so the best
       point seen is always an end of the bracket. When the bracket has not halved in
       two steps (f has a kink there), the next point is where the tangents at lo and
       hi cross (exact at a kink between two linear pieces), then the midpoint.
    3. Stop on a certificate: by convexity, the tangents at lo and hi lie below f, so
       the value where they cross is a lower bound of min f. The result is the better
       end, once it is within :data:`_SEGMENT_GAP_M` (1e-12 m) of that bound, or when the
       bracket is down to rounding.

    The segments are few (one per link capsule) and each needs ~5 evaluations with
    data-dependent branches, so this runs on Python floats, one segment at a time:
    with n <= 3 that is several times faster than masked numpy arrays for m up to ~20.
    2-D input is padded with a zero third coordinate (``sd_normal`` must accept it).

    Args:
        sd_normal: the shape's combined query at one point, in the frame of ``a``, ``e``.
        a: (m, n) segment starts; e: (m, n) segment vectors p1 - p0.

    Returns:
        The distances, witness parameters and normals (in the frame of ``a``).
    """
    m, n = a.shape
    if n == 2:
        zero = np.zeros((m, 1))
        a, e = np.concatenate([a, zero], axis=1), np.concatenate([e, zero], axis=1)
    out = np.array(
        [
            _minimise_on_segment(sd_normal, *z, *d)
            for z, d in zip(a.tolist(), e.tolist(), strict=True)
        ]
    ).reshape(m, 5)
    return SegmentDistance(out[:, 1], out[:, 0], out[:, 2 : 2 + n])


def _minimise_on_segment(
    sd_normal: SdNormal, x: float, y: float, z: float, ex: float, ey: float, ez: float
) -> tuple[float, float, float, float, float]:
    """(t, f(t), normal) of the segment (x, y, z) + t (ex, ey, ez); see above."""
    f_lo, nx, ny, nz, hint_lo = sd_normal(x, y, z, None)
    g_lo = nx * ex + ny * ey + nz * ez
    n_lo = (nx, ny, nz)
    if g_lo >= 0.0:
        return (0.0, f_lo, *n_lo)
    f_hi, nx, ny, nz, hint = sd_normal(x + ex, y + ey, z + ez, None)
    g_hi = nx * ex + ny * ey + nz * ez
    n_hi = (nx, ny, nz)
    if g_hi <= 0.0:
        return (1.0, f_hi, *n_hi)
    if f_lo < f_hi:
        hint = hint_lo
    lo, hi = 0.0, 1.0
    stalls = 0  # steps since the bracket last halved within two steps
    cross = 0.5
    width_before = math.inf  # bracket width at the start of the previous step
    for _ in range(_SEGMENT_MAX_ITER):
        width = hi - lo
        if stalls == 0:
            d1 = g_lo + g_hi - 3.0 * (f_hi - f_lo) / width
            d2 = math.sqrt(d1 * d1 - g_lo * g_hi)
            t = hi - width * (g_hi + d2 - d1) / (g_hi - g_lo + 2.0 * d2)
        elif stalls == 1:
            t = cross
        else:
            t = lo + 0.5 * width
        t = min(max(t, lo), hi)
        f, nx, ny, nz, hint = sd_normal(x + t * ex, y + t * ey, z + t * ez, hint)
        g = nx * ex + ny * ey + nz * ez
        if g >= 0.0:
            hi, f_hi, g_hi, n_hi = t, f, g, (nx, ny, nz)
        else:
            lo, f_lo, g_lo, n_lo = t, f, g, (nx, ny, nz)
        # lower bound of min f: where the tangents at lo and hi cross (g_lo < 0 <= g_hi)
        cross = (f_hi - f_lo + g_lo * lo - g_hi * hi) / (g_lo - g_hi)
        gap = min(f_lo, f_hi) - f_lo - g_lo * (cross - lo)
        if gap <= _SEGMENT_GAP_M or hi - lo <= 1e-15:
            break
        stalls = min(stalls + 1, 2) if hi - lo > 0.5 * width_before else 0
        width_before = width
    return (hi, f_hi, *n_hi) if f_hi <= f_lo else (lo, f_lo, *n_lo)


def _pose(
    kind: str, center: object, velocity: object, dims: tuple[int, ...] = (2, 3)
) -> tuple[np.ndarray, np.ndarray]:
    """Validate a shape's centre and velocity; bad input raises :class:`InvalidObstacleError`.

    Args:
        kind: class name used in messages, e.g. ``"Box"``.
        center: (n,) centre, m; n must be one of ``dims``.
        velocity: (n,) constant velocity, m/s, or ``None`` (static).

    Returns:
        Read-only copies (centre, velocity): the caller's arrays stay writable.
    """
    try:
        c = np.array(as_vector(center, f"{kind} center", bound=MAX_COORDINATE_M))
        if c.shape[0] not in dims:
            allowed = " or ".join(str(d) for d in dims)
            raise InvalidObstacleError(
                f"{kind} center must have {allowed} coordinates, got {c.shape[0]}"
            )
        v = (
            np.zeros_like(c)
            if velocity is None
            else np.array(
                as_vector(velocity, f"{kind} velocity", c.shape[0], bound=MAX_SPEED_MPS)
            )
        )
    except InvalidObstacleError:
        raise
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc
    c.setflags(write=False)
    v.setflags(write=False)
    return c, v


def _obstacle_frame(
    kind: str,
    center: object,
    rotation: object,
    velocity: object,
    dims: tuple[int, ...] = (2, 3),
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validate the pose of a shape; bad input raises :class:`InvalidObstacleError`.

    Args:
        kind: class name used in messages, e.g. ``"Box"``.
        center: (n,) centre, m; n must be one of ``dims``.
        rotation: n x n proper rotation (body axes as columns) or ``None`` (identity).
        velocity: (n,) constant velocity, m/s, or ``None`` (static).

    Returns:
        Read-only (centre, rotation, velocity) arrays (copies).
    """
    c, v = _pose(kind, center, velocity, dims)
    try:
        rot = as_rotation(rotation, c.shape[0], f"{kind} rotation")
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc
    rot = np.array(rot, dtype=float)
    rot.setflags(write=False)
    return c, rot, v


def _moved(obstacle: Obstacle, center: object, velocity: object) -> Obstacle:
    """``obstacle`` at another centre, with ``velocity`` (its own if ``None``).

    Only the new centre and velocity are validated (they must have the obstacle's
    dimension); the shape's other fields are shared, already validated, so that a
    moving obstacle re-made every tick does not check its rotation again each time.
    """
    kind = type(obstacle).__name__
    vel = obstacle.velocity if velocity is None else velocity  # type: ignore[attr-defined]
    c, v = _pose(kind, center, vel, (obstacle.dim,))
    fields = {name: getattr(obstacle, name) for name in type(obstacle).__slots__}
    fields["center"], fields["velocity"] = c, v
    return _rebuilt(type(obstacle), **fields)  # type: ignore[return-value]


def _rebuilt(cls: type, **fields: object) -> object:
    """An instance of ``cls`` with the given, already validated, read-only fields.

    For ``inflated``: the centre, rotation and velocity of the original are shared,
    so the rotation is not checked again (``as_rotation`` costs ~20 us per call in
    the control loop); the new size fields must be validated by the caller.
    """
    out = object.__new__(cls)
    for name, value in fields.items():
        if isinstance(value, np.ndarray):
            value.setflags(write=False)
        object.__setattr__(out, name, value)
    return out


def _positive_sizes(kind: str, name: str, value: object, size: int) -> np.ndarray:
    """Validate a (size,) array of lengths, m, all finite and > 0; read-only copy."""
    try:
        arr = np.array(as_vector(value, f"{kind} {name}", size, MAX_COORDINATE_M), dtype=float)
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc
    if np.any(arr <= 0.0):
        raise InvalidObstacleError(f"{kind} {name} must all be > 0, got {arr.tolist()}")
    arr.setflags(write=False)
    return arr


def _positive_scalar(kind: str, name: str, value: object, allow_zero: bool = False) -> float:
    """Validate a finite length, m, > 0 (or >= 0 with ``allow_zero``)."""
    try:
        return as_positive(value, f"{kind} {name}", allow_zero, MAX_COORDINATE_M)
    except InvalidInputError as exc:
        raise InvalidObstacleError(str(exc)) from exc


def _margin(kind: str, margin: object) -> float:
    """Validate an inflation margin, m, finite and >= 0."""
    return _positive_scalar(kind, "inflation margin", margin, allow_zero=True)
