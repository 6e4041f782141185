"""Fixed, symmetric sets of unit directions for the support-function polytopes.

docs/design.md §3.4.

Every star-hull piece is stored as an outer polytope ``{y : A y <= b}`` whose first
rows are one shared direction set. The set is *symmetric* (``-a`` is in it whenever
``a`` is, at index :attr:`DirectionSet.opposite`), so a separating-axis test between
two pieces needs no extra support evaluations: pieces p and q are disjoint if
``b_p[j] + b_q[opposite[j]] < 0`` for some j.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

#: Default size of the 2-D direction set (uniform on the circle, spacing 5.6 deg).
DIRECTIONS_2D = 64
#: Default size of the 3-D direction set (symmetric Fibonacci sphere, spacing ~14 deg).
DIRECTIONS_3D = 200


@dataclass(frozen=True)
class DirectionSet:
    """A symmetric set of unit directions.

    Attributes:
        directions: (N, n) unit vectors; row ``opposite[j]`` is ``-directions[j]``.
        opposite: (N,) index of the opposite direction.
        covering_angle: upper bound of the angle from any unit vector to its
            nearest direction, rad. An outer polytope built from support values of a
            set inside ``B(x, R)`` lies inside ``B(x, R / cos(covering_angle))``.
    """

    directions: np.ndarray
    opposite: np.ndarray
    covering_angle: float

    @property
    def size(self) -> int:
        """Number N of directions."""
        return int(self.directions.shape[0])


def _circle(count: int) -> np.ndarray:
    angles = 2.0 * math.pi * np.arange(count) / count
    return np.stack([np.cos(angles), np.sin(angles)], axis=1)


def _fibonacci_sphere(half: int) -> np.ndarray:
    """``half`` points of a Fibonacci lattice on the upper hemisphere (z > 0)."""
    i = np.arange(half) + 0.5
    z = 1.0 - i / half  # in (0, 1): the upper hemisphere only
    r = np.sqrt(1.0 - z**2)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * np.arange(half)
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1)


@lru_cache(maxsize=8)
def direction_set(dim: int, count: int | None = None) -> DirectionSet:
    """The cached symmetric direction set of dimension ``dim`` with ``count`` rows.

    Args:
        dim: 2 or 3.
        count: even number of directions; ``None`` = :data:`DIRECTIONS_2D` /
            :data:`DIRECTIONS_3D`.
    """
    if count is None:
        count = DIRECTIONS_2D if dim == 2 else DIRECTIONS_3D
    count = int(count) + int(count) % 2
    half = count // 2
    if dim == 2:
        first = _circle(count)[:half]
    else:
        first = _fibonacci_sphere(half)
    dirs = np.vstack([first, -first])
    opposite = np.concatenate([np.arange(half, count), np.arange(half)])
    # covering angle measured on a dense deterministic sample, plus a safety factor
    rng = np.random.default_rng(12345)
    probe = rng.normal(size=(20000 if dim == 3 else 4000, dim))
    probe /= np.linalg.norm(probe, axis=1, keepdims=True)
    best = np.max(probe @ dirs.T, axis=1)
    cover = float(np.arccos(np.clip(best.min(), -1.0, 1.0)))
    cover = min(1.25 * cover + 1e-3, 0.5 * math.pi - 1e-3)
    for arr in (dirs, opposite):
        arr.setflags(write=False)
    return DirectionSet(dirs, opposite, cover)
