r"""The workspace boundary: an enclosing ellipsoid (a ball by default) that the
modulation treats as an inverted obstacle (Huber 2022, Sec. III), so that the field
does not push the end effector where the arm cannot go (:class:`WorkspaceBoundary`)."""

from __future__ import annotations

import math

import numpy as np

from swqp._validation import as_points, as_positive, as_rotation, as_vector
from swqp.errors import InvalidInputError


class WorkspaceBoundary:
    r"""An enclosing ellipsoid (a ball by default): the region the end effector may use.

    It is modulated as an *inverted obstacle* (Huber 2022): the obstacle is the
    outside. With :math:`d = x - c` and :math:`A = R\,\mathrm{diag}(a)^{-2} R^\top`,

    .. math::

        \Gamma_b(x) = \frac{\rho(u)}{\|d\|} = \frac{1}{\sqrt{d^\top A d}},

    which is > 1 inside, 1 on the surface, < 1 outside (and +inf at the centre).
    The normal is the *inward* unit normal :math:`-A d / \|A d\|`, which points into
    the free space as an obstacle's outward normal does, and the reference direction
    is :math:`-d/\|d\|`, so that :math:`n^\top r > 0` as for ordinary obstacles.

    Args:
        center: (n,) reference point, m (e.g. the Panda shoulder).
        radius: radius of the ball, m; ignored when ``axes`` is given.
        axes: (n,) semi-axes of an ellipsoid, m, in the frame ``rotation``.
        rotation: n x n rotation of the ellipsoid axes; ``None`` = identity.
        cutoff_gamma: :math:`\Gamma_c` of the boundary, > 1. Γ_b grows only to
            radius/distance, so a cut-off much smaller than an obstacle's keeps the
            boundary out of the way: the default 1.5 makes it act in the outer third.
    """

    __slots__ = ("center", "axes", "rotation", "velocity", "cutoff_gamma", "_A")

    def __init__(
        self,
        center: object,
        radius: object = None,
        axes: object = None,
        rotation: object = None,
        cutoff_gamma: float = 1.5,
    ) -> None:
        c = as_vector(center, "WorkspaceBoundary center")
        n = c.shape[0]
        if axes is None:
            if radius is None:
                raise InvalidInputError("WorkspaceBoundary needs a radius or axes")
            a = np.full(n, as_positive(radius, "WorkspaceBoundary radius"))
        else:
            a = as_vector(axes, "WorkspaceBoundary axes", n)
            if np.any(a <= 0.0):
                raise InvalidInputError(f"WorkspaceBoundary axes must be > 0, got {a}")
        rot = as_rotation(rotation, n, "WorkspaceBoundary rotation")
        if not (np.isfinite(cutoff_gamma) and cutoff_gamma > 1.0):
            raise InvalidInputError(
                f"WorkspaceBoundary cutoff_gamma must be finite and > 1, got {cutoff_gamma!r}"
            )
        mat = rot @ np.diag(1.0 / a**2) @ rot.T
        for arr in (c, a, rot, mat):
            arr.setflags(write=False)
        v = np.zeros(n)
        v.setflags(write=False)
        object.__setattr__(self, "center", c)
        object.__setattr__(self, "axes", a)
        object.__setattr__(self, "rotation", rot)
        object.__setattr__(self, "velocity", v)
        object.__setattr__(self, "cutoff_gamma", float(cutoff_gamma))
        object.__setattr__(self, "_A", mat)

    def __setattr__(self, name: str, value: object) -> None:
        raise AttributeError("WorkspaceBoundary is immutable")

    def __repr__(self) -> str:
        return f"WorkspaceBoundary(center={self.center.tolist()}, axes={self.axes.tolist()})"

    @property
    def dim(self) -> int:
        """Dimension n of the space."""
        return int(self.center.shape[0])

    @property
    def reference_point(self) -> np.ndarray:
        """(n,) the centre, m."""
        return self.center

    def gamma_normal_at(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """Γ_b and the inward unit normal at one validated point (the hot path)."""
        d = x - self.center
        ad = self._A @ d
        q = float(d @ ad)
        if q <= 0.0:
            out = np.zeros_like(x)
            out[0] = -1.0
            return float("inf"), out
        # math.sqrt: a float, not a numpy scalar, for the scalar maths downstream
        return 1.0 / math.sqrt(q), ad / (-math.sqrt(float(ad @ ad)))

    def _scaled_norm2(self, points: np.ndarray) -> np.ndarray:
        d = points - self.center
        return np.einsum("ij,jk,ik->i", d, self._A, d)

    def gamma(self, points: np.ndarray) -> np.ndarray:
        r"""(m,) inverted distance function :math:`\Gamma_b = 1/\sqrt{d^\top A d}`."""
        q = self._scaled_norm2(as_points(points, "points", self.dim))
        with np.errstate(divide="ignore"):
            return np.where(q > 0.0, 1.0 / np.sqrt(np.maximum(q, 1e-300)), np.inf)

    def normal(self, points: np.ndarray) -> np.ndarray:
        """(m, n) inward unit normal of the level set of Γ_b through each point."""
        p = as_points(points, "points", self.dim)
        g = -(p - self.center) @ self._A
        norm = np.linalg.norm(g, axis=1)
        out = np.zeros_like(p)
        nz = norm > 0.0
        out[nz] = g[nz] / norm[nz, None]
        out[~nz, 0] = -1.0
        return out

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(m,) signed distance to the surface, m: positive inside (free), negative outside.

        Exact for a ball; for an ellipsoid a conservative bound (never larger than the
        true signed distance): ``(1 - s) a_min`` inside, ``(1 - s) a_max`` outside,
        with ``s = sqrt(d^T A d)``.
        """
        s = np.sqrt(self._scaled_norm2(as_points(points, "points", self.dim)))
        return np.where(s <= 1.0, (1.0 - s) * self.axes.min(), (1.0 - s) * self.axes.max())

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points in the closed free region."""
        return self._scaled_norm2(as_points(points, "points", self.dim)) <= 1.0
