r"""Kind codes of the shape table's rows and the 3-vector helpers every compiled query uses.

A shape is a row of a :class:`swqp.geometry.table.ShapeTable`, which the compiled
queries take as one tuple ``shape = (kind, c, R, s, verts, faces, margin)``
(:func:`swqp.geometry._table_kernels.row` makes it): its ``kind``, centre ``c`` (3,),
rotation ``R`` (3, 3) (body axes as columns), sizes ``s`` (3,) and, for a polytope, its
vertices (V, 3) and facets (F, 4) (``a . z <= b``) in the body frame, m. The ``margin``
m >= 0 grows it by the ball of radius m (the exact Minkowski sum, rounded edges and
all): its support is :math:`h(u) + m\|u\|` and its signed distance :math:`d - m`.

Kinds: sphere (radius), box (half extents), cylinder (radius, half height; axis z),
capsule (radius, half length; axis z), ellipsoid (semi-axes), polytope (vertices).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

SPHERE = 0
BOX = 1
CYLINDER = 2
CAPSULE = 3
ELLIPSOID = 4
POLYTOPE = 5


@njit(cache=True, nogil=True, inline="always")
def to_body(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R^T v."""
    out = np.empty(3)
    for i in range(3):
        out[i] = R[0, i] * v[0] + R[1, i] * v[1] + R[2, i] * v[2]
    return out


@njit(cache=True, nogil=True, inline="always")
def to_world(R: np.ndarray, v: np.ndarray) -> np.ndarray:
    """R v."""
    out = np.empty(3)
    for i in range(3):
        out[i] = R[i, 0] * v[0] + R[i, 1] * v[1] + R[i, 2] * v[2]
    return out


@njit(cache=True, nogil=True, inline="always")
def norm3(v: np.ndarray) -> float:
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


@njit(cache=True, nogil=True, inline="always")
def sign(x: float) -> float:
    return 1.0 if x >= 0.0 else -1.0
