"""The sets a control tick avoids, packed for the compiled queries of the modulation and
the link rows.

A tick's sets are star-world proxies (:class:`~swqp.starworld.hull.Proxy`: star hulls,
or obstacles kept exact and grown by their margin) or plain obstacles (exact, margin
0). A :class:`SetPack` holds them as flat arrays: one shape table of the exact ones,
the hulls' faces as one list of pieces, and per set its reference point, velocity and
bounding ball. A static scene hands the same sets every tick, so a pack is kept for
the last tuple of sets and made again only for another one (:meth:`SetPack.of`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from swqp.geometry.base import Obstacle
from swqp.geometry.table import ShapeTable, embed_point
from swqp.starworld._hull_gamma import pack_gamma_normal
from swqp.starworld.hull import NORMAL_SMOOTHING, Proxy

_NO_INT = np.zeros(0, dtype=np.int64)


class SetPack:
    """A tuple of sets as flat arrays (module docstring).

    Attributes:
        sets: the sets, in order.
        ref, vel: (S, 3) reference points, m, and velocities, m/s.
        bound: (S,) radius of a ball about the reference point holding the set, m.
        exact: (E,) indices of the exact sets; table: their shapes grown by their margins.
        hulls: (H,) indices of the hulls; faces (F, 3), offsets (F,), slack (F,) (offset
            less the face at the hull's reference point), starts (Q + 1,) piece starts,
            owner (Q,) each piece's hull (an index into ``hulls``), pieces (H + 1,) each
            hull's piece range, piece_center (Q, 3) and piece_radius (Q,) balls holding
            the pieces.
    """

    def __init__(self, sets: Sequence, last: SetPack | None = None) -> None:
        """``last``: a pack whose exact sets may be the same bodies, some moved: their
        table then follows them (:meth:`ShapeTable.moved`) instead of being made anew."""
        self.sets = tuple(sets)
        n = len(self.sets)
        self.ref = np.zeros((n, 3))
        self.vel = np.zeros((n, 3))
        self.bound = np.zeros(n)
        exact: list[int] = []
        shapes: list[Obstacle] = []
        margins: list[float] = []
        hulls: list[int] = []
        for j, s in enumerate(self.sets):
            if isinstance(s, Proxy):
                center, radius = s.bounding_ball()
                self.ref[j, : s.dim] = s.reference_point
                self.vel[j, : s.dim] = s.velocity
                self.bound[j] = radius
                if s.pieces is None:
                    exact.append(j)
                    shapes.append(s.obstacle)  # type: ignore[arg-type]
                    margins.append(s.margin)
                else:
                    hulls.append(j)
            elif isinstance(s, Obstacle):
                self.ref[j, : s.dim] = s.center
                self.vel[j, : s.dim] = s.velocity
                self.bound[j] = s.bounding_radius
                exact.append(j)
                shapes.append(s)
                margins.append(0.0)
            else:
                raise TypeError(f"set {j} is a {type(s).__name__}, not a Proxy or an Obstacle")
        self.exact = np.array(exact, dtype=np.int64)
        self.table = _exact_table(shapes, np.array(margins), last)
        self._shapes = shapes
        self.hulls = np.array(hulls, dtype=np.int64)
        self._pack_hulls([self.sets[j] for j in hulls])

    def _pack_hulls(self, hulls: list[Proxy]) -> None:
        faces, offsets, slack, owners, centers, radii = [], [], [], [], [], []
        starts, pieces = [0], [0]
        for h, hull in enumerate(hulls):
            A, b = hull.pieces  # type: ignore[misc]
            faces.append(A.reshape(-1, 3))
            offsets.append(b.reshape(-1))
            slack.append((b - A @ embed_point(hull.reference_point)).reshape(-1))
            for _ in range(A.shape[0]):
                starts.append(starts[-1] + A.shape[1])
            pieces.append(pieces[-1] + A.shape[0])
            owners += [h] * A.shape[0]
            ball_centers, ball_radii = hull.piece_balls  # type: ignore[misc]
            centers.append(ball_centers)
            radii.append(ball_radii)
        self.faces = np.concatenate(faces) if faces else np.zeros((0, 3))
        self.offsets = np.concatenate(offsets) if offsets else np.zeros(0)
        self.slack = np.concatenate(slack) if slack else np.zeros(0)
        self.starts = np.array(starts, dtype=np.int64)
        self.pieces = np.array(pieces, dtype=np.int64)
        self.owner = np.array(owners, dtype=np.int64)
        self.piece_center = np.concatenate(centers) if centers else np.zeros((0, 3))
        self.piece_radius = np.concatenate(radii) if radii else np.zeros(0)

    def __len__(self) -> int:
        return len(self.sets)

    @classmethod
    def of(cls, sets: Sequence, last: SetPack | None, *others: SetPack | None) -> SetPack:
        """``last`` (or one of ``others``: packs of the same tick) if it packs the very
        same sets, else a new pack (its table of exact sets following ``last``'s where
        they are the same bodies)."""
        for pack in (last, *others):
            if pack is not None and len(pack.sets) == len(sets):
                if all(a is b for a, b in zip(pack.sets, sets, strict=True)):
                    return pack
        return cls(sets, last)

    def gamma_normal(self, x: np.ndarray, cutoff: float) -> tuple[np.ndarray, np.ndarray]:
        """(S,) Huber's Γ of every set at x (3,), and (S, 3) its outward normal there.

        A set whose bounding ball puts x beyond ``cutoff`` (Γ >= cutoff surely) gets
        Γ = inf and a zero normal.
        """
        table = (self.table if self.table is not None else _NO_TABLE).arrays
        return pack_gamma_normal(
            x, cutoff, self.ref, self.bound, self.exact, table, self.hulls, self.faces,
            self.slack, self.starts, self.pieces, NORMAL_SMOOTHING,
        )  # fmt: skip


def _exact_table(shapes: list, margins: np.ndarray, last: SetPack | None) -> ShapeTable | None:
    """The table of the exact sets: ``last``'s moved (the same bodies and margins)."""
    if not shapes:
        return None
    table = None if last is None else last.table
    if table is not None and np.array_equal(table.margin, margins):
        moved = table.moved(last._shapes, shapes)  # type: ignore[union-attr]
        if moved is not None:
            return moved[0]
    return ShapeTable(shapes, margins)


_NO_TABLE = ShapeTable([])
