r"""Conservative capsules around collision geometry: one or more per shape.

A capsule :math:`C(a, b, r) = \{x : \operatorname{dist}(x, [a, b]) \le r\}` is
convex, so it contains a shape exactly when it contains the shape's convex hull,
and it contains a convex hull exactly when it contains the hull's vertices. Every
fit here therefore works on the hull's vertices, and every capsule it returns
contains all of them (up to :attr:`FitParams.radius_pad_m` of floating-point slack
added to the radius).

One capsule, for an axis direction u (:func:`fit_capsule`):

* the axis passes through the centre of the smallest circle enclosing the
  vertices projected on the plane normal to u (Welzl's algorithm), so the radius
  can be as small as that circle's, :math:`\rho_{max}`;
* for a radius :math:`r \ge \rho_{max}`, a vertex at axial coordinate t and
  distance :math:`\rho` from the axis is inside when the segment reaches
  :math:`t \mp \sqrt{r^2 - \rho^2}`: the segment is
  :math:`[\max_i (t_i - s_i), \min_i (t_i + s_i)]` reversed, i.e. its ends are
  :math:`t_0 = \min_i (t_i + s_i)` and :math:`t_1 = \max_i (t_i - s_i)`, or a
  sphere when :math:`t_1 \le t_0`;
* r minimizes the volume :math:`\pi r^2 L + \tfrac43 \pi r^3` (a 1-D grid search);
* u minimizes that volume too: Nelder-Mead from the best principal axis.

Several capsules (:func:`fit_capsules`): when one capsule would add more than
:attr:`FitParams.max_added_fraction` of the hull's volume, the hull is cut by a
plane normal to the capsule's axis and each side is fitted again (recursively, up
to :attr:`FitParams.max_pieces` capsules). Each side is the hull's vertices on that
side *plus* the points where the hull's edges cross the plane: the hull cut by a
half-space is the convex hull of exactly those points, so the pieces' capsules
together contain the whole hull, not only its vertices. A cut is kept only when it
lowers the total volume by :attr:`FitParams.min_gain_fraction`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize
from scipy.spatial import ConvexHull, QhullError

from swqp.errors import RobotModelError


@dataclass(frozen=True)
class FitParams:
    """How shapes are turned into capsules.

    Attributes:
        max_added_fraction: a capsule whose volume exceeds its hull's by more than
            this fraction of the hull's volume is split along its axis (1.0: a
            capsule more than twice the hull's volume).
        max_pieces: at most this many capsules per shape.
        min_gain_fraction: a split is kept only when the pieces' total volume is
            at least this fraction below the single capsule's.
        radius_pad_m: added to every radius, m: floating-point slack, so that the
            vertices are inside by a margin a test can check.
    """

    max_added_fraction: float = 1.0
    max_pieces: int = 3
    min_gain_fraction: float = 0.15
    radius_pad_m: float = 1e-6

    def key(self) -> str:
        """The parameters as text, part of the disk cache's key."""
        return (
            f"{self.max_added_fraction!r}/{self.max_pieces}/{self.min_gain_fraction!r}/"
            f"{self.radius_pad_m!r}"
        )


@dataclass(frozen=True)
class FittedCapsule:
    """The segment [p0, p1] swept by a ball of ``radius``; coordinates of the input, m."""

    p0: np.ndarray
    p1: np.ndarray
    radius: float

    @property
    def length(self) -> float:
        """Segment length, m."""
        return float(np.linalg.norm(self.p1 - self.p0))

    @property
    def volume(self) -> float:
        """m^3."""
        return capsule_volume(self.length, self.radius)

    def transformed(self, rotation: np.ndarray, translation: np.ndarray) -> FittedCapsule:
        """The capsule in another frame: ``x -> rotation @ x + translation``."""
        return FittedCapsule(rotation @ self.p0 + translation, rotation @ self.p1 + translation,
                             self.radius)  # fmt: skip


@dataclass(frozen=True)
class CapsuleFit:
    """The capsules of one shape and how much volume they add.

    Attributes:
        capsules: one or more capsules whose union contains the shape.
        hull_volume: volume of the shape's convex hull, m^3 (0 for a flat shape).
    """

    capsules: tuple[FittedCapsule, ...]
    hull_volume: float

    @property
    def capsule_volume(self) -> float:
        """Sum of the capsules' volumes, m^3 (an upper bound of their union's)."""
        return float(sum(c.volume for c in self.capsules))


def capsule_volume(length: float, radius: float) -> float:
    """Volume of a capsule, m^3: a cylinder of ``length`` and two half balls."""
    return math.pi * radius**2 * length + 4.0 / 3.0 * math.pi * radius**3


def capsule_excess(capsules: tuple[FittedCapsule, ...], points: np.ndarray) -> np.ndarray:
    """(n,) how far each point is outside the union of ``capsules``, m (<= 0: inside)."""
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    best = np.full(pts.shape[0], np.inf)
    for cap in capsules:
        seg = cap.p1 - cap.p0
        ss = float(seg @ seg)
        t = np.zeros(pts.shape[0]) if ss == 0.0 else np.clip((pts - cap.p0) @ seg / ss, 0.0, 1.0)
        gap = np.linalg.norm(pts - cap.p0 - t[:, None] * seg, axis=1) - cap.radius
        best = np.minimum(best, gap)
    return best


# ------------------------------------------------------------------ one capsule
def _plane_basis(u: np.ndarray) -> np.ndarray:
    """(2, 3) orthonormal basis of the plane normal to the unit vector u."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return np.array([e1, np.cross(u, e1)])


def _circle_two(a: tuple[float, float], b: tuple[float, float]) -> tuple[float, float, float]:
    cx, cy = 0.5 * (a[0] + b[0]), 0.5 * (a[1] + b[1])
    return cx, cy, math.hypot(a[0] - cx, a[1] - cy)


def _circle_three(
    a: tuple[float, float], b: tuple[float, float], c: tuple[float, float]
) -> tuple[float, float, float]:
    """Circumcircle of a triangle; of its longest side when the points are collinear."""
    abx, aby = b[0] - a[0], b[1] - a[1]
    acx, acy = c[0] - a[0], c[1] - a[1]
    det = 2.0 * (abx * acy - aby * acx)
    if abs(det) < 1e-18:
        return max((_circle_two(a, b), _circle_two(a, c), _circle_two(b, c)), key=lambda k: k[2])
    ab2, ac2 = abx * abx + aby * aby, acx * acx + acy * acy
    ox = (acy * ab2 - aby * ac2) / det
    oy = (abx * ac2 - acx * ab2) / det
    return a[0] + ox, a[1] + oy, math.hypot(ox, oy)


def min_enclosing_circle(points: np.ndarray) -> tuple[np.ndarray, float]:
    """Smallest circle containing the 2-D ``points`` (n, 2): (centre (2,), radius).

    Welzl's algorithm in its iterative form, in a fixed shuffled order (deterministic),
    on the points' convex hull when there are many (the same circle, fewer points).
    """
    pts = np.asarray(points, dtype=float)
    if pts.shape[0] > 64:  # below, Welzl's loop costs less than Qhull
        try:
            pts = pts[ConvexHull(pts).vertices]
        except (QhullError, ValueError):
            pass  # collinear: every point
    pts = pts[np.random.default_rng(0).permutation(pts.shape[0])]
    p = [(float(x), float(y)) for x, y in pts]
    tol = 1e-12

    def outside(q: tuple[float, float], c: tuple[float, float, float]) -> bool:
        return math.hypot(q[0] - c[0], q[1] - c[1]) > c[2] + tol

    circle = (p[0][0], p[0][1], 0.0)
    for i in range(1, len(p)):
        if not outside(p[i], circle):
            continue
        circle = (p[i][0], p[i][1], 0.0)
        for j in range(i):
            if not outside(p[j], circle):
                continue
            circle = _circle_two(p[i], p[j])
            for k in range(j):
                if outside(p[k], circle):
                    circle = _circle_three(p[i], p[j], p[k])
    return np.array(circle[:2]), circle[2]


def _ends(t: np.ndarray, rho: np.ndarray, radius: float) -> tuple[float, float]:
    """Axial coordinates (t0, t1) of the shortest segment whose capsule of ``radius``
    contains points at axial ``t`` and axis distance ``rho`` (module docstring)."""
    s = np.sqrt(np.maximum(radius**2 - rho**2, 0.0))
    t0, t1 = float(np.min(t + s)), float(np.max(t - s))
    if t1 <= t0:  # a sphere: any centre in [t1, t0] holds every point
        mid = 0.5 * (t0 + t1)
        return mid, mid
    return t0, t1


def _profile_volumes(t: np.ndarray, rho: np.ndarray, radii: np.ndarray) -> np.ndarray:
    """(m,) volumes of the shortest capsules of each of ``radii`` (m,) that hold points
    at axial ``t`` and axis distance ``rho`` (n,), in one pass."""
    s = np.sqrt(np.maximum(radii[:, None] ** 2 - rho[None, :] ** 2, 0.0))
    length = np.maximum((t[None, :] - s).max(axis=1) - (t[None, :] + s).min(axis=1), 0.0)
    return np.pi * radii**2 * length + 4.0 / 3.0 * np.pi * radii**3


def _best_radius(t: np.ndarray, rho: np.ndarray) -> float:
    """The radius >= max(rho) that minimizes the capsule's volume: a grid search,
    denser near max(rho) (where the segment shortens fastest), refined once."""
    low = float(rho.max())
    # beyond low + span the capsule is a ball that only grows
    span = max(float(t.max() - t.min()), 1e-9)
    radii = low + span * np.linspace(0.0, 1.0, 41) ** 2
    for _ in range(2):
        k = int(np.argmin(_profile_volumes(t, rho, radii)))
        lo, hi = radii[max(k - 1, 0)], radii[min(k + 1, radii.size - 1)]
        radii = np.linspace(lo, hi, 21)
    return float(radii[int(np.argmin(_profile_volumes(t, rho, radii)))])


def capsule_about_axis(points: np.ndarray, axis: np.ndarray) -> FittedCapsule:
    """The smallest-volume capsule with axis direction ``axis`` (3,) that contains
    ``points`` (n, 3) (module docstring; no radius padding)."""
    u = np.asarray(axis, dtype=float)
    u = u / np.linalg.norm(u)
    basis = _plane_basis(u)
    flat = points @ basis.T
    center2, _ = min_enclosing_circle(flat)
    t = points @ u
    rho = np.linalg.norm(flat - center2, axis=1)
    radius = _best_radius(t, rho)
    t0, t1 = _ends(t, rho, radius)
    origin = basis.T @ center2
    return FittedCapsule(origin + t0 * u, origin + t1 * u, radius)


def _principal_axes(points: np.ndarray) -> np.ndarray:
    """(3, 3) rows: the principal axes of the points, largest spread first."""
    centered = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centered, full_matrices=False)
    return vt


def fit_capsule(points: np.ndarray, pad_m: float = 0.0) -> FittedCapsule:
    """The smallest-volume capsule (over axis directions) containing ``points`` (n, 3).

    Starts from the best of the principal and coordinate axes, then runs
    Nelder-Mead on the axis direction. The radius is then raised by whatever the
    points still stick out (rounding) plus ``pad_m``, m.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise RobotModelError("cannot fit a capsule to no points")
    if np.ptp(pts, axis=0).max() == 0.0:  # a single point
        return FittedCapsule(pts[0].copy(), pts[0].copy(), pad_m)
    starts = np.vstack([_principal_axes(pts), np.eye(3)])
    volumes = [capsule_about_axis(pts, u).volume for u in starts]
    start = starts[int(np.argmin(volumes))]
    scale = float(np.linalg.norm(np.ptp(pts, axis=0)))

    def volume(v: np.ndarray) -> float:
        norm = np.linalg.norm(v)
        if norm < 1e-9:
            return math.inf
        return capsule_about_axis(pts, v / norm).volume / scale**3

    result = minimize(
        volume, start, method="Nelder-Mead",
        options={"xatol": 1e-5, "fatol": 1e-9, "maxiter": 300, "initial_simplex": _simplex(start)},
    )  # fmt: skip
    best = result.x if result.fun < min(volumes) / scale**3 else start
    capsule = capsule_about_axis(pts, best / np.linalg.norm(best))
    excess = float(capsule_excess((capsule,), pts).max())
    return FittedCapsule(capsule.p0, capsule.p1, capsule.radius + max(excess, 0.0) + pad_m)


def _simplex(start: np.ndarray) -> np.ndarray:
    """A Nelder-Mead simplex of tilts of about 0.15 rad around ``start``."""
    basis = _plane_basis(start / np.linalg.norm(start))
    u = start / np.linalg.norm(start)
    return np.array([u, u + 0.15 * basis[0], u + 0.15 * basis[1], u - 0.1 * (basis[0] + basis[1])])


def fit_cylinder(radius: float, half_length: float, pad_m: float = 0.0) -> FittedCapsule:
    """The smallest capsule containing a cylinder on the z axis, centred at the origin.

    The capsule shares the cylinder's axis (by symmetry); the rims are the points at
    axial coordinate ``±half_length`` and distance ``radius`` from the axis.
    """
    t = np.array([-half_length, half_length])
    rho = np.array([radius, radius])
    r = _best_radius(t, rho)
    t0, t1 = _ends(t, rho, r)
    return FittedCapsule(np.array([0.0, 0.0, t0]), np.array([0.0, 0.0, t1]), r + pad_m)


# ------------------------------------------------------------- several capsules
@dataclass(frozen=True)
class _Hull:
    points: np.ndarray  # (m, 3) vertices
    edges: np.ndarray  # (e, 2) vertex index pairs
    volume: float


def _hull(points: np.ndarray) -> _Hull:
    """The convex hull's vertices and edges; every point and no edge when it is flat."""
    try:
        hull = ConvexHull(points)
    except (QhullError, ValueError):
        return _Hull(points, np.zeros((0, 2), dtype=int), 0.0)
    index = -np.ones(points.shape[0], dtype=int)
    index[hull.vertices] = np.arange(hull.vertices.size)
    tri = index[hull.simplices]
    edges = np.vstack([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    edges = np.unique(np.sort(edges, axis=1), axis=0)
    return _Hull(points[hull.vertices], edges, float(hull.volume))


def _cut(hull: _Hull, u: np.ndarray, t_cut: float) -> tuple[np.ndarray, np.ndarray]:
    """The points of the hull's two sides of the plane ``x . u = t_cut``, each with
    the points where the hull's edges cross it (module docstring)."""
    t = hull.points @ u
    a, b = hull.edges[:, 0], hull.edges[:, 1]
    crossing = (t[a] - t_cut) * (t[b] - t_cut) < 0.0
    a, b = a[crossing], b[crossing]
    w = ((t_cut - t[a]) / (t[b] - t[a]))[:, None]
    section = hull.points[a] + w * (hull.points[b] - hull.points[a])
    below = np.vstack([hull.points[t <= t_cut], section])
    above = np.vstack([hull.points[t >= t_cut], section])
    return below, above


def _fit_pieces(hull: _Hull, pieces: int, params: FitParams) -> list[FittedCapsule]:
    """Capsules of a hull, split recursively while that pays (module docstring)."""
    single = fit_capsule(hull.points, params.radius_pad_m)
    if pieces < 2 or hull.volume <= 0.0:
        return [single]
    if single.volume <= (1.0 + params.max_added_fraction) * hull.volume:
        return [single]
    u = single.p1 - single.p0
    if np.linalg.norm(u) < 1e-9:
        u = _principal_axes(hull.points)[0]
    u = u / np.linalg.norm(u)
    t = hull.points @ u
    # the cut is chosen by capsules along the parent's axis (cheap), then each side
    # is fitted in full
    best: tuple[float, np.ndarray, np.ndarray] | None = None
    for fraction in np.linspace(0.2, 0.8, 7):
        below, above = _cut(hull, u, float(t.min() + fraction * (t.max() - t.min())))
        score = capsule_about_axis(below, u).volume + capsule_about_axis(above, u).volume
        if best is None or score < best[0]:
            best = (score, below, above)
    assert best is not None
    sides = sorted((_hull(best[1]), _hull(best[2])), key=lambda side: side.volume)
    # the smaller side gets one capsule, the larger one the rest
    caps = _fit_pieces(sides[0], 1, params) + _fit_pieces(sides[1], pieces - 1, params)
    if sum(c.volume for c in caps) <= (1.0 - params.min_gain_fraction) * single.volume:
        return caps
    return [single]


def fit_capsules(points: np.ndarray, params: FitParams | None = None) -> CapsuleFit:
    """Capsules whose union contains the convex hull of ``points`` (n, 3), m.

    One capsule, or up to ``params.max_pieces`` when one would add more than
    ``params.max_added_fraction`` of the hull's volume (module docstring).
    """
    params = params or FitParams()
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    if pts.shape[0] == 0 or not np.isfinite(pts).all():
        raise RobotModelError("a collision shape has no vertices, or non-finite ones")
    hull = _hull(pts)
    capsules = _fit_pieces(hull, params.max_pieces, params)
    return CapsuleFit(tuple(capsules), hull.volume)
