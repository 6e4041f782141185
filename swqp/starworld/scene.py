"""Per-build tables of the obstacles: support values, bounding balls, fast sphere paths.

One :class:`ObstacleTable` is made per :meth:`StarWorld.build`. It evaluates the
support function of every obstacle on the shared direction set once, and gives
vectorised signed distances and normals. Spheres (the paper's shape) are handled in
closed form over all of them at once; any other :class:`~swqp.Obstacle` is queried
through its public interface only.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swqp.geometry.base import Obstacle
from swqp.geometry.sphere import Sphere
from swqp.starworld.directions import DirectionSet


class ObstacleTable:
    """The inflated obstacles of one build, with cached support values.

    Args:
        obstacles: the (already inflated) obstacles, all of dimension n.
        dirs: the shared direction set.

    Attributes:
        centers: (N, n) centres, m.
        radii: (N,) bounding radii about the centres, m.
        is_sphere: (N,) True for :class:`~swqp.Sphere` (closed forms apply).
        support: (N, D) support values h_i(a_j) on the direction set, m.
        shrink: (N,) reduction of each obstacle's inflation, m (gap-aware merging);
            the represented member is ``{a.y <= h(a) - shrink}``.
    """

    def __init__(self, obstacles: Sequence[Obstacle], dirs: DirectionSet) -> None:
        self.obstacles = list(obstacles)
        self.dirs = dirs
        count = len(self.obstacles)
        dim = dirs.directions.shape[1]
        self.dim = dim
        self.centers = np.array([o.center for o in self.obstacles], dtype=float).reshape(count, dim)
        self.radii = np.array([float(o.bounding_radius) for o in self.obstacles])
        self.is_sphere = np.array([type(o) is Sphere for o in self.obstacles], dtype=bool)
        self.sphere_radius = np.array(
            [o.radius if type(o) is Sphere else 0.0 for o in self.obstacles]  # type: ignore[attr-defined]
        )
        a = dirs.directions
        support = np.empty((count, a.shape[0]))
        if count:
            sph = np.flatnonzero(self.is_sphere)
            support[sph] = self.centers[sph] @ a.T + self.sphere_radius[sph, None]
            for i in np.flatnonzero(~self.is_sphere):
                support[i] = self.obstacles[i].support(a)
        self.support = support
        self.shrink = np.zeros(count)
        self.velocities = np.array([o.velocity for o in self.obstacles], dtype=float).reshape(
            count, dim
        )
        self.excluded = np.zeros((0, dim))
        self.inside = np.zeros((count, 0), dtype=bool)
        self.outside = np.zeros((count, 0), dtype=bool)
        self._polar_start: dict[int, tuple[np.ndarray, np.ndarray]] = {}
        self._sphere_polar: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    def bind_excluded(self, excluded: np.ndarray, tol: float = 1e-9) -> None:
        """Classify the (q, n) excluded points of this build against every obstacle once.

        Sets ``inside`` (N, q): signed distance <= 0, and ``outside`` (N, q): signed
        distance > ``tol`` (the pairs the admissible kernel must respect). Points
        farther than ``tol`` from an obstacle's bounding ball are outside without a
        distance evaluation (|x - c| - R is a lower bound of the distance).
        """
        self.excluded = excluded
        self._polar_start = {}
        self._sphere_polar = None
        count, q = len(self.obstacles), excluded.shape[0]
        inside = np.zeros((count, q), dtype=bool)
        outside = np.ones((count, q), dtype=bool)
        if count and q:
            gap = (
                np.sqrt(np.sum((excluded[None, :, :] - self.centers[:, None, :]) ** 2, axis=2))
                - self.radii[:, None]
            )
            near = gap <= tol
            for i in np.flatnonzero(np.any(near, axis=1)):
                cols = np.flatnonzero(near[i])
                if self.is_sphere[i]:
                    sd = gap[i, cols]  # exact for a ball
                else:
                    sd = self.obstacles[i]._signed_distance(excluded[cols])
                inside[i, cols] = sd <= 0.0
                outside[i, cols] = sd > tol
        self.inside = inside
        self.outside = outside

    def polar_start(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(q, n) start u0 = -normal at the bound excluded points and (q,) g(u0) < 0 flags.

        The first point of the great-circle walk of :mod:`swqp.starworld.kernel`, cached
        per obstacle for the excluded points of this build.
        """
        hit = self._polar_start.get(index)
        if hit is None:
            x = self.excluded
            u0 = np.zeros_like(x)
            u0[:, 0] = 1.0
            g0 = np.ones(x.shape[0])  # points inside: no certificate (they are not excluded)
            cols = np.flatnonzero(self.outside[index])
            if cols.size:
                u = -self.normal(index, x[cols])
                u0[cols] = u
                g0[cols] = np.einsum("qn,qn->q", u, x[cols]) + self.support_of(index, -u)
            hit = (u0, g0)
            self._polar_start[index] = hit
        return hit

    def sphere_polar(self, tol: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Polar cones of every obstacle's *ball* at the bound excluded points, once per build.

        Returns (N, q, n) unit axes ``u0 = (c - x̄)/|c - x̄|`` and (N, q) cosine and sine
        of the half-angle ``acos((r + tol) / |c - x̄|)`` (:mod:`swqp.starworld.kernel`:
        the polar cone of the shadow of a ball, of the ball grown by the polar-cone
        tolerance ``tol``, m). Only the rows of spheres are meaningful.
        """
        hit = self._sphere_polar
        if hit is None or hit[0] != tol:
            w = self.centers[:, None, :] - self.excluded[None, :, :]
            dist = np.sqrt(np.einsum("kqn,kqn->kq", w, w))
            u0 = w / np.where(dist > 1e-15, dist, 1.0)[..., None]
            radius = self.sphere_radius[:, None] + tol
            cos_h = np.clip(radius / np.maximum(dist, 1e-15), -1.0, 1.0)
            hit = (tol, (u0, cos_h, np.sqrt(1.0 - cos_h**2)))
            self._sphere_polar = hit
        return hit[1]

    def value_key(self, index: int) -> tuple[object, ...] | None:
        """A key equal for two obstacles iff they are the same value (type and fields).

        Built from the ``__slots__`` fields of the immutable geometry classes; ``None``
        for an obstacle without slots (it is then never matched).
        """
        o = self.obstacles[index]
        names = [n for cls in type(o).__mro__ for n in getattr(cls, "__slots__", ())]
        if not names or getattr(o, "__dict__", None):
            return None
        parts: list[object] = [type(o)]
        for n in names:
            v = getattr(o, n, None)
            if isinstance(v, np.ndarray):
                parts.append((v.shape, v.tobytes()))
            else:
                parts.append(v)
        return tuple(parts)

    def __len__(self) -> int:
        return len(self.obstacles)

    # ------------------------------------------------------------------ queries
    def signed_distance(self, indices: Sequence[int], points: np.ndarray) -> np.ndarray:
        """(k, m) signed distance of (m, n) points to the *inflated* obstacles ``indices``."""
        idx = np.asarray(indices, dtype=int)
        out = np.empty((idx.size, points.shape[0]))
        sph = self.is_sphere[idx]
        if np.any(sph):
            s = idx[sph]
            diff = points[None, :, :] - self.centers[s][:, None, :]
            out[sph] = (
                np.sqrt(np.einsum("kmn,kmn->km", diff, diff)) - self.sphere_radius[s][:, None]
            )
        for row in np.flatnonzero(~sph):
            out[row] = self.obstacles[idx[row]]._signed_distance(points)
        return out

    def normal(self, index: int, points: np.ndarray) -> np.ndarray:
        """(m, n) outward unit normal of obstacle ``index`` at (m, n) points."""
        if self.is_sphere[index]:
            diff = points - self.centers[index]
            norm = np.sqrt(np.einsum("mn,mn->m", diff, diff))[:, None]
            safe = np.where(norm > 1e-15, norm, 1.0)
            out = diff / safe
            out[norm[:, 0] <= 1e-15] = np.eye(self.dim)[0]
            return out
        return self.obstacles[index]._normal(points)

    def support_of(self, index: int, directions: np.ndarray) -> np.ndarray:
        """(m,) support values of obstacle ``index`` in (m, n) directions (any length)."""
        if self.is_sphere[index]:
            return directions @ self.centers[index] + self.sphere_radius[index] * np.linalg.norm(
                directions, axis=1
            )
        return self.obstacles[index]._support(directions)

    def separation(self, i: int, j: int) -> float:
        """Lower bound of the distance between the represented obstacles i and j, m.

        Spheres: exact, ``|c_i - c_j| - r_i - r_j`` (negative when they overlap).
        Otherwise the separating-axis bound
        ``max_a [ -h_j(-a) - h_i(a) ]`` over the direction set and the centre line,
        which is <= the true distance (and <= 0 whenever they intersect).
        """
        d = self.centers[j] - self.centers[i]
        if self.is_sphere[i] and self.is_sphere[j]:
            sep = float(np.linalg.norm(d)) - self.sphere_radius[i] - self.sphere_radius[j]
            return sep + self.shrink[i] + self.shrink[j]
        opp = self.dirs.opposite
        sep = float(np.max(-(self.support[i] + self.support[j][opp])))
        norm = float(np.linalg.norm(d))
        if norm > 1e-12:
            e = (d / norm)[None, :]
            line = float(-(self.support_of(i, e)[0] + self.support_of(j, -e)[0]))
            sep = max(sep, line)
        return sep + self.shrink[i] + self.shrink[j]
