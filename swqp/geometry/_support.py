r"""The support function of a (grown) shape, compiled: :math:`h(u) = \max_{y \in O} u \cdot y`
(:func:`support_value`, closed form per kind) and a point attaining it (:func:`support_point`).

A shape is the tuple ``(kind, c, R, s, verts, faces, margin)`` of
:mod:`swqp.geometry._kinds`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp.geometry._kinds import (
    BOX,
    CAPSULE,
    CYLINDER,
    ELLIPSOID,
    SPHERE,
    norm3,
    sign,
    to_body,
    to_world,
)


@njit(cache=True, nogil=True)
def support_point(shape: tuple, u: np.ndarray) -> np.ndarray:
    """(3,) a point of the (grown) shape attaining its support in direction ``u`` (3,)."""
    kind, c, R, s, verts, _, margin = shape
    w = to_body(R, u)
    p = np.zeros(3)
    if kind == SPHERE:
        n = norm3(w)
        if n > 0.0:
            for i in range(3):
                p[i] = s[0] * w[i] / n
    elif kind == BOX:
        for i in range(3):
            p[i] = sign(w[i]) * s[i]
    elif kind == CYLINDER:
        r = math.sqrt(w[0] * w[0] + w[1] * w[1])
        if r > 0.0:
            p[0] = s[0] * w[0] / r
            p[1] = s[0] * w[1] / r
        p[2] = sign(w[2]) * s[1]
    elif kind == CAPSULE:
        n = norm3(w)
        p[2] = sign(w[2]) * s[1]
        if n > 0.0:
            for i in range(3):
                p[i] += s[0] * w[i] / n
    elif kind == ELLIPSOID:
        n = math.sqrt((s[0] * w[0]) ** 2 + (s[1] * w[1]) ** 2 + (s[2] * w[2]) ** 2)
        if n > 0.0:
            for i in range(3):
                p[i] = s[i] * s[i] * w[i] / n
    else:  # POLYTOPE
        best = -np.inf
        for k in range(verts.shape[0]):
            value = verts[k, 0] * w[0] + verts[k, 1] * w[1] + verts[k, 2] * w[2]
            if value > best:
                best = value
                p[0], p[1], p[2] = verts[k, 0], verts[k, 1], verts[k, 2]
    out = to_world(R, p)
    if margin > 0.0:
        n = norm3(u)
        if n > 0.0:
            for i in range(3):
                out[i] += margin * u[i] / n
    for i in range(3):
        out[i] += c[i]
    return out


@njit(cache=True, nogil=True, inline="always")
def support_value(shape: tuple, u: np.ndarray) -> float:
    """The support function h(u) of the (grown) shape, m (u (3,) of any length).

    In closed form per kind in the body frame (w = R^T u), without the support point.
    """
    kind, c, R, s, verts, _, margin = shape
    w0 = R[0, 0] * u[0] + R[1, 0] * u[1] + R[2, 0] * u[2]
    w1 = R[0, 1] * u[0] + R[1, 1] * u[1] + R[2, 1] * u[2]
    w2 = R[0, 2] * u[0] + R[1, 2] * u[1] + R[2, 2] * u[2]
    if kind == SPHERE:
        h = s[0] * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    elif kind == BOX:
        h = s[0] * abs(w0) + s[1] * abs(w1) + s[2] * abs(w2)
    elif kind == CYLINDER:
        h = s[0] * math.sqrt(w0 * w0 + w1 * w1) + s[1] * abs(w2)
    elif kind == CAPSULE:
        h = s[0] * math.sqrt(w0 * w0 + w1 * w1 + w2 * w2) + s[1] * abs(w2)
    elif kind == ELLIPSOID:
        h = math.sqrt((s[0] * w0) ** 2 + (s[1] * w1) ** 2 + (s[2] * w2) ** 2)
    else:  # POLYTOPE
        h = -np.inf
        for k in range(verts.shape[0]):
            h = max(h, verts[k, 0] * w0 + verts[k, 1] * w1 + verts[k, 2] * w2)
    h += c[0] * u[0] + c[1] * u[1] + c[2] * u[2]
    if margin > 0.0:
        h += margin * math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    return h
