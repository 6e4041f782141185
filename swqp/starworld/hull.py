r"""Star-shaped hull with specified kernel, and the :class:`Proxy` that represents it.

Dahlin & Karayiannidis (Property 4d):

.. math:: \mathrm{SH}_K\Big(\bigcup_i O_i\Big) = \bigcup_i \mathrm{CH}(O_i \cup K).

**One representation.** Each piece :math:`\mathrm{CH}(O_i \cup K)` is stored as an
outer polytope :math:`P_i = \{y : A_i y \le b_i\}` with
:math:`b_{ij} = \max(h_{O_i}(a_{ij}),\ \max_k a_{ij}\cdot k)` (h the support function
of the grown member, K the kernel points): :math:`P_i \supseteq \mathrm{CH}(O_i \cup K)`,
so the proxy is conservative. The rows of :math:`A_i` are the shared symmetric
direction set, the member's body axes and their opposites (boxes, cylinders and
capsules get their own faces), the direction toward the kernel (a cap at the tip),
and one separating face per excluded point (the kernel certificate), which keeps
every excluded point strictly outside the stored polytope. Every query uses these
polytopes only:

* containment, :math:`y \in \bigcup_i P_i`; signed distance
  :math:`\min_i \max_j (a_{ij}\cdot y - b_{ij})` (exact inside a piece, a lower bound
  outside);
* the radial function from the reference point :math:`x_r` (inside every piece),
  :math:`\rho(u) = \max_i \min_{j: a_{ij} u > 0} (b_{ij} - a_{ij}\cdot x_r)/(a_{ij}\cdot u)`,
  Huber's :math:`\Gamma(x) = \|x - x_r\|/\rho(u)`, and the outward normal where the
  ray leaves (smoothed over nearly active faces);
* segment distance per piece, the certified bound of
  :func:`~swqp.starworld._hull_distance.polytope_segment_distance`.

An obstacle that overlaps nothing is kept **exact**: its proxy answers every query
with the obstacle itself, grown by its (possibly reduced) inflation, and its centre as
reference point.
"""

from __future__ import annotations

import numpy as np

from swqp.geometry.base import Obstacle, SegmentDistance
from swqp.geometry.table import ShapeTable, embed_point
from swqp.starworld._hull_distance import hull_distances, polytope_segment_distance
from swqp.starworld._hull_gamma import hull_gamma_normals

#: largest gap between a segment distance and its certified lower bound, m
SEGMENT_GAP_M = 1e-10
#: cutting-plane steps of the segment distance (each adds an envelope face)
MAX_CUTS = 40
#: faces within this fraction of the exit distance take part in the smoothed normal
NORMAL_SMOOTHING = 0.03
_ZERO = np.zeros(1, dtype=np.int64)


class Proxy:
    """One obstacle of the disjoint star world: a star-shaped hull or an exact obstacle.

    It answers what the modulation (``reference_point``, ``gamma``, ``normal``,
    ``velocity``) and the QP rows (``segment_distance``, ``velocity_at``,
    ``bounding_ball``) ask of a set. Build it with :meth:`exact` or :meth:`hull`.

    Attributes:
        members: indices into the obstacle list the world was built from.
        kernel_points: (n+1, n) kernel points K, m.
        reference_point: (n,) reference point x_r (the centre of K), m.
        velocity: (n,) velocity, m/s: the members' common one, or their mean when they
            differ (:meth:`velocity_at` gives the nearest member's).
        shrink: per member, how much gap-aware merging reduced its inflation, m.
        obstacle: for an exact proxy the (uninflated) obstacle, else ``None``.
        margin: for an exact proxy its inflation, m (the margin less ``shrink``).
    """

    __slots__ = (
        "members", "kernel_points", "reference_point", "velocity", "shrink", "obstacle",
        "margin", "_A", "_b", "_slack", "_member_velocities", "_moving", "_mixed", "_ball",
        "_table", "_dim", "piece_balls",
    )  # fmt: skip

    # ------------------------------------------------------------ constructors
    @classmethod
    def exact(
        cls, index: int, obstacle: Obstacle, margin: float, shrink: float, kernel: np.ndarray
    ) -> Proxy:
        """The isolated ``obstacle`` grown by ``margin``, with kernel points about its centre."""
        p = object.__new__(cls)
        p.members = (int(index),)
        p.kernel_points = kernel
        p.reference_point = obstacle.center
        p.velocity = obstacle.velocity
        p.shrink = (float(shrink),)
        p.obstacle = obstacle
        p.margin = float(margin)
        p._A = p._b = p._slack = None
        p._member_velocities = obstacle.velocity[None, :]
        p._moving = obstacle.is_moving
        p._mixed = False
        p._ball = (obstacle.center, float(obstacle.bounding_radius + margin))
        p._table = None  # made at its first query (:attr:`table`)
        p._dim = obstacle.dim
        p.piece_balls = None
        return p

    @classmethod
    def hull(
        cls,
        members: tuple[int, ...],
        A: np.ndarray,
        b: np.ndarray,
        kernel: np.ndarray,
        member_velocities: np.ndarray,
        shrink: tuple[float, ...],
        radius: float,
        piece_balls: tuple[np.ndarray, np.ndarray],
    ) -> Proxy:
        """A star-shaped hull from its pieces ``{y : A[p] y <= b[p]}`` ((P, F, 3), (P, F)),
        its kernel points (n+1, n), the members' velocities (P, n) and reductions, the
        radius of a ball about the reference point that holds it, and per piece a ball
        (centres (P, 3), radii (P,)) that holds it."""
        p = object.__new__(cls)
        dim = kernel.shape[1]
        ref = kernel.mean(axis=0)
        p.members = tuple(int(m) for m in members)
        p.kernel_points = kernel
        p.reference_point = ref
        p._member_velocities = member_velocities
        p._moving = bool(member_velocities.any())
        p._mixed = p._moving and not bool(
            np.all(np.abs(member_velocities - member_velocities[0]) <= 1e-12)
        )
        p.velocity = member_velocities.mean(axis=0) if p._mixed else member_velocities[0]
        p.shrink = shrink
        p.obstacle = None
        p.margin = 0.0
        p._A = A
        p._b = b
        p._slack = b - np.einsum("pfn,n->pf", A, embed_point(ref))
        p._ball = (ref, float(radius))
        p._table = None
        p._dim = dim
        p.piece_balls = piece_balls
        for arr in (kernel, ref, A, b, p._slack):
            arr.setflags(write=False)
        return p

    # ------------------------------------------------------------------ basics
    @property
    def is_exact(self) -> bool:
        """True when the proxy is an obstacle itself (no hull)."""
        return self.obstacle is not None

    @property
    def dim(self) -> int:
        return self._dim

    @property
    def center(self) -> np.ndarray:
        """Alias of :attr:`reference_point`."""
        return self.reference_point

    @property
    def bounding_radius(self) -> float:
        """Radius of a ball about :attr:`center` containing the proxy, m."""
        return self._ball[1]

    def bounding_ball(self) -> tuple[np.ndarray, float]:
        """(centre (n,), radius) of a ball that contains the proxy, m."""
        return self._ball

    @property
    def is_moving(self) -> bool:
        return self._moving

    @property
    def mixed_velocities(self) -> bool:
        """True when the members move with different velocities (:meth:`velocity_at`)."""
        return self._mixed

    @property
    def pieces(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(A, b) of the piece polytopes, (P, F, 3) and (P, F) (z = 0 faces in 2-D);
        ``None`` for an exact proxy."""
        if self._A is None:
            return None
        return self._A, self._b  # type: ignore[return-value]

    @property
    def table(self) -> ShapeTable | None:
        """The exact proxy's grown obstacle as a one-row shape table (else ``None``)."""
        if self._table is None and self.obstacle is not None:
            self._table = self.obstacle._table.with_margin(self.margin)
        return self._table

    def __repr__(self) -> str:
        kind = "exact" if self.is_exact else f"{len(self.members)} pieces"
        ref = self.reference_point.round(4).tolist()
        return f"Proxy(members={self.members}, {kind}, reference_point={ref})"

    # ----------------------------------------------------------------- queries
    def _points(self, points: np.ndarray) -> np.ndarray:
        p = np.asarray(points, dtype=float)
        return embed_point(p[None, :] if p.ndim == 1 else p)

    def distance(self, points: np.ndarray) -> np.ndarray:
        """(m,) signed distance, m: exact for an exact proxy and inside a piece, a lower
        bound outside a hull."""
        p = self._points(points)
        if self.obstacle is not None:
            return self.table.point_distance(_ZERO, p)[0][0]
        return hull_distances(self._A, self._b, p)[0]

    signed_distance = distance

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(m,) True for points of the closed proxy."""
        return self.distance(points) <= 0.0

    def gamma_normal(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r"""(m,) Huber's :math:`\Gamma = \|x - x_r\|/\rho(u)` and (m, n) outward unit
        normals: where the ray from x_r leaves the hull (smoothed), or the obstacle's own
        normal at x for an exact proxy (Γ seen from the obstacle's centre)."""
        p = self._points(points)
        if self.obstacle is not None:
            gam, nrm = self.table.gamma_normal(_ZERO, p)
            gam, nrm = gam[0], nrm[0]
        else:
            ref = embed_point(self.reference_point)
            gam, nrm = hull_gamma_normals(self._A, self._slack, p - ref, NORMAL_SMOOTHING)
        return gam, nrm[:, : self._dim]

    def radial(self, directions: np.ndarray) -> np.ndarray:
        """(m,) distance from the reference point to the boundary along (m, n) directions, m."""
        u = self._points(directions)
        u = u / np.linalg.norm(u, axis=1, keepdims=True)
        ref = embed_point(self.reference_point)
        table = self.table
        if table is not None:
            rows = np.zeros(u.shape[0], dtype=np.int64)
            return table.ray_exit(rows, np.broadcast_to(ref, u.shape).copy(), u)
        au = self._A @ u.T  # (P, F, m): a ray leaves piece p where its first face cuts it
        t = np.where(au > 1e-12, self._slack[:, :, None] / np.where(au > 1e-12, au, 1.0), np.inf)
        return t.min(axis=1).max(axis=0)

    def gamma(self, points: np.ndarray) -> np.ndarray:
        """(m,) Γ: 1 on the boundary, < 1 inside, > 1 outside (:meth:`gamma_normal`)."""
        return self.gamma_normal(points)[0]

    def normal(self, points: np.ndarray) -> np.ndarray:
        """(m, n) outward unit normals (:meth:`gamma_normal`)."""
        return self.gamma_normal(points)[1]

    def velocity_at(self, points: np.ndarray) -> np.ndarray:
        """(m, n) velocity of the member piece nearest to each point, m/s."""
        p = self._points(points)
        if self._A is None or len(self.members) == 1:
            return np.broadcast_to(self._member_velocities[0], (p.shape[0], self._dim)).copy()
        return self._member_velocities[hull_distances(self._A, self._b, p)[1]]

    def segment_distance(self, p0: np.ndarray, p1: np.ndarray) -> SegmentDistance:
        """Signed distance (a certified lower bound for a hull) from m segments [p0, p1]."""
        a, bb = self._points(p0), self._points(p1)
        if self.obstacle is not None:
            d, t, n = self.table.segment_distance(np.zeros(a.shape[0], dtype=np.int64), a, bb)
        else:
            d, t, _, n = polytope_segment_distance(self._A, self._b, a, bb, SEGMENT_GAP_M, MAX_CUTS)
        return SegmentDistance(d, t, n[:, : self._dim])

    def piece_segment_distances(
        self, p0: np.ndarray, p1: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`segment_distance` of a hull to each piece alone: (m, P) bounds and t,
        (m, P, 3) normals."""
        a, bb = self._points(p0), self._points(p1)
        n_p = self._A.shape[0]
        value = np.empty((a.shape[0], n_p))
        t = np.empty((a.shape[0], n_p))
        normal = np.empty((a.shape[0], n_p, 3))
        for p in range(n_p):
            v, tp, _, n = polytope_segment_distance(
                self._A[p : p + 1], self._b[p : p + 1], a, bb, SEGMENT_GAP_M, MAX_CUTS
            )
            value[:, p], t[:, p], normal[:, p] = v, tp, n
        return value, t, normal


def star_hull_faces(
    directions: np.ndarray,
    axes: np.ndarray,
    to_kernel: np.ndarray,
    separators: np.ndarray,
) -> np.ndarray:
    """(P, F, 3) face normals of the pieces (module docstring).

    Args:
        directions: (D, 3) the shared symmetric direction set.
        axes: (P, 3, 3) each member's body axes as rows (their opposites are added).
        to_kernel: (P, 3) unit directions from each member's centre to the kernel.
        separators: (P, q, 3) one separating face per excluded point.
    """
    P = axes.shape[0]
    D = directions.shape[0]
    q = separators.shape[1]
    A = np.empty((P, D + 7 + q, 3))
    A[:, :D] = directions
    A[:, D : D + 3] = axes
    A[:, D + 3 : D + 6] = -axes
    A[:, D + 6] = to_kernel
    A[:, D + 7 :] = separators
    return A


def hull_offsets(
    table: ShapeTable,
    members: np.ndarray,
    A: np.ndarray,
    base_support: np.ndarray,
    kernel: np.ndarray,
) -> np.ndarray:
    """(P, F) offsets ``b = max(h_member(a), max_k a.k)`` of the faces ``A`` (P, F, 3).

    ``base_support``: (P, D) the members' support values on the first D faces (the
    shared directions), already known; the kernel term is padded by 1e-12 m so that
    the kernel points are inside despite rounding.
    """
    P, F, _ = A.shape
    D = base_support.shape[1]
    K = embed_point(kernel)
    b = np.empty((P, F))
    proj = A @ K.T  # (P, F, k); the short last axis reduced point by point (faster)
    k_support = proj[..., 0].copy()
    for j in range(1, proj.shape[2]):
        np.maximum(k_support, proj[..., j], out=k_support)
    k_support += 1e-12
    b[:, :D] = np.maximum(base_support, k_support[:, :D])
    extra = table.support_each(members, np.ascontiguousarray(A[:, D:]))
    b[:, D:] = np.maximum(extra, k_support[:, D:])
    return b
