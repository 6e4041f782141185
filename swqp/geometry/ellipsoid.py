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

from swqp.geometry.base import Obstacle, _margin, _obstacle_frame, _positive_sizes
from swqp.geometry.sphere import _unit_or_x

_MAX_ITER = 60  # Newton from a lower bound converges in < 12 steps in practice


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
        return Ellipsoid(
            self.center, _conservative_axes(self.axes, m), self.rotation, self.velocity
        )

    def moved_to(self, center: np.ndarray, velocity: np.ndarray | None = None) -> Ellipsoid:
        vel = self.velocity if velocity is None else velocity
        return Ellipsoid(center, self.axes, self.rotation, vel)

    # ---------------------------------------------------------------- geometry
    def _local(self, points: np.ndarray) -> np.ndarray:
        return (points - self.center) @ self.rotation

    def _closest(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Signed distance (m,) and outward normal (m, n), body frame, of local points z."""
        a = self.axes
        a2 = a * a
        a2min = float(a2.min())
        delta = a2 - a2min  # >= 0, exactly 0 on the shortest axes
        shortest = delta == 0.0
        w = (a * z) ** 2
        level = np.sum((z / a) ** 2, axis=1)
        inside = level <= 1.0
        # Degenerate: no root of g in u > 0 (medial disc of the shortest axes).
        with np.errstate(divide="ignore", invalid="ignore"):
            s0 = np.sum(np.where(shortest, 0.0, w / np.where(shortest, 1.0, delta) ** 2), axis=1)
        degenerate = inside & np.all(w[:, shortest] == 0.0, axis=1) & (s0 <= 1.0)
        solve = ~degenerate

        # Bracket [lo, hi] with g(lo) <= 0 <= g(hi). Upper: S(u) <= sum(w) / u^2, so
        # g(sqrt(sum w)) >= 0 (and g(a2min) >= 0 inside). Lower: S(u) >= w_i / (u + d_i)^2
        # and S(u) >= sum(w) / (u + d_max)^2, so g <= 0 below each of their roots.
        wsum = w.sum(axis=1)
        hi = np.where(inside, a2min, np.sqrt(wsum))
        lo = np.maximum(np.max(np.sqrt(w) - delta, axis=1), np.sqrt(wsum) - delta.max())
        lo = np.clip(lo, 0.0, hi)
        # Newton from the left on the concave increasing g never overshoots the root.
        u = lo.copy()
        ws = w[solve]
        us, his = u[solve], hi[solve]
        active = np.ones(us.shape[0], dtype=bool)
        for _ in range(_MAX_ITER):
            if not np.any(active):
                break
            ua = us[active]
            den = ua[:, None] + delta
            den = np.where(den > 0.0, den, 1.0)  # den = 0 only where w = 0
            r = ws[active] / den**2
            s = r.sum(axis=1)
            g = s**-0.5 - 1.0
            dg = s**-1.5 * np.sum(r / den, axis=1)  # g'(u) = -S'/(2 S^{3/2}) > 0
            new = np.minimum(ua - np.minimum(g, 0.0) / dg, his[active])
            done = (g >= 0.0) | (new - ua <= 1e-15 * np.maximum(ua, a2min))
            idx = np.flatnonzero(active)
            us[idx] = new
            active[idx[done]] = False
        u[solve] = us

        t = u - a2min
        den = u[:, None] + delta
        y = np.zeros_like(z)
        y[solve] = z[solve] / den[solve]
        sd = t * np.linalg.norm(y, axis=1)
        normal = _unit_or_x(y)[0]

        if np.any(degenerate):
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
