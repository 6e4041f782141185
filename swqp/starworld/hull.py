r"""Star-shaped hull with specified kernel, and the :class:`Proxy` that represents it.

Dahlin & Karayiannidis (Property 4d; seed paper eq. for :math:`\mathrm{SH}_K`):

.. math::

    \mathrm{SH}_K\Big(\bigcup_i O_i\Big) = \bigcup_i \mathrm{CH}(O_i \cup K).

**One representation** (DESIGN 3.2). Each piece :math:`\mathrm{CH}(O_i \cup K)` is
stored as an outer polytope :math:`P_i = \{y : A_i y \le b_i\}` with
:math:`b_{ij} = \max(h_{O_i}(a_{ij}) - \delta_i,\ \max_k a_{ij}\cdot k)`, where
:math:`h` is the support function and :math:`\delta_i` the gap-aware reduction of
the inflation (0 normally). Because :math:`b` is the support value of the exact
piece, :math:`P_i \supseteq \mathrm{CH}(O_i \cup K)`: the proxy is conservative.
The rows of :math:`A_i` are the shared symmetric direction set, the body axes of the
obstacle (so boxes get their own faces), the direction toward the kernel (a cap at
the hull's tip) and one separating face per excluded point (the certificate of
:mod:`swqp.starworld.kernel`), which keeps every excluded point strictly outside the
stored polytope. Every query below uses these polytopes and nothing else:

* containment: :math:`y \in \bigcup_i P_i`;
* signed distance: :math:`\min_i \max_j (a_{ij}\cdot y - b_{ij})`, exact inside a
  piece and a lower bound outside (conservative);
* radial function from the reference point :math:`x_r` (inside every piece):
  :math:`\rho_i(u) = \min_{j: a_{ij}\cdot u > 0} (b_{ij} - a_{ij}\cdot x_r)/(a_{ij}\cdot u)`,
  :math:`\rho(u) = \max_i \rho_i(u)`, and Huber's
  :math:`\Gamma(x) = \|x - x_r\|/\rho(u)`, so :math:`\Gamma \le 1` iff contained;
* normal: outward normal where the ray from :math:`x_r` leaves the proxy (piece
  attaining the max), smoothed over the nearly active faces;
* segment distance: :math:`\min_{t\in[0,1]} \max_j (a_{ij}\cdot p(t) - b_{ij})` per
  piece, a lower bound of the true distance.

An obstacle that overlaps nothing is kept *exact* ("adaptive activation"): its
proxy delegates every query to the obstacle, with the centre as reference point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from swqp._kernels import KINK_MIN_NORM, hull_capsule_pairs, polytope_segment_distance
from swqp._modulation_kernels import hull_gamma_normal
from swqp.geometry.base import Obstacle, SegmentDistance
from swqp.starworld.directions import DirectionSet

#: largest gap between a segment distance and its certified lower bound, m
_SEGMENT_GAP_M = 1e-10
#: cutting-plane steps of segment_distance (each adds an envelope face; ~3-8 needed)
_MAX_CUTS = 40
#: faces within this fraction of the exit distance take part in the smoothed normal
_NORMAL_SMOOTHING = 0.03


class Proxy:
    """One obstacle of the disjoint star world: a star-shaped hull or an untouched obstacle.

    It answers what the modulation (``reference_point``, ``gamma``, ``normal``,
    ``distance``, ``velocity``) and the QP (``segment_distance``, ``velocity``,
    ``bounding_ball``) ask of an obstacle. Build it with :meth:`exact` or
    :meth:`star_hull`; it is immutable.

    Attributes:
        members: indices into the obstacle list given to :meth:`StarWorld.build`.
        kernel_points: (n+1, n) kernel points K, m.
        reference_point: (n,) reference point x_r (the centroid of K), m.
        velocity: (n,) velocity, m/s: the members' common velocity, or their mean
            when they differ (use :meth:`velocity_at` for the nearest member's).
        shrink: per member, the reduction of its inflation (gap-aware merging), m.
        obstacle: the obstacle itself for an exact proxy, else ``None``.
    """

    __slots__ = (
        "members",
        "kernel_points",
        "reference_point",
        "velocity",
        "shrink",
        "obstacle",
        "_A",
        "_b",
        "_base_b",
        "_member_velocities",
        "_moving",
        "_mixed",
        "_ball",
        "_slack",
    )

    def __init__(
        self,
        members: tuple[int, ...],
        kernel_points: np.ndarray,
        reference_point: np.ndarray,
        member_velocities: np.ndarray,
        shrink: tuple[float, ...],
        base_b: np.ndarray,
        ball: tuple[np.ndarray, float],
        obstacle: Obstacle | None = None,
        A: np.ndarray | None = None,
        b: np.ndarray | None = None,
        *,
        moving: bool | None = None,
        mixed: bool | None = None,
        slack: np.ndarray | None = None,
    ) -> None:
        self.members = members
        self.kernel_points = kernel_points
        self.reference_point = reference_point
        self._member_velocities = member_velocities
        # asked for every distance row of every tick: decided once here, unless the
        # caller has (count_nonzero: the same test as .any(), without its Python wrapper)
        if moving is None:
            moving = bool(np.count_nonzero(member_velocities))
        if mixed is None:
            mixed = moving and not np.all(np.abs(member_velocities - member_velocities[0]) <= 1e-12)
        self._moving = moving
        self._mixed = mixed
        if self._mixed:
            self.velocity = member_velocities.mean(axis=0)
        else:
            self.velocity = member_velocities[0].copy()
        self.shrink = shrink
        self.obstacle = obstacle
        self._A = A
        self._b = b
        self._base_b = base_b
        self._ball = ball
        # b - A x_r > 0 per face: constant, the numerators of every ray cast from x_r
        if slack is None and A is not None and b is not None:
            slack = b - A @ reference_point
        self._slack = slack
        for arr in (kernel_points, reference_point, self.velocity, base_b):
            arr.setflags(write=False)

    # ------------------------------------------------------------ constructors
    @classmethod
    def exact(
        cls,
        index: int,
        obstacle: Obstacle,
        base_support: np.ndarray,
        kernel: np.ndarray,
        shrink: float = 0.0,
    ) -> Proxy:
        """A proxy that is ``obstacle`` itself (isolated obstacle, no reshaping).

        ``shrink``: how much gap-aware merging reduced the inflation of the member that
        ``obstacle`` (already the reduced one) represents, m.
        """
        center = np.array(obstacle.center, dtype=float)
        return cls(
            (int(index),),
            kernel,
            center,
            np.array(obstacle.velocity, dtype=float, ndmin=2),  # (1, n)
            (float(shrink),),
            np.asarray(base_support, dtype=float)[None, :],
            (center.copy(), float(obstacle.bounding_radius)),
            obstacle,
        )

    @classmethod
    def exact_many(
        cls,
        indices: Sequence[int],
        obstacles: Sequence[Obstacle],
        base_support: np.ndarray,
        kernels: np.ndarray,
        velocities: np.ndarray,
        shrink: Sequence[float],
    ) -> list[Proxy]:
        """The proxies :meth:`exact` makes one by one, for several obstacles at once.

        Args:
            indices: obstacle indices, one per proxy.
            obstacles: the obstacles themselves (already the reduced ones).
            base_support: (k, N) their support values on the shared directions, m.
            kernels: (k, n+1, n) kernel points per obstacle, m.
            velocities: (k, n) the obstacles' velocities, m/s.
            shrink: (k,) inflation reductions, m.

        The three arrays become read-only: the proxies hold views of their rows.
        """
        for arr in (base_support, kernels, velocities):
            arr.setflags(write=False)
        moving = (velocities != 0.0).any(axis=1).tolist()  # count_nonzero(axis=) is slower
        new = object.__new__
        out = []
        for k, index in enumerate(indices):
            obstacle = obstacles[k]
            center = np.array(obstacle.center, dtype=float)
            center.setflags(write=False)
            proxy = new(cls)
            proxy.members = (int(index),)
            proxy.kernel_points = kernels[k]
            proxy.reference_point = center
            proxy._member_velocities = velocities[k : k + 1]
            proxy._moving = moving[k]
            proxy._mixed = False  # one member
            proxy.velocity = velocities[k]
            proxy.shrink = (float(shrink[k]),)
            proxy.obstacle = obstacle
            proxy._A = proxy._b = proxy._slack = None
            proxy._base_b = base_support[k : k + 1]
            proxy._ball = (center, float(obstacle.bounding_radius))
            out.append(proxy)
        return out

    @classmethod
    def star_hull(
        cls,
        members: tuple[int, ...],
        A: np.ndarray,
        b: np.ndarray,
        base_count: int,
        kernel: np.ndarray,
        member_velocities: np.ndarray,
        shrink: tuple[float, ...],
        exact_radius: float,
        dirs: DirectionSet,
    ) -> Proxy:
        """A star-shaped hull from its piece polytopes.

        Args:
            members: obstacle indices, one per piece.
            A: (P, F, n) unit face normals of the pieces; the first ``base_count``
                rows are ``dirs.directions``.
            b: (P, F) offsets, m (support values of the exact pieces).
            base_count: number of shared direction rows.
            kernel: (n+1, n) kernel points; their centroid is the reference point.
            member_velocities: (P, n) m/s.
            shrink: (P,) inflation reductions, m.
            exact_radius: radius about the reference point of a ball containing the
                exact pieces, m.
            dirs: the shared direction set (for the bounding-ball bound).
        """
        ref = np.add.reduce(kernel, axis=0) / kernel.shape[0]  # the centroid (= mean)
        radius = exact_radius / math.cos(dirs.covering_angle)
        return cls(
            members=tuple(int(m) for m in members),
            kernel_points=kernel,
            reference_point=ref,
            member_velocities=member_velocities,
            shrink=tuple(float(s) for s in shrink),
            base_b=b[:, :base_count].copy(),
            ball=(ref.copy(), float(radius)),
            A=A,
            b=b,
        )

    @classmethod
    def from_pieces(
        cls,
        members: tuple[int, ...],
        A: np.ndarray,
        b: np.ndarray,
        base_b: np.ndarray,
        kernel: np.ndarray,
        reference_point: np.ndarray,
        bounding_radius: float,
        member_velocities: np.ndarray,
        moving: bool,
        mixed: bool,
        shrink: tuple[float, ...],
        slack: np.ndarray,
    ) -> Proxy:
        """The proxy :meth:`star_hull` makes, from the parts it derives computed elsewhere.

        A compiled build step (:func:`swqp.starworld._sphere_search.sphere_cluster_proxy`)
        gives, with the pieces ``A``, ``b`` and the ``kernel`` points, what
        :meth:`star_hull` and ``__init__`` would compute from them: the
        ``reference_point`` (the mean of the kernel points), ``base_b`` (a copy of the
        first ``base_count`` columns of ``b``), the bounding radius about the
        reference point, whether any member moves, whether their velocities differ,
        and the face slacks ``b - A x_r``.
        """
        ball = (reference_point.copy(), bounding_radius)
        return cls(
            members, kernel, reference_point, member_velocities, shrink, base_b, ball,
            A=A, b=b, moving=moving, mixed=mixed, slack=slack,
        )  # fmt: skip

    # ------------------------------------------------------------------ basics
    @property
    def is_exact(self) -> bool:
        """True when the proxy is an obstacle itself: an untouched one, or a sphere with
        the inflation gap-aware merging reduced (``shrink``), no hull."""
        return self.obstacle is not None

    @property
    def dim(self) -> int:
        """Dimension n."""
        return int(self.reference_point.shape[0])

    @property
    def center(self) -> np.ndarray:
        """Alias of :attr:`reference_point` (the Obstacle protocol's name)."""
        return self.reference_point

    @property
    def bounding_radius(self) -> float:
        """Radius of a ball about :attr:`center` containing the proxy, m."""
        return self._ball[1]

    @property
    def mixed_velocities(self) -> bool:
        """True when the members move with different velocities (:meth:`velocity_at`)."""
        return self._mixed

    @property
    def is_moving(self) -> bool:
        """True when any member moves."""
        return self._moving

    @property
    def pieces(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(A, b) of the piece polytopes, shapes (P, F, n) and (P, F); ``None`` if exact."""
        if self._A is None or self._b is None:
            return None
        return self._A, self._b

    @property
    def base_support(self) -> np.ndarray:
        """(P, N) offsets of the pieces on the shared direction set (separating-axis test)."""
        return self._base_b

    def bounding_ball(self) -> tuple[np.ndarray, float]:
        """(centre (n,), radius) of a ball that contains the proxy, m."""
        return self._ball

    def __repr__(self) -> str:
        kind = "exact" if self.is_exact else f"{len(self.members)} pieces"
        ref = self.reference_point.round(4).tolist()
        return f"Proxy(members={self.members}, {kind}, reference_point={ref})"

    # ----------------------------------------------------------------- queries
    def _points(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        return p[None, :] if p.ndim == 1 else p

    def _excess(self, p: np.ndarray) -> np.ndarray:
        """(P, F, m) a.y - b for every piece and face."""
        assert self._A is not None and self._b is not None
        return self._A @ p.T - self._b[:, :, None]  # matmul: einsum is ~3x slower here

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(m,) signed distance, m: exact inside a piece, a lower bound outside."""
        p = self._points(points)
        if self.obstacle is not None:
            return self.obstacle._signed_distance(p)
        return np.min(np.max(self._excess(p), axis=1), axis=0)

    signed_distance = distance

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points of the closed proxy."""
        return self.distance(points) <= 0.0

    def radial(self, directions: np.ndarray) -> np.ndarray:
        """(m,) distance from the reference point to the boundary along (m, n) directions, m."""
        u = self._points(directions)
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        if self.obstacle is not None:
            return self.obstacle._radial(u)
        return self._exit(u)[0]

    def _exit(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Ray casting from x_r along unit u (m, n): (rho, piece, t per face of that piece)."""
        assert self._A is not None and self._slack is not None
        au = self._A @ u.T
        positive = au > 1e-12
        t = np.where(positive, self._slack[:, :, None] / np.where(positive, au, 1.0), np.inf)
        rho_piece = np.min(t, axis=1)  # (P, m)
        piece = np.argmax(rho_piece, axis=0)  # (m,)
        rows = np.arange(u.shape[0])
        return rho_piece[piece, rows], piece, t[piece, :, rows]

    def gamma(self, points: np.ndarray) -> np.ndarray:
        r"""(m,) Huber's :math:`\Gamma = \|x - x_r\| / \rho(u)`: 1 on the boundary, > 1 outside."""
        p = self._points(points)
        if self.obstacle is not None:
            return self.obstacle.gamma(p)
        rel = p - self.reference_point
        norm = np.linalg.norm(rel, axis=1)
        safe = np.where(norm > 0.0, norm, 1.0)
        rho = self._exit(rel / safe[:, None])[0]
        return np.where(norm > 0.0, norm / rho, 0.0)

    def normal(self, points: np.ndarray) -> np.ndarray:
        """(m, n) outward unit normal where the ray from x_r through each point exits.

        The faces whose exit distance is within 3 % of the first exit are averaged
        with weights falling linearly to 0 at that limit, so the normal turns
        continuously across polytope edges; every weight is on an outward face
        (a.u > 0), so the result points outward. For an exact proxy it is the
        obstacle's own normal.
        """
        p = self._points(points)
        if self.obstacle is not None:
            return self.obstacle._normal(p)
        assert self._A is not None
        rel = p - self.reference_point
        norm = np.linalg.norm(rel, axis=1)
        u = rel / np.where(norm > 0.0, norm, 1.0)[:, None]
        u[norm <= 0.0] = np.eye(self.dim)[0]
        rho, piece, t = self._exit(u)
        w = np.clip(1.0 - (t - rho[:, None]) / (_NORMAL_SMOOTHING * rho[:, None]), 0.0, 1.0)
        n = np.einsum("mf,mfn->mn", w, self._A[piece])
        return n / np.linalg.norm(n, axis=1, keepdims=True)

    def gamma_normal_at(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        r"""Γ and the smoothed outward normal at one point (n,), in one ray cast.

        The same maths as :meth:`gamma` and :meth:`normal` (the ray from
        :math:`x_r` through x exits at :math:`\rho = \max_i \min_{j: a_{ij} u > 0}
        s_{ij} / a_{ij} u`, :math:`\Gamma = \|x - x_r\| / \rho`), sharing the ray cast
        and skipping the batch bookkeeping: the modulation asks both at one point.
        An exact proxy answers through its obstacle.

        Computed face by face by the compiled :func:`swqp._modulation_kernels.hull_gamma_normal`
        (~2 us instead of ~15 us of small numpy operations on a 3-piece hull);
        :meth:`_gamma_normal_at_vectorised` is the same computation in numpy.
        """
        if self.obstacle is not None:
            return float(self.gamma(x[None, :])[0]), self.normal(x[None, :])[0]
        assert self._A is not None and self._slack is not None
        # x - x_r: a new contiguous float64 array, the signature compiled (and warmed up)
        gamma, n, exits = hull_gamma_normal(
            self._A, self._slack, x - self.reference_point, _NORMAL_SMOOTHING
        )
        if not exits:  # ray never exits (degenerate): general path
            return float(self.gamma(x[None, :])[0]), self.normal(x[None, :])[0]
        return gamma, n

    def _gamma_normal_at_vectorised(self, x: np.ndarray) -> tuple[float, np.ndarray]:
        """:meth:`gamma_normal_at` of a hull proxy in numpy, the kernel's reference."""
        A = self._A
        slack = self._slack
        rel = x - self.reference_point
        norm = math.sqrt(float(rel @ rel))
        if norm > 0.0:
            u = rel / norm
        else:
            u = np.zeros_like(x)
            u[0] = 1.0
        au = A @ u  # (P, F)
        # a.u / s is 1/t per face: the piece exited last has the smallest largest 1/t
        inv_t = au / slack
        inv_rho = inv_t.max(axis=1)
        piece = int(inv_rho.argmin())
        if not float(inv_rho[piece]) > 1e-12:  # ray never exits (degenerate): general path
            return float(self.gamma(x[None, :])[0]), self.normal(x[None, :])[0]
        # faces exited within _NORMAL_SMOOTHING of the first exit, t < (1 + s) rho
        near = (inv_t[piece] * (1.0 + _NORMAL_SMOOTHING) > inv_rho[piece]).nonzero()[0]
        t = slack[piece, near] / au[piece, near]
        rho = float(t.min())
        n = (1.0 - (t - rho) / (_NORMAL_SMOOTHING * rho)) @ A[piece, near]
        return (norm / rho if norm > 0.0 else 0.0), n / math.sqrt(float(n @ n))

    def velocity_at(self, points: np.ndarray) -> np.ndarray:
        """(m, n) velocity of the member piece nearest to each point, m/s."""
        p = self._points(points)
        if self.obstacle is not None or len(self.members) == 1:
            return np.broadcast_to(self._member_velocities[0], p.shape).copy()
        nearest = np.argmin(np.max(self._excess(p), axis=1), axis=0)
        return self._member_velocities[nearest]

    def segment_distance(self, p0: np.ndarray, p1: np.ndarray) -> SegmentDistance:
        """Conservative signed distance from m segments [p0, p1] (m, n) to the proxy.

        Per piece, ``f(t) = max_j (a_j.p(t) - b_j)`` (a lower bound of the signed
        distance to the piece, exact inside it) is convex and piecewise linear in t,
        so its minimum over [0, 1] is found by cutting planes: with the bracket
        [lo, hi] holding the minimiser (f' < 0 at lo, > 0 at hi), the tangents (the
        active faces) at lo and hi cross at a point whose height is a lower bound of
        min f; f is evaluated there and that point replaces lo or hi. Each step adds
        a face of the envelope, so it ends after a few steps with bound == value
        (tolerance :data:`_SEGMENT_GAP_M`); the reported value is the bound, hence
        never larger than the true distance. Normal: the direction of the bound's
        gradient with respect to a motion of the witness point (what a link row
        needs). At an end point it is the face active there; an interior minimum is
        a kink where the two tangents of the last bracket cross, and the gradient is
        their combination ``g = mu a_lo + (1 - mu) a_hi`` whose slope along the
        segment is zero; the normal is ``g / |g|`` (the bound moves at ``|g| <= 1``
        times its rate: a row on it is conservative while the link approaches), or
        ``a_lo`` when ``|g| < KINK_MIN_NORM`` (the segment runs through the piece).
        With ``a_lo`` alone at every kink (before), a capsule nearly parallel to
        both faces could approach along ``a_hi`` while its row saw it leave.

        Computed entry by entry by the compiled :func:`swqp._kernels.polytope_segment_distance`
        (a few us instead of ~60 us of small numpy operations per call);
        :meth:`_segment_distance_vectorised` is the same computation in numpy.
        """
        a = self._points(p0)
        bb = self._points(p1)
        if self.obstacle is not None:
            return self.obstacle._segment_distance(a, bb)
        assert self._A is not None and self._b is not None
        # contiguous float64 inputs: the one signature compiled (and warmed up)
        value, t, _, normal = polytope_segment_distance(
            self._A,
            self._b,
            np.ascontiguousarray(a, dtype=float),
            np.ascontiguousarray(bb, dtype=float),
            _SEGMENT_GAP_M,
            _MAX_CUTS,
        )
        return SegmentDistance(value, t, normal)

    def piece_segment_distances(
        self, p0: np.ndarray, p1: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`segment_distance` of a hull proxy to each of its pieces on its own.

        The proxy is at least d from a segment exactly when every piece is, so the
        link rows take every piece within reach (:func:`hull_segment_pairs`).

        Returns:
            (m, P) bounds, m, (m, P) witness t and (m, P, n) unit normals (as
            :meth:`segment_distance`'s).
        """
        assert self._A is not None and self._b is not None
        a = np.ascontiguousarray(self._points(p0), dtype=float)
        bb = np.ascontiguousarray(self._points(p1), dtype=float)
        n_p = self._A.shape[0]
        value = np.empty((a.shape[0], n_p))
        t = np.empty((a.shape[0], n_p))
        normal = np.empty((a.shape[0], n_p, a.shape[1]))
        for p in range(n_p):
            v, tp, _, n = polytope_segment_distance(
                self._A[p : p + 1], self._b[p : p + 1], a, bb, _SEGMENT_GAP_M, _MAX_CUTS
            )
            value[:, p], t[:, p], normal[:, p] = v, tp, n
        return value, t, normal

    def _segment_distance_vectorised(self, a: np.ndarray, bb: np.ndarray) -> SegmentDistance:
        """:meth:`segment_distance` of a hull proxy in numpy, all entries at once.

        The face values at both end points come from one matrix product; the cuts run
        only for the (piece, segment) entries whose minimum lies inside (0, 1), all
        of them until the last has converged (so an entry may get a few more cuts
        than in the compiled kernel, which stops each one at once: the bounds agree
        to the cut tolerance).
        """
        assert self._A is not None and self._b is not None
        n_p, n_f = self._b.shape
        m = a.shape[0]
        # a_j.p - b_j at both end points, every piece and face, in one matrix product:
        # rows of alpha / omega are the entries e = segment * P + piece, columns faces
        ends = np.concatenate((a, bb)) @ self._A.reshape(-1, a.shape[1]).T
        ends -= self._b.reshape(-1)
        alpha = ends[:m].reshape(m * n_p, n_f)  # f_j(0)
        omega = ends[m:].reshape(m * n_p, n_f)  # f_j(1)
        rows = np.arange(m * n_p)
        face_lo = alpha.argmax(axis=1)
        face_hi = omega.argmax(axis=1)
        f_lo = alpha[rows, face_lo]
        f_hi = omega[rows, face_hi]
        s_lo = omega[rows, face_lo] - f_lo  # slope of the face active at t = 0
        s_hi = f_hi - alpha[rows, face_hi]
        at_start = s_lo >= 0.0  # increasing from t = 0: the minimum is there
        at_end = ~at_start & (s_hi <= 0.0)
        value = np.where(at_start, f_lo, f_hi)
        t = np.where(at_start, 0.0, 1.0)
        face = np.where(at_start, face_lo, face_hi)
        other = face.copy()
        mu = np.ones(m * n_p)
        inner = (~(at_start | at_end)).nonzero()[0]
        if inner.size:
            value[inner], t[inner], face[inner], other[inner], mu[inner] = self._cut_segments(
                alpha[inner],
                omega[inner],
                f_lo[inner],
                s_lo[inner],
                f_hi[inner],
                s_hi[inner],
                face_lo[inner],
                face_hi[inner],
            )
        piece = value.reshape(m, n_p).argmin(axis=1)
        entry = np.arange(m) * n_p + piece
        f, g, w = face[entry], other[entry], mu[entry]
        normal = self._A[piece, f]
        kink = (f != g).nonzero()[0]  # mu a_f + (1 - mu) a_g, as the compiled kernel
        if kink.size:
            grad = (
                w[kink, None] * self._A[piece[kink], f[kink]]
                + (1.0 - w[kink, None]) * self._A[piece[kink], g[kink]]
            )
            norm = np.sqrt(np.einsum("kn,kn->k", grad, grad))
            unit = norm >= KINK_MIN_NORM  # else the first face (_combined_normal)
            normal[kink[unit]] = grad[unit] / norm[unit, None]
        return SegmentDistance(value[entry], t[entry], normal)

    @staticmethod
    def _cut_segments(
        al: np.ndarray,
        om: np.ndarray,
        f_lo: np.ndarray,
        s_lo: np.ndarray,
        f_hi: np.ndarray,
        s_hi: np.ndarray,
        k_lo: np.ndarray,
        k_hi: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Cutting planes of :meth:`segment_distance` for k entries whose minimum is inside.

        Args:
            al, om: (k, F) face values at t = 0 and t = 1.
            f_lo, s_lo, f_hi, s_hi: (k,) f and the active slope at t = 0 and t = 1.
            k_lo, k_hi: (k,) the faces active there.

        Returns:
            (k,) certified lower bound of min f, its t, the faces of the last bracket's
            tangents (slope < 0, >= 0) and the weight of the first in the gradient.
        """
        be = om - al
        rows = np.arange(al.shape[0])

        def at(tc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            """f(tc), f'(tc) (slope of the active face) and that face."""
            values = al + be * tc[:, None]
            k = values.argmax(axis=1)
            b_f = be[rows, k]
            return al[rows, k] + b_f * tc, b_f, k

        # (t, f, f', face) at both ends of the bracket, as rows: two np.where per step
        lo = np.array((np.zeros(rows.size), f_lo, s_lo, k_lo))
        hi = np.array((np.ones(rows.size), f_hi, s_hi, k_hi))
        for step in range(_MAX_CUTS + 1):
            (t_lo, f_lo, s_lo, _), (t_hi, f_hi, s_hi, _) = lo, hi
            # tangents f_lo + s_lo (t - t_lo) and f_hi + s_hi (t - t_hi) cross at tc
            tc = (f_hi - f_lo + s_lo * t_lo - s_hi * t_hi) / (s_lo - s_hi)
            tc = np.minimum(np.maximum(tc, t_lo), t_hi)
            bound = f_lo + s_lo * (tc - t_lo)
            f_c, s_c, k_c = at(tc)
            if (f_c - bound).max() <= _SEGMENT_GAP_M or step == _MAX_CUTS:
                break
            cut = np.array((tc, f_c, s_c, k_c))
            left = s_c < 0.0  # the minimiser lies right of tc
            lo = np.where(left, cut, lo)
            hi = np.where(left, hi, cut)
        # the bound (the last cut, not f there) is the certified lower bound of min f,
        # where the tangents of the bracket's faces cross: its gradient is their
        # combination with no slope along the segment
        s_lo, s_hi = lo[2], hi[2]
        mu = s_hi / (s_hi - s_lo)
        return bound, tc, lo[3].astype(np.int64), hi[3].astype(np.int64), mu


class HullPack:
    """Hull proxies as the flat arrays of :func:`hull_segment_pairs`, for the last set asked.

    Proxies are immutable and a static scene hands the same ones every tick, so the
    pack of the last set is kept (with the proxies, so that their ids are not reused)
    and made again only for another set. A controller owns one.
    """

    __slots__ = ("_hulls", "_arrays")

    def __init__(self) -> None:
        self._hulls: tuple[Proxy, ...] = ()
        self._arrays: tuple[np.ndarray, ...] = ()

    def arrays(self, hulls: tuple[Proxy, ...]) -> tuple[np.ndarray, ...]:
        """Faces (F, n), offsets (F,), piece starts, hull piece ranges, ball centres, radii."""
        last = self._hulls
        if len(last) == len(hulls) and all(x is y for x, y in zip(last, hulls, strict=True)):
            return self._arrays
        dim = hulls[0]._A.shape[2]  # type: ignore[union-attr]
        # one pass in plain Python (numpy calls per hull cost more at these sizes)
        faces, offsets, centers, radii = [], [], [], []
        ends, piece_ends = [0], [0]  # piece starts (and the last end); hull piece ranges
        row_end = 0
        for h in hulls:
            A = h._A
            n_p, n_f = A.shape[0], A.shape[1]  # type: ignore[union-attr]
            faces.append(A.reshape(-1, dim))  # type: ignore[union-attr]
            offsets.append(h._b.reshape(-1))  # type: ignore[union-attr]
            for _ in range(n_p):  # each piece's faces end n_f rows after the last
                row_end += n_f
                ends.append(row_end)
            piece_ends.append(len(ends) - 1)
            centers.append(h._ball[0])
            radii.append(h._ball[1])
        self._hulls = hulls
        self._arrays = (
            np.concatenate(faces),
            np.concatenate(offsets),
            np.array(ends, dtype=np.int64),
            np.array(piece_ends, dtype=np.int64),
            np.array(centers, dtype=float),
            np.array(radii, dtype=float),
        )
        return self._arrays


def hull_segment_pairs(
    hulls: tuple[Proxy, ...],
    a: np.ndarray,
    seg: np.ndarray,
    radii: np.ndarray,
    reach_m: float,
    pack: HullPack | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(capsule, piece) pairs closer than ``reach_m``, every hull proxy in one compiled pass.

    The same pairs, values and order as culling each hull by its bounding ball and
    calling its :meth:`Proxy.piece_segment_distances` on segments ``a[i] + t seg[i]``
    (minus the capsule radius ``radii[i]``), hull by hull, capsule by capsule, pieces
    in order: every piece within reach is a pair (a row of its own).

    Args:
        hulls: proxies that are not exact (``pieces`` is not None).
        a, seg: (c, n) capsule axis starts and directions, m; radii: (c,) m.
        pack: the caller's :class:`HullPack` (reused while the hulls are the same),
            or None for a pack made for this call.

    Returns:
        (k,) capsule rows, (k,) rows into ``hulls``, (k,) surface distances, m,
        (k,) witness t, (k, n) unit normals.
    """
    faces, offsets, starts, pieces, centers, balls = (pack or HullPack()).arrays(hulls)
    return hull_capsule_pairs(
        np.ascontiguousarray(a, dtype=float),
        np.ascontiguousarray(seg, dtype=float),
        np.ascontiguousarray(radii, dtype=float),
        faces,
        offsets,
        starts,
        pieces,
        centers,
        balls,
        reach_m,
        _SEGMENT_GAP_M,
        _MAX_CUTS,
    )
