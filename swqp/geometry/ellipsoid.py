r"""Ellipsoid (an ellipse in 2-D) with exact Euclidean signed distance.

The distance uses the classical closest-point equations (Eberly, "Distance from a
point to an ellipse, an ellipsoid, or a hyperellipsoid", 2013). In the body frame,
with semi-axes :math:`a_i` and point :math:`p`, the closest boundary point is
:math:`x_i = a_i^2 p_i / (t + a_i^2)` where :math:`t > -\min_i a_i^2` is the root of

.. math:: F(t) = \sum_i \left(\frac{a_i p_i}{t + a_i^2}\right)^2 - 1 = 0 .

F decreases strictly on that interval, so the root is unique (t > 0 outside, t < 0
inside). We solve the equivalent :math:`g(u) = S(u)^{-1/2} - 1 = 0` in the shifted
variable :math:`u = t + \min_i a_i^2 > 0`, where :math:`S(u) = F + 1`. g is concave
and increasing (:math:`S^{-1/2}` is a weighted power mean of order -2 of the
:math:`u + \delta_i`, :math:`\delta_i = a_i^2 - \min a^2`) and exactly linear for a
sphere, so a bracketed Newton iteration converges in a few steps. Then

.. math:: \operatorname{sd}(p) = t \,\Big\|\Big(\frac{p_i}{t + a_i^2}\Big)_i\Big\|,
   \qquad n(p) \propto \Big(\frac{p_i}{t + a_i^2}\Big)_i ,

the second being the outward normal of the ellipsoid at x, which is also the gradient
of the signed distance at p, inside and outside. The one degenerate case (p inside with
zero coordinates along the shortest axes and S(0) <= 1, i.e. on the medial disc) has
the closest point at t = -min a^2 and is solved in closed form.
"""

from __future__ import annotations

import math

import numpy as np

from swqp._kernels import ellipsoid_closest
from swqp.geometry.base import (
    Obstacle,
    SdNormal,
    SegmentDistance,
    _convex_segment_minimum,
    _margin,
    _moved,
    _obstacle_frame,
    _positive_sizes,
    _rebuilt,
)
from swqp.geometry.sphere import _unit_or_x

_MAX_ITER = 60  # Newton from a lower bound converges in < 12 steps in practice


#: memo of _conservative_axes: the same obstacles are inflated every control tick
_AXES_MEMO: dict[tuple[float, ...], np.ndarray] = {}
_AXES_MEMO_SIZE = 4096


def _memo_conservative_axes(axes: np.ndarray, margin: float) -> np.ndarray:
    """:func:`_conservative_axes`, memoised on (axes, margin); a read-only array."""
    key = (*axes.tolist(), margin)
    hit = _AXES_MEMO.get(key)
    if hit is None:
        if len(_AXES_MEMO) >= _AXES_MEMO_SIZE:
            _AXES_MEMO.clear()
        hit = _conservative_axes(axes, margin)
        hit.setflags(write=False)
        _AXES_MEMO[key] = hit
    return hit


def _conservative_axes(axes: np.ndarray, margin: float) -> np.ndarray:
    r"""Semi-axes of a coaxial ellipsoid that contains E ⊕ B(margin).

    :math:`a_i + m` is **not** conservative: the support function of E ⊕ B(m) in the
    body direction v is :math:`\|a \circ v\| + m\|v\|`, while the ellipsoid with
    semi-axes a + m has :math:`\|(a + m) \circ v\|`, and by Cauchy-Schwarz
    :math:`\sum a_i v_i^2 \le \|a \circ v\| \|v\|`, so the latter is the smaller one
    off the principal axes. Instead, for any :math:`\varepsilon > 0`,

    .. math:: (\|a \circ v\| + m\|v\|)^2 \le (1 + \varepsilon)\|a \circ v\|^2
              + (1 + 1/\varepsilon)\, m^2 \|v\|^2

    (Young's inequality), so semi-axes
    :math:`a'_i = \sqrt{(1 + \varepsilon) a_i^2 + (1 + 1/\varepsilon) m^2}` give a
    superset (the classical external ellipsoidal bound of a Minkowski sum). It is tight
    along axis i iff :math:`\varepsilon = m / a_i` and exact for a sphere. We pick the
    ε of least volume, minimising :math:`\sum_i \log a_i'^2` by golden-section search
    on :math:`\log\varepsilon \in [\log(m/a_{max}), \log(m/a_{min})]` (outside that
    interval every semi-axis shrinks toward it).
    """
    if margin == 0.0:
        return axes.copy()
    if margin < 1e-9 * float(axes.min()):
        # m^2 would underflow below: scale by (1 + m/a_min) instead, also a superset,
        # since ||(1 + m/a_min) a o v|| >= ||a o v|| + m ||a o v|| / a_min >= ||a o v|| + m
        return axes * (1.0 + margin / float(axes.min()))
    a2 = axes**2
    m2 = margin * margin
    a2_list = [float(x) for x in a2]  # n <= 3: plain floats are faster than numpy here

    def log_volume(log_eps: float) -> float:
        eps = math.exp(log_eps)
        return sum(math.log((1.0 + eps) * x + (1.0 + 1.0 / eps) * m2) for x in a2_list)

    lo = math.log(margin / float(axes.max()))
    hi = math.log(margin / float(axes.min()))
    golden = (math.sqrt(5.0) - 1.0) / 2.0
    x1, x2 = hi - golden * (hi - lo), lo + golden * (hi - lo)
    f1, f2 = log_volume(x1), log_volume(x2)
    for _ in range(60):
        if f1 < f2:
            hi, x2, f2 = x2, x1, f1
            x1 = hi - golden * (hi - lo)
            f1 = log_volume(x1)
        else:
            lo, x1, f1 = x1, x2, f2
            x2 = lo + golden * (hi - lo)
            f2 = log_volume(x2)
    eps = math.exp(0.5 * (lo + hi))
    return np.sqrt((1.0 + eps) * a2 + (1.0 + 1.0 / eps) * m2)


def _point_solver(axes: np.ndarray) -> SdNormal:
    """The closest-point solve of :meth:`Ellipsoid._closest` for one body-frame point.

    The same bracketed Newton iteration and degenerate closed form, on Python floats
    (the segment search calls it a few times per segment, where numpy's per-call cost
    would dominate). The hint is the Newton variable u of the previous, nearby point;
    any start in the bracket is safe, since after one Newton step the iterates are
    lower bounds. An ellipse gets a third semi-axis equal to its longest one, which
    changes nothing at z = 0 (its weight w_3 is 0 and it is not a shortest axis unless
    the ellipse is a circle, whose degenerate point is its centre either way).
    """
    ax0, ax1, ax2 = (*axes.tolist(), float(axes.max()))[:3]
    s0, s1, s2 = ax0 * ax0, ax1 * ax1, ax2 * ax2  # squared semi-axes
    a2min = min(s0, s1, s2)
    e0, e1, e2 = s0 - a2min, s1 - a2min, s2 - a2min  # delta_i >= 0
    dmax = max(e0, e1, e2)
    floor = 1e-100 * a2min

    def solve(x: float, y: float, z: float, u0: float | None) -> tuple[float, ...]:
        w0, w1, w2 = (ax0 * x) ** 2, (ax1 * y) ** 2, (ax2 * z) ** 2
        root_wsum = math.sqrt(w0 + w1 + w2)
        if x * x / s0 + y * y / s1 + z * z / s2 <= 1.0:  # inside
            hi = a2min
        else:
            hi = max(root_wsum, floor)
        lo = max(
            math.sqrt(w0) - e0, math.sqrt(w1) - e1, math.sqrt(w2) - e2, root_wsum - dmax, floor
        )
        lo = min(lo, hi)
        u = hi if u0 is None else min(max(u0, lo), hi)
        for _ in range(_MAX_ITER):
            d0, d1, d2 = u + e0, u + e1, u + e2
            r0, r1, r2 = w0 / (d0 * d0), w1 / (d1 * d1), w2 / (d2 * d2)
            s = r0 + r1 + r2
            if s == 0.0:  # the centre
                new = lo
            else:
                new = max(u + s * (math.sqrt(s) - 1.0) / (r0 / d0 + r1 / d1 + r2 / d2), lo)
            step, u = new - u, new
            if abs(step) <= 1e-14 * u:  # relative: y = z / (u + delta)
                break
        if u > floor:
            y0, y1, y2 = x / (u + e0), y / (u + e1), z / (u + e2)
            norm = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
            return (u - a2min) * norm, y0 / norm, y1 / norm, y2 / norm, u
        # degenerate (medial disc): the closed form of Ellipsoid._closest
        c = [
            0.0 if d == 0.0 else sq * p / d for p, sq, d in ((x, s0, e0), (y, s1, e1), (z, s2, e2))
        ]
        j = (e0, e1, e2).index(0.0)  # the first shortest axis
        rest = 1.0 - c[0] ** 2 / s0 - c[1] ** 2 / s1 - c[2] ** 2 / s2
        c[j] = (ax0, ax1, ax2)[j] * math.sqrt(max(rest, 0.0))
        depth = math.sqrt((x - c[0]) ** 2 + (y - c[1]) ** 2 + (z - c[2]) ** 2)
        y0, y1, y2 = c[0] / s0, c[1] / s1, c[2] / s2
        norm = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
        return -depth, y0 / norm, y1 / norm, y2 / norm, u

    return solve


class Ellipsoid(Obstacle):
    r"""Ellipsoid :math:`\{c + R z : \sum_i (z_i / a_i)^2 \le 1\}` in 2-D (ellipse) or 3-D.

    Args:
        center: (n,) centre, m, n in {2, 3}.
        axes: (n,) semi-axes a along the body axes, m, each > 0.
        rotation: n x n rotation whose columns are the body axes in the world frame;
            ``None`` for axis-aligned.
        velocity: (n,) constant velocity, m/s; ``None`` for a static ellipsoid.

    The signed distance is exact (to ~1e-12 relative) inside and outside; see the
    module docstring for the formula.
    """

    __slots__ = ("axes", "center", "rotation", "velocity")

    axes: np.ndarray
    rotation: np.ndarray

    def __init__(
        self,
        center: object,
        axes: object,
        rotation: object = None,
        velocity: object = None,
    ) -> None:
        c, rot, v = _obstacle_frame("Ellipsoid", center, rotation, velocity)
        a = _positive_sizes("Ellipsoid", "axes", axes, c.shape[0])
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "axes", a)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("Ellipsoid is immutable; use moved_to() or inflated()")

    def __repr__(self) -> str:
        rot = (
            ""
            if np.array_equal(self.rotation, np.eye(self.dim))
            else f", rotation={self.rotation.tolist()}"
        )
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        return f"Ellipsoid(center={self.center.tolist()}, axes={self.axes.tolist()}{rot}{vel})"

    # ------------------------------------------------------------------ basics
    @property
    def bounding_radius(self) -> float:
        """The largest semi-axis, m."""
        return float(self.axes.max())

    def inflated(self, margin: float) -> Ellipsoid:
        """A coaxial ellipsoid containing the Minkowski sum with a ball of radius ``margin``.

        Semi-axes :math:`\\sqrt{(1 + \\varepsilon) a_i^2 + (1 + 1/\\varepsilon) m^2}` with
        the least-volume ε (exact for a sphere); the naive a + m is *not* a superset
        off the principal axes. See :func:`_conservative_axes`.
        """
        m = _margin("Ellipsoid", margin)
        return _rebuilt(  # type: ignore[return-value]
            Ellipsoid,
            center=self.center,
            axes=_memo_conservative_axes(self.axes, m),
            rotation=self.rotation,
            velocity=self.velocity,
        )

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Ellipsoid:
        return _moved(self, center, velocity)  # type: ignore[return-value]

    # ---------------------------------------------------------------- geometry
    def _local(self, points: np.ndarray) -> np.ndarray:
        return (points - self.center) @ self.rotation

    def _closest(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (m,) and outward normal (m, n), body frame, of local points z.

        Compiled (:func:`swqp._kernels.ellipsoid_closest`); :meth:`_closest_numpy`
        is the same computation in numpy.
        """
        return ellipsoid_closest(np.ascontiguousarray(z, dtype=float), self.axes, _MAX_ITER)

    def _closest_numpy(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`_closest` with numpy, all points at once."""
        a = self.axes
        a2 = a * a
        a2min = float(a2.min())
        delta = a2 - a2min  # >= 0, exactly 0 on the shortest axes
        w = (a * z) ** 2
        root_wsum = np.sqrt(w.sum(axis=1))
        inside = (z * z) @ (1.0 / a2) <= 1.0
        # Bracket [lo, hi] with g(lo) <= 0 <= g(hi). Upper: S(u) <= sum(w) / u^2, so
        # g(sqrt(sum w)) >= 0 (and g(a2min) >= 0 inside). Lower: S(u) >= w_i / (u + d_i)^2
        # and S(u) >= sum(w) / (u + d_max)^2, so g <= 0 below each of their roots. The
        # floor keeps u + d > 0 with (u + d)^2 normal, so w = 0 gives r = 0 below.
        floor = 1e-100 * a2min
        hi = np.where(inside, a2min, np.maximum(root_wsum, floor))
        lo = np.maximum(np.max(np.sqrt(w) - delta, axis=1), root_wsum - delta.max())
        lo = np.clip(lo, floor, hi)
        # Newton on the concave increasing g: from the right of the root a step lands on
        # its left (the tangent lies above g), and from the left it never overshoots,
        # so after clipping to lo every iterate from the first on is a lower bound. The
        # start hi is the root for a sphere.
        u = hi
        with np.errstate(invalid="ignore", divide="ignore"):
            for _ in range(_MAX_ITER):
                den = u[:, None] + delta
                r = w / (den * den)
                s = r.sum(axis=1)
                # u - g / g' with g = S^(-1/2) - 1 and g' = S^(-3/2) sum(r / den);
                # NaN only at the centre (w = 0), which fmax sends to the floor
                new = np.fmax(u + s * (np.sqrt(s) - 1.0) / (r / den).sum(axis=1), lo)
                step, u = new - u, new
                if np.all(np.abs(step) <= 1e-14 * u):  # relative: y = z / (u + delta)
                    break
        # Degenerate: no root of g in u > 0 (medial disc of the shortest axes), only
        # possible inside; then g >= 0 down to the floor and u stays there.
        degenerate = u <= floor
        y = z / (u[:, None] + delta)
        norm = np.sqrt((y * y).sum(axis=1))
        sd = (u - a2min) * norm
        with np.errstate(invalid="ignore", divide="ignore"):
            normal = y / norm[:, None]

        if np.any(degenerate):
            shortest = delta == 0.0
            zd = z[degenerate]
            x = np.zeros_like(zd)
            long = ~shortest
            x[:, long] = a2[long] * zd[:, long] / delta[long]
            rest = 1.0 - np.sum((x[:, long] / a[long]) ** 2, axis=1)
            j = int(np.flatnonzero(shortest)[0])
            x[:, j] = a[j] * np.sqrt(np.maximum(rest, 0.0))
            sd[degenerate] = -np.linalg.norm(zd - x, axis=1)
            normal[degenerate] = _unit_or_x(x / a2)[0]
        return sd, normal

    def _signed_distance(self, points: np.ndarray) -> np.ndarray:
        return self._closest(self._local(points))[0]

    def _normal(self, points: np.ndarray) -> np.ndarray:
        return self._closest(self._local(points))[1] @ self.rotation.T

    def _segment_distance(self, a: np.ndarray, b: np.ndarray) -> SegmentDistance:
        """Root search on the derivative along each segment (:func:`_convex_segment_minimum`).

        In the body frame, each step is one closest-point solve (:func:`_point_solver`),
        warm-started from the previous step (1-3 Newton steps once the search has
        settled); typically 4-8 steps, distance within 1e-12 m of the exact minimum.
        """
        rot = self.rotation
        za = (a - self.center) @ rot
        res = _convex_segment_minimum(_point_solver(self.axes), za, (b - a) @ rot)
        return SegmentDistance(res.distance, res.t, res.normal @ rot.T)

    def _support(self, directions: np.ndarray) -> np.ndarray:
        # h(u) = u.c + ||diag(a) R^T u||
        return directions @ self.center + np.linalg.norm(
            (directions @ self.rotation) * self.axes, axis=1
        )

    def _support_point(self, directions: np.ndarray) -> np.ndarray:
        # z = diag(a) s with s the unit vector along diag(a) R^T u
        s = _unit_or_x((directions @ self.rotation) * self.axes)[0]
        return self.center + (s * self.axes) @ self.rotation.T

    def _ray_hits(self, origin: np.ndarray, directions: np.ndarray) -> np.ndarray:
        # The map z -> z / a sends the ellipsoid to the unit ball and rays to rays.
        o = ((origin - self.center) @ self.rotation) / self.axes
        oo = float(o @ o)
        if oo <= 1.0:
            return np.ones(directions.shape[0], dtype=bool)
        d, norm = _unit_or_x((directions @ self.rotation) / self.axes)
        tca = -(d @ o)
        perp2 = oo - tca**2
        return (tca >= 0.0) & (perp2 <= 1.0) & (norm > 1e-300)

    def _radial(self, directions: np.ndarray) -> np.ndarray:
        # rho(u) = 1 / ||R^T u / a||
        return 1.0 / np.linalg.norm((directions @ self.rotation) / self.axes, axis=1)
