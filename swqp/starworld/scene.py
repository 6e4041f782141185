"""Per-build tables of the obstacles: support values, bounding balls, fast sphere paths.

One :class:`ObstacleTable` is made per :meth:`StarWorld.build`. It evaluates the
support function of every obstacle on the shared direction set once, and gives
vectorised signed distances and normals. Spheres (the paper's shape), boxes and
ellipsoids are handled in closed form over all of them at once (the same formulas as
their classes, gathered per row, so that one numpy call serves many obstacles); any
other :class:`~swqp.Obstacle` is queried through its own methods.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from swqp.geometry.base import Obstacle
from swqp.geometry.box import Box
from swqp.geometry.ellipsoid import Ellipsoid
from swqp.geometry.sphere import Sphere
from swqp.starworld import _shadow_kernels, _table_kernels
from swqp.starworld.directions import DirectionSet

#: shape kinds with closed forms in the table (:attr:`ObstacleTable.kind`)
SPHERE, BOX, ELLIPSOID, OTHER = 0, 1, 2, 3
#: Newton steps of the batched ellipsoid closest point (as Ellipsoid._closest)
_NEWTON_STEPS = 60
_EYE = {n: np.eye(n) for n in (2, 3)}
_KINDS = {Sphere: SPHERE, Box: BOX, Ellipsoid: ELLIPSOID}
_IDENTITY_FRAMES: dict[tuple[int, int], np.ndarray] = {}
#: the ``__slots__`` names of a geometry class and its bases (ObstacleTable.value_key)
_SLOT_NAMES: dict[type, tuple[str, ...]] = {}
for _eye in _EYE.values():
    _eye.setflags(write=False)


class ObstacleTable:
    """The inflated obstacles of one build, with cached support values.

    Args:
        obstacles: the (already inflated) obstacles, all of dimension n.
        dirs: the shared direction set.

    Attributes:
        centers: (N, n) centres, m.
        radii: (N,) bounding radii about the centres, m.
        is_sphere: (N,) True for :class:`~swqp.Sphere` (closed forms apply).
        kind: (N,) :data:`SPHERE`, :data:`BOX`, :data:`ELLIPSOID` or :data:`OTHER`.
        frame: (N, n, n) body axes (columns) of boxes and ellipsoids, else identity.
        size: (N, n) half-extents of boxes, semi-axes of ellipsoids, else zeros, m.
        support: (N, D) support values h_i(a_j) on the direction set, m.
        shrink: (N,) reduction of each obstacle's inflation, m (gap-aware merging);
            the represented member is ``{a.y <= h(a) - shrink}``.
    """

    def __init__(self, obstacles: Sequence[Obstacle], dirs: DirectionSet) -> None:
        self.obstacles = obs = list(obstacles)
        self.dirs = dirs
        count = len(obs)
        a = dirs.directions
        dim = a.shape[1]
        self.dim = dim
        # one pass over the obstacles gathers what every kind has
        kinds = _KINDS
        kind, centers, velocities = [], [], []
        for o in obs:
            kind.append(kinds.get(type(o), OTHER))
            centers.append(o.center)
            velocities.append(o.velocity)
        self.kind = np.array(kind, dtype=int)
        self.is_sphere = self.kind == SPHERE
        present = set(kind)
        #: the kind of every obstacle when they share one, else -1 (skips the masks)
        self.uniform_kind = uniform = next(iter(present)) if len(present) == 1 else -1
        #: no shape without closed forms: the compiled steps of :mod:`._table_kernels` apply
        self.closed_forms = OTHER not in present
        self.centers = np.array(centers, dtype=float).reshape(count, dim)
        self.velocities = np.array(velocities, dtype=float).reshape(count, dim)
        if uniform == SPHERE:  # the paper's scenes: no frames, no masks
            self.sphere_radius = np.array([o.radius for o in obs], dtype=float)  # type: ignore[attr-defined]
            self.frame = _identity_frames(count, dim)
            self.size = np.zeros((count, dim))
            self.radii = self.sphere_radius.copy()
            self.support = self.centers @ a.T
            self.support += self.sphere_radius[:, None]  # in place: no (N, D) temporary
        elif uniform in (BOX, ELLIPSOID):  # the same arithmetic as below, without the gathers
            self.sphere_radius = np.zeros(count)
            self.frame = np.array([o.rotation for o in obs], dtype=float)  # type: ignore[attr-defined]
            sizes = (
                [o.half_extents for o in obs]  # type: ignore[attr-defined]
                if uniform == BOX
                else [o.axes for o in obs]  # type: ignore[attr-defined]
            )
            self.size = size = np.array(sizes, dtype=float)
            self.radii = (
                np.sqrt(np.einsum("in,in->i", size, size)) if uniform == BOX else size.max(axis=1)
            )
            self.support = _body_support(uniform, a, self.centers, self.frame, size)
        else:
            self._mixed_init(kind, a)
        self.shrink = np.zeros(count)
        self.excluded = np.zeros((0, dim))
        self.inside = np.zeros((count, 0), dtype=bool)
        self.outside = np.zeros((count, 0), dtype=bool)
        self.ball_gap: np.ndarray | None = None
        self._polar_u0: np.ndarray | None = None
        self._polar_g0 = np.zeros((count, 0))
        self._polar_done = np.zeros(count, dtype=bool)
        self._sphere_polar: tuple[object, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None
        self._value_keys: list[tuple[object, ...] | None] | None = None
        self._close_pairs: tuple[float, tuple[np.ndarray, np.ndarray, np.ndarray]] | None = None

    def _mixed_init(self, kind: list[int], a: np.ndarray) -> None:
        """sphere_radius, frame, size, radii and support of a table of several kinds."""
        count, dim = len(kind), self.dim
        obs = self.obstacles
        self.sphere_radius = np.array(
            [o.radius if k == SPHERE else 0.0 for o, k in zip(obs, kind, strict=True)]  # type: ignore[attr-defined]
        )
        boxes, ellipsoids, others = [], [], []
        rows = {BOX: boxes, ELLIPSOID: ellipsoids, OTHER: others}
        for i, k in enumerate(kind):
            if k != SPHERE:
                rows[k].append(i)
        eye = _EYE[dim]
        if boxes or ellipsoids:
            # one conversion of the per-obstacle arrays (identity and zeros elsewhere)
            zero = np.zeros(dim)
            self.frame = np.array(
                [
                    o.rotation if k in (BOX, ELLIPSOID) else eye  # type: ignore[attr-defined]
                    for o, k in zip(obs, kind, strict=True)
                ],
                dtype=float,
            )
            self.size = np.array(
                [
                    o.half_extents if k == BOX else o.axes if k == ELLIPSOID else zero  # type: ignore[attr-defined]
                    for o, k in zip(obs, kind, strict=True)
                ],
                dtype=float,
            )
        else:
            self.frame = _identity_frames(count, dim)
            self.size = np.zeros((count, dim))
        # bounding radii as the classes define them: r, ||h||, max a, else the obstacle's
        radii = self.sphere_radius.copy()
        if boxes:
            radii[boxes] = np.sqrt(np.einsum("in,in->i", self.size[boxes], self.size[boxes]))
        if ellipsoids:
            radii[ellipsoids] = self.size[ellipsoids].max(axis=1)
        for i in others:
            radii[i] = float(obs[i].bounding_radius)
        self.radii = radii
        support = np.empty((count, a.shape[0]))
        if count:
            sph = self.is_sphere.nonzero()[0]
            if sph.size:
                support[sph] = self.centers[sph] @ a.T + self.sphere_radius[sph, None]
            for k, idx in ((BOX, boxes), (ELLIPSOID, ellipsoids)):
                if idx:
                    support[idx] = _body_support(
                        k, a, self.centers[idx], self.frame[idx], self.size[idx]
                    )
            for i in others:
                support[i] = obs[i].support(a)
        self.support = support

    def bind_excluded(self, excluded: np.ndarray, tol: float = 1e-9) -> None:
        """Classify the (q, n) excluded points of this build against every obstacle once.

        Sets ``inside`` (N, q): signed distance <= 0, ``outside`` (N, q): signed
        distance > ``tol`` (the pairs the admissible kernel must respect), and
        ``ball_gap`` (N, q): |x - c| - R, a lower bound of the signed distance (exact
        for balls), or None without obstacles or points. Points
        farther than ``tol`` from an obstacle's bounding ball are outside without a
        distance evaluation (|x - c| - R is a lower bound of the distance). One
        compiled call without other shapes (:meth:`_compiled_classify`).
        """
        self.excluded = excluded
        self._sphere_polar = None
        count, q = len(self.obstacles), excluded.shape[0]
        self._polar_u0 = None  # made by the first polar_starts of this binding
        self.ball_gap = None
        if count and q and _table_kernels.COMPILED and self.closed_forms:
            self._compiled_classify(excluded, tol)
            return
        inside = np.zeros((count, q), dtype=bool)
        outside = np.ones((count, q), dtype=bool)
        if count and q:
            diff = excluded[None, :, :] - self.centers[:, None, :]
            gap = np.sqrt(np.einsum("iqn,iqn->iq", diff, diff)) - self.radii[:, None]
            self.ball_gap = gap
            rows, cols = np.nonzero(gap <= tol)
            if rows.size:
                if self.uniform_kind == SPHERE:  # exact for balls
                    near_gap = gap[rows, cols]
                    inn, out = near_gap <= 0.0, near_gap > tol
                else:
                    inn, out = self._classify(rows, cols, diff[rows, cols], gap[rows, cols], tol)
                inside[rows, cols] = inn
                outside[rows, cols] = out
        self.inside = inside
        self.outside = outside

    def _compiled_classify(self, excluded: np.ndarray, tol: float) -> None:
        """The classification of :meth:`bind_excluded` in one compiled call.

        :func:`swqp.starworld._table_kernels.classify` flags the ellipsoid pairs between
        the level sets; their exact distance is the obstacle's, as in :meth:`_classify`.
        """
        gap, self.inside, outside, band = _table_kernels.classify(
            self.kind, self.centers, self.radii, self.frame, self.size, excluded, tol
        )
        self.ball_gap = gap
        self.outside = outside
        if self.uniform_kind in (SPHERE, BOX):
            return
        rows, cols = band.nonzero()
        for r, c in zip(rows.tolist(), cols.tolist(), strict=True):
            outside[r, c] = self.obstacles[r]._signed_distance(excluded[c][None, :])[0] > tol

    def _classify(
        self, rows: np.ndarray, cols: np.ndarray, diff: np.ndarray, gap: np.ndarray, tol: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """(r,) sd <= 0 and sd > tol of the excluded points ``cols`` to obstacles ``rows``.

        ``diff`` (r, n) is x - c and ``gap`` (r,) |x - c| - R (exact for balls). Boxes
        in closed form; ellipsoids by the level of x (sd <= 0 iff level <= 1) and the
        level in the ellipsoid ``a (1 + tol / a_min)``, which contains E + B(tol) (see
        :meth:`Ellipsoid.inflated`), with the exact distance only in between.
        """
        kind = self.kind[rows]
        inn = np.zeros(rows.size, dtype=bool)
        out = np.zeros(rows.size, dtype=bool)
        sph = kind == SPHERE
        inn[sph], out[sph] = gap[sph] <= 0.0, gap[sph] > tol
        z = np.einsum("rn,rnk->rk", diff, self.frame[rows])  # body frame
        box = kind == BOX
        if box.any():
            sd = _box_signed_distance(z[box], self.size[rows[box]])
            inn[box], out[box] = sd <= 0.0, sd > tol
        ell = kind == ELLIPSOID
        if ell.any():
            a = self.size[rows[ell]]
            za = z[ell] / a
            level = np.einsum("rn,rn->r", za, za)
            far = level > (1.0 + tol / a.min(axis=1)) ** 2  # outside the grown ellipsoid
            inn[ell], out[ell] = level <= 1.0, far
            for r in ell.nonzero()[0][~far & (level > 1.0)].tolist():  # exact distance
                x = self.excluded[cols[r]][None, :]
                out[r] = self.obstacles[rows[r]]._signed_distance(x)[0] > tol
        for r in (kind == OTHER).nonzero()[0].tolist():
            sd = self.obstacles[rows[r]]._signed_distance(self.excluded[cols[r]][None, :])[0]
            inn[r], out[r] = sd <= 0.0, sd > tol
        return inn, out

    def polar_start(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """(q, n) start u0 = -normal at the bound excluded points and (q,) g(u0) < 0 flags.

        The first point of the great-circle walk of :mod:`swqp.starworld.kernel`, cached
        per obstacle for the excluded points of this build.
        """
        u0, g0 = self.polar_starts(np.array([index]))
        return u0[0], g0[0]

    def polar_starts(self, indices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`polar_start` of several obstacles: (P, q, n) and (P, q), one batch.

        u0 is the outward normal's opposite at the points outside (by the
        classification tolerance) and ``g0 = u0.x + h(-u0)`` the polar-cone function
        there (``= -sd(x)`` for an exact normal); rows of points that are not outside
        are ``e_0`` with ``g0 = 1`` (no certificate). Boxes and ellipsoids in one
        compiled call (:func:`swqp.starworld._shadow_kernels.polar_starts`).
        """
        if self._polar_u0 is None:
            count, q = len(self.obstacles), self.excluded.shape[0]
            self._polar_u0 = np.zeros((count, q, self.dim))
            self._polar_u0[:, :, 0] = 1.0
            self._polar_g0 = np.ones((count, q))  # points not outside: no certificate
            self._polar_done = np.zeros(count, dtype=bool)
        fresh = ~self._polar_done[indices]
        if fresh.any():
            # with them, every other obstacle with a reduced inflation (a cluster of its
            # own that needs a kernel search): one batch instead of one call each
            mask = (self.shrink > 0.0) & ~self.is_sphere & ~self._polar_done
            mask[indices[fresh]] = True
            todo = mask.nonzero()[0]  # np.unique, cheaper
            self._polar_done[todo] = True
            if _shadow_kernels.COMPILED and self.boxes_or_ellipsoids(todo):
                _shadow_kernels.polar_starts(
                    self.kind, self.centers, self.frame, self.size, self.excluded,
                    self.outside, todo, todo, self._polar_u0, self._polar_g0,
                )  # fmt: skip
            else:
                self._numpy_polar_starts(todo)
        return self._polar_u0[indices], self._polar_g0[indices]

    def _numpy_polar_starts(self, todo: np.ndarray) -> None:
        """The starts of obstacles ``todo`` with numpy (any shape; the compiled reference)."""
        rows, cols = np.nonzero(self.outside[todo])
        if rows.size:
            obs = todo[rows]
            x = self.excluded[cols]
            u = -self.normals_rows(obs, x)
            self._polar_u0[obs, cols] = u
            self._polar_g0[obs, cols] = np.einsum("rn,rn->r", u, x) + self.support_rows(obs, -u)

    def boxes_or_ellipsoids(self, indices: np.ndarray) -> bool:
        """True when every obstacle ``indices`` is a :class:`~swqp.Box` or an
        :class:`~swqp.Ellipsoid` (the compiled walks of :mod:`swqp.starworld._shadow_kernels`)."""
        if self.uniform_kind in (BOX, ELLIPSOID):
            return True
        kinds = self.kind[indices]
        return bool(((kinds == BOX) | (kinds == ELLIPSOID)).all())

    def support_rows(self, indices: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(r,) support value of obstacle ``indices[k]`` in direction ``directions[k]`` (r, n).

        Closed forms gathered per row for spheres, boxes and ellipsoids (one numpy
        call for all rows of a kind); other shapes through their own ``_support``.
        """
        kind = self.uniform_kind
        if kind in (BOX, ELLIPSOID, SPHERE):
            return self._support_kind(kind, indices, directions)
        out = np.empty(indices.shape[0])
        kinds = self.kind[indices]
        for k in (SPHERE, BOX, ELLIPSOID):
            sel = kinds == k
            if sel.any():
                out[sel] = self._support_kind(k, indices[sel], directions[sel])
        other = (kinds == OTHER).nonzero()[0]
        if other.size:
            for i in np.unique(indices[other]).tolist():
                rows = other[indices[other] == i]
                out[rows] = self.obstacles[i]._support(directions[rows])
        return out

    def support_many(self, indices: np.ndarray, directions: np.ndarray) -> np.ndarray:
        """(G, m) support values of obstacle ``indices[g]`` (G,) in directions (G, m, n).

        As :meth:`support_rows`, with one batched matrix product per kind.
        """
        if self.uniform_kind in (BOX, ELLIPSOID):  # one kind: no masks, no copies
            lin = (directions @ self.centers[indices][:, :, None])[..., 0]
            body = directions @ self.frame[indices]
            body *= self.size[indices][:, None, :]
            if self.uniform_kind == BOX:
                lin += last_axis_sum(np.abs(body, out=body))
                return lin
            lin += np.sqrt(np.einsum("gmk,gmk->gm", body, body))
            return lin
        kinds = self.kind[indices]
        out = np.empty(directions.shape[:2])
        groups = (
            [(self.uniform_kind, slice(None))]
            if self.uniform_kind != -1
            else [(k, kinds == k) for k in (SPHERE, BOX, ELLIPSOID, OTHER) if (kinds == k).any()]
        )
        for kind, sel in groups:
            idx, d = indices[sel], directions[sel]
            if kind == OTHER:
                out[sel] = [
                    self.obstacles[i]._support(di) for i, di in zip(idx.tolist(), d, strict=True)
                ]
                continue
            lin = (d @ self.centers[idx][:, :, None])[..., 0]
            if kind == SPHERE:
                norm = np.sqrt(np.einsum("gmn,gmn->gm", d, d))
                out[sel] = lin + self.sphere_radius[idx][:, None] * norm
                continue
            body = (d @ self.frame[idx]) * self.size[idx][:, None, :]
            if kind == BOX:
                out[sel] = lin + last_axis_sum(np.abs(body, out=body))
            else:
                out[sel] = lin + np.sqrt(np.einsum("gmk,gmk->gm", body, body))
        return out

    def _support_kind(self, kind: int, indices: np.ndarray, d: np.ndarray) -> np.ndarray:
        lin = np.einsum("rn,rn->r", d, self.centers[indices])
        if kind == SPHERE:
            return lin + self.sphere_radius[indices] * np.sqrt(np.einsum("rn,rn->r", d, d))
        body = np.einsum("rn,rnk->rk", d, self.frame[indices]) * self.size[indices]
        if kind == BOX:  # h(u) = u.c + sum_i h_i |(R^T u)_i|  (Box._support)
            return lin + last_axis_sum(np.abs(body, out=body))
        return lin + np.sqrt(np.einsum("rk,rk->r", body, body))  # (Ellipsoid._support)

    def normals_rows(self, indices: np.ndarray, points: np.ndarray) -> np.ndarray:
        """(r, n) outward unit normal of obstacle ``indices[k]`` at ``points[k]``, points outside.

        Closed form for spheres and boxes, a batched Newton solve of the closest-point
        equation for ellipsoids (the method of :class:`~swqp.Ellipsoid`, outside
        branch), the obstacle's own ``_normal`` otherwise.
        """
        if self.uniform_kind in (BOX, ELLIPSOID):  # one kind: no masks
            rot = self.frame[indices]
            z = np.einsum("rn,rnk->rk", points - self.centers[indices], rot)
            solve = _box_normal_outside if self.uniform_kind == BOX else _ellipsoid_normal_outside
            return np.einsum("rnk,rk->rn", rot, solve(z, self.size[indices]))
        out = np.empty_like(points)
        kinds = self.kind[indices]
        diff = points - self.centers[indices]
        sph = kinds == SPHERE
        if sph.any():
            d = diff[sph]
            norm = np.sqrt(np.einsum("rn,rn->r", d, d))[:, None]
            unit = d / np.where(norm > 1e-15, norm, 1.0)
            unit[norm[:, 0] <= 1e-15] = np.eye(self.dim)[0]
            out[sph] = unit
        for k, solve in ((BOX, _box_normal_outside), (ELLIPSOID, _ellipsoid_normal_outside)):
            sel = kinds == k
            if sel.any():
                rot = self.frame[indices[sel]]
                z = np.einsum("rn,rnk->rk", diff[sel], rot)
                n_local = solve(z, self.size[indices[sel]])
                out[sel] = np.einsum("rnk,rk->rn", rot, n_local)
        for r in (kinds == OTHER).nonzero()[0].tolist():
            out[r] = self.obstacles[indices[r]]._normal(points[r][None, :])[0]
        return out

    def sphere_polar(
        self, growth: Callable[[np.ndarray, np.ndarray], np.ndarray]
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Polar cones of every obstacle's *ball* at the bound excluded points, once per build.

        Returns (N, q, n) unit axes ``u0 = (c - x̄)/|c - x̄|`` and (N, q) cosine and sine
        of the half-angle ``acos((r + tau) / |c - x̄|)`` (:mod:`swqp.starworld.kernel`:
        the polar cone of the shadow of a ball, of the ball grown by
        ``tau = growth(|c - x̄|, r)``, m). Only the rows of spheres are meaningful.
        """
        hit = self._sphere_polar
        if hit is None or hit[0] is not growth:
            w = self.centers[:, None, :] - self.excluded[None, :, :]
            dist = np.sqrt(np.einsum("kqn,kqn->kq", w, w))
            u0 = w / np.where(dist > 1e-15, dist, 1.0)[..., None]
            radius = self.sphere_radius[:, None]
            radius = radius + growth(dist, radius)
            cos_h = np.clip(radius / np.maximum(dist, 1e-15), -1.0, 1.0)
            hit = (growth, (u0, cos_h, np.sqrt(1.0 - cos_h**2)))
            self._sphere_polar = hit
        return hit[1]

    def value_key(self, index: int) -> tuple[object, ...] | None:
        """A key equal for two obstacles iff they are the same value (type and fields).

        Built from the ``__slots__`` fields of the immutable geometry classes; ``None``
        for an obstacle without slots (it is then never matched).
        """
        o = self.obstacles[index]
        cls = type(o)
        names = _SLOT_NAMES.get(cls)
        if names is None:
            names = _SLOT_NAMES[cls] = tuple(
                n for c in cls.__mro__ for n in getattr(c, "__slots__", ())
            )
        if not names or getattr(o, "__dict__", None):
            return None
        parts: list[object] = [cls]
        for n in names:
            v = getattr(o, n, None)
            if isinstance(v, np.ndarray):
                parts.append((v.shape, v.tobytes()))
            else:
                parts.append(v)
        return tuple(parts)

    def value_keys(self) -> list[tuple[object, ...] | None]:
        """:meth:`value_key` of every obstacle, made once per table (the obstacles are
        immutable values; a table reused for the same obstacles keeps them)."""
        keys = self._value_keys
        if keys is None:
            keys = self._value_keys = [self.value_key(i) for i in range(len(self.obstacles))]
        return keys

    def __len__(self) -> int:
        return len(self.obstacles)

    # ------------------------------------------------------------------ queries
    def signed_distance(self, indices: Sequence[int], points: np.ndarray) -> np.ndarray:
        """(k, m) signed distance of (m, n) points to the *inflated* obstacles ``indices``."""
        idx = np.asarray(indices, dtype=int)
        out = np.empty((idx.size, points.shape[0]))
        sph = self.is_sphere[idx]
        if sph.any():
            s = idx[sph]
            diff = points[None, :, :] - self.centers[s][:, None, :]
            out[sph] = (
                np.sqrt(np.einsum("kmn,kmn->km", diff, diff)) - self.sphere_radius[s][:, None]
            )
        for row in (~sph).nonzero()[0]:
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

    def separations(self, i: np.ndarray, j: np.ndarray) -> np.ndarray:
        """(k,) :meth:`separation` of the pairs (i[k], j[k]) of the *unreduced* obstacles.

        The same bounds as :meth:`separation` without the ``shrink`` terms, for many
        pairs at once; one compiled call
        (:func:`swqp.starworld._table_kernels.separations`) without other shapes.
        """
        if _table_kernels.COMPILED and self.closed_forms:
            return _table_kernels.separations(
                self.kind, self.centers, self.sphere_radius, self.frame, self.size,
                self.support, self.dirs.opposite, i, j,
            )  # fmt: skip
        d = self.centers[j] - self.centers[i]
        norm = np.sqrt(np.einsum("kn,kn->k", d, d))
        out = norm - self.sphere_radius[i] - self.sphere_radius[j]
        gen = ~(self.is_sphere[i] & self.is_sphere[j])
        if gen.any():
            gi, gj = i[gen], j[gen]
            opp = self.dirs.opposite
            sep = (-(self.support[gi] + self.support[gj][:, opp])).max(axis=1)
            ng = norm[gen]
            apart = ng > 1e-12
            e = d[gen] / np.where(apart, ng, 1.0)[:, None]
            h = self.support_rows(np.concatenate([gi, gj]), np.concatenate([e, -e]))
            line = -(h[: gi.size] + h[gi.size :])
            out[gen] = np.where(apart, np.maximum(sep, line), sep)
        return out

    def close_pairs(self, slack: float) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
        """(k,) rows i < j (row-major) of the obstacles whose bounding balls touch
        (``|c_i - c_j| <= (R_i + R_j) + slack``) and their :meth:`separations`.

        One compiled call (:func:`swqp.starworld._table_kernels.close_pairs`), made
        once per table (neither depends on the excluded points or the reductions);
        ``None`` where the compiled steps do not apply (other shapes, fewer than two
        obstacles), for the caller's numpy path.
        """
        if not (_table_kernels.COMPILED and self.closed_forms and len(self.obstacles) > 1):
            return None
        hit = self._close_pairs
        if hit is None or hit[0] != slack:
            pairs = _table_kernels.close_pairs(
                self.kind, self.centers, self.radii, self.sphere_radius, self.frame, self.size,
                self.support, self.dirs.opposite, slack,
            )  # fmt: skip
            hit = self._close_pairs = (slack, pairs)
        return hit[1]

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
        sep = float((-(self.support[i] + self.support[j][opp])).max())
        norm = float(np.linalg.norm(d))
        if norm > 1e-12:
            e = (d / norm)[None, :]
            line = float(-(self.support_of(i, e)[0] + self.support_of(j, -e)[0]))
            sep = max(sep, line)
        return sep + self.shrink[i] + self.shrink[j]


def _body_support(
    kind: int, a: np.ndarray, centers: np.ndarray, frame: np.ndarray, size: np.ndarray
) -> np.ndarray:
    """(I, D) support values ``h_i(a_j)`` of I boxes or ellipsoids on the directions a (D, n).

    ``centers`` (I, n), ``frame`` (I, n, n) and ``size`` (I, n) as in
    :class:`ObstacleTable`: ``a_j . c_i`` plus the body term of the body coordinates
    ``(a R_i) o s_i``, whose absolute values (box) or squares (ellipsoid) are summed
    left to right with in-place steps (the values of ``np.abs(body).sum(axis=2)`` and
    ``np.sqrt((body * body).sum(axis=2))``).
    """
    lin = centers @ a.T
    body = a @ frame  # (I, D, n)
    if _table_kernels.COMPILED:  # the steps below in one call
        return _table_kernels.body_support(kind, body, size, lin)
    body *= size[:, None, :]
    if kind == BOX:
        return lin + last_axis_sum(np.abs(body, out=body))
    body *= body
    h = last_axis_sum(body)
    return lin + np.sqrt(h, out=h)


def _identity_frames(count: int, dim: int) -> np.ndarray:
    """(count, dim, dim) identity frames of a table without boxes and ellipsoids.

    A read-only broadcast (never written), memoised per shape: ``np.broadcast_to``
    costs more than the rest of a table of balls.
    """
    key = (count, dim)
    frames = _IDENTITY_FRAMES.get(key)
    if frames is None:
        frames = _IDENTITY_FRAMES[key] = np.broadcast_to(_EYE[dim], (count, dim, dim))
    return frames


def last_axis_sum(v: np.ndarray) -> np.ndarray:
    """``v.sum(axis=-1)``, for a last axis of 2 or 3 in fewer steps (left to right, as numpy)."""
    if v.shape[-1] not in (2, 3):
        return v.sum(axis=-1)
    out = v[..., 0] + v[..., 1]
    if v.shape[-1] == 3:
        out += v[..., 2]
    return out


def _box_signed_distance(z: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(r,) signed distance of body-frame points z (r, n) to boxes of half-extents h (r, n)."""
    q = np.abs(z) - h
    qp = np.maximum(q, 0.0)
    return np.sqrt(np.einsum("rn,rn->r", qp, qp)) + np.minimum(q.max(axis=1), 0.0)


def _box_normal_outside(z: np.ndarray, h: np.ndarray) -> np.ndarray:
    """(r, n) body-frame outward normals at body-frame points z outside boxes h (Box._normal)."""
    qp = np.maximum(np.abs(z) - h, 0.0)
    norm = np.sqrt(np.einsum("rn,rn->r", qp, qp))
    return np.where(z < 0.0, -1.0, 1.0) * qp / np.where(norm > 0.0, norm, 1.0)[:, None]


def _ellipsoid_normal_outside(z: np.ndarray, a: np.ndarray) -> np.ndarray:
    """(r, n) body-frame outward normals of the distance at points z outside ellipsoids a.

    :meth:`Ellipsoid._closest` (Eberly's closest-point equation, bracketed Newton on
    the concave increasing g) for many ellipsoids at once; outside points only, where
    the degenerate medial case does not occur.
    """
    a2 = a * a
    a2min = a2.min(axis=1)
    delta = a2 - a2min[:, None]
    w = (a * z) ** 2
    hi = np.sqrt(last_axis_sum(w))
    lo = np.maximum((np.sqrt(w) - delta).max(axis=1), hi - delta.max(axis=1))
    u = np.minimum(np.maximum(lo, 0.0), hi)  # np.clip, cheaper
    active = np.ones(u.shape[0], dtype=bool)
    # u never decreases (g < 0 steps up, g >= 0 stays): u > 0 at the start keeps den > 0
    positive = bool((u > 0.0).all())
    for _ in range(_NEWTON_STEPS):
        den = u[:, None] + delta
        if not positive:
            den = np.where(den > 0.0, den, 1.0)  # den = 0 only where w = 0
        r = w / den**2
        s = last_axis_sum(r)
        g = s**-0.5 - 1.0
        dg = s**-1.5 * last_axis_sum(r / den)
        new = np.minimum(u - np.minimum(g, 0.0) / dg, hi)
        done = (g >= 0.0) | (new - u <= 1e-15 * np.maximum(u, a2min))
        u = np.where(active, new, u)
        active &= ~done
        if not active.any():
            break
    y = z / (u[:, None] + delta)
    norm = np.sqrt(np.einsum("rn,rn->r", y, y))
    out = y / np.where(norm > 1e-15, norm, 1.0)[:, None]
    out[norm <= 1e-15] = np.eye(z.shape[1])[0]
    return out
