"""Ellipsoid (an ellipse in 2-D), with exact Euclidean signed distance.

The distance solves the classical closest-point equation (Eberly, "Distance from a
point to an ellipse, an ellipsoid, or a hyperellipsoid", 2013) in the compiled
:func:`swqp.geometry._distance.point_distance`.
"""

from __future__ import annotations

import math

import numpy as np

from swqp.geometry._kinds import ELLIPSOID
from swqp.geometry.base import Obstacle, _margin, _name, _obstacle_frame, _positive_sizes, _rebuilt
from swqp.geometry.table import Row, embed_point, embed_rotation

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


class Ellipsoid(Obstacle):
    r"""Ellipsoid :math:`\{c + R\,\mathrm{diag}(a) w : \|w\| \le 1\}` in 2-D or 3-D.

    Args:
        center: (n,) centre, m, n in {2, 3}.
        axes: (n,) semi-axes a along the body axes, m, each > 0.
        rotation: n x n rotation whose columns are the body axes; ``None``: aligned.
        velocity: (n,) constant velocity, m/s; ``None`` for a static ellipsoid.
        name: optional name.
    """

    __slots__ = ("center", "axes", "rotation", "velocity", "name")

    axes: np.ndarray
    rotation: np.ndarray

    def __init__(
        self,
        center: object,
        axes: object,
        rotation: object = None,
        velocity: object = None,
        name: str | None = None,
    ) -> None:
        c, rot, v = _obstacle_frame("Ellipsoid", center, rotation, velocity)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "axes", _positive_sizes("Ellipsoid", "axes", axes, c.shape[0]))
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "name", _name("Ellipsoid", name))

    def __repr__(self) -> str:
        rot = (
            ""
            if np.array_equal(self.rotation, np.eye(self.dim))
            else f", rotation={self.rotation.tolist()}"
        )
        vel = "" if not self.is_moving else f", velocity={self.velocity.tolist()}"
        return f"Ellipsoid(center={self.center.tolist()}, axes={self.axes.tolist()}{rot}{vel})"

    @property
    def bounding_radius(self) -> float:
        """The largest semi-axis, m."""
        return float(self.axes.max())

    def inflated(self, margin: float) -> Ellipsoid:
        """An ellipsoid containing this one grown by the ball of radius ``margin``
        (:func:`_conservative_axes`; semi-axes a + margin would not contain it)."""
        m = _margin("Ellipsoid", margin)
        return _rebuilt(  # type: ignore[return-value]
            Ellipsoid, center=self.center, axes=_memo_conservative_axes(self.axes, m),
            rotation=self.rotation, velocity=self.velocity, name=self.name,
        )  # fmt: skip

    def _make_row(self) -> Row:
        size = np.empty(3)
        size[: self.dim] = self.axes
        if self.dim == 2:  # a z semi-axis this long is never nearest from the plane z = 0
            size[2] = 2.0 * float(self.axes.max())
        return Row(ELLIPSOID, embed_point(self.center), embed_rotation(self.rotation), size)
