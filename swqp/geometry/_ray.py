r"""Where a ray leaves a (grown) shape, compiled: the radial function of Huber's :math:`\Gamma`.

* :func:`ray_exit`: where the ray from a point inside leaves the shape, by Newton's
  method on the convex :math:`t \mapsto d(o + t u)` from beyond the root;
* :func:`gamma_normal`: :math:`\Gamma` of a shape seen from its centre, and the normal.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from swqp.geometry._distance import point_distance
from swqp.geometry._kinds import BOX, CYLINDER, ELLIPSOID, POLYTOPE, SPHERE, norm3, to_body
from swqp.geometry._support import support_value

_RAY_STEPS = 60


@njit(cache=True, nogil=True)
def _quadratic_exit(a: float, b: float, c: float) -> float:
    """The larger root of a t^2 + 2 b t + c (c <= 0: the origin is inside), or +inf."""
    if a <= 0.0:
        return np.inf
    return (-b + math.sqrt(max(b * b - a * c, 0.0))) / a


@njit(cache=True, nogil=True)
def _slab_exit(z: np.ndarray, w: np.ndarray, half: np.ndarray) -> float:
    """Where z + t w leaves the box |y_i| <= half_i."""
    t = np.inf
    for i in range(3):
        if w[i] > 0.0:
            t = min(t, (half[i] - z[i]) / w[i])
        elif w[i] < 0.0:
            t = min(t, (-half[i] - z[i]) / w[i])
    return t


@njit(cache=True, nogil=True)
def _outer_exit(
    kind: int, s: np.ndarray, faces: np.ndarray, margin: float, z: np.ndarray, w: np.ndarray
) -> tuple[float, bool]:
    """In the body frame, where z + t w leaves a shape holding the grown one, and whether
    that is the grown shape itself (closed form: a sphere, or any kind but the capsule
    and the grown ellipsoid without growth). +inf when no such shape is known."""
    if kind == SPHERE:
        r = s[0] + margin
        return _quadratic_exit(w @ w, z @ w, z @ z - r * r), True
    if kind == BOX:
        return _slab_exit(z, w, s + margin), margin == 0.0
    if kind == CYLINDER:
        r = s[0] + margin
        a = w[0] * w[0] + w[1] * w[1]
        radial = _quadratic_exit(a, z[0] * w[0] + z[1] * w[1], z[0] * z[0] + z[1] * z[1] - r * r)
        h = s[1] + margin
        cap = (h - z[2]) / w[2] if w[2] > 0.0 else (-h - z[2]) / w[2] if w[2] < 0.0 else np.inf
        return min(radial, cap), margin == 0.0
    if kind == ELLIPSOID and margin == 0.0:
        a = b = c = 0.0
        for i in range(3):
            k = 1.0 / (s[i] * s[i])
            a += k * w[i] * w[i]
            b += k * z[i] * w[i]
            c += k * z[i] * z[i]
        return _quadratic_exit(a, b, c - 1.0), True
    if kind == POLYTOPE:
        t = np.inf
        for f in range(faces.shape[0]):
            aw = faces[f, 0] * w[0] + faces[f, 1] * w[1] + faces[f, 2] * w[2]
            if aw > 0.0:
                az = faces[f, 0] * z[0] + faces[f, 1] * z[1] + faces[f, 2] * z[2]
                t = min(t, (faces[f, 3] + margin - az) / aw)
        return t, margin == 0.0
    return np.inf, False


@njit(cache=True, nogil=True)
def ray_exit(shape: tuple, bound: float, origin: np.ndarray, u: np.ndarray) -> float:
    """t > 0 where ``origin + t u`` (origin (3,) inside, u (3,) unit) leaves the (grown)
    shape, m.

    In closed form where the grown shape has one (:func:`_outer_exit`); otherwise
    g(t) = d(origin + t u) is convex with g(0) < 0, so Newton's method from a t beyond
    the root decreases monotonically to it. The start is the least of ``bound`` (any
    length at least the distance to the far boundary), the support bound h(u) - u.origin
    and the exit of a closed-form shape holding the grown one.
    """
    kind, c, R, s, _, faces, margin = shape
    z = to_body(R, origin - c)
    w = to_body(R, u)
    outer, exact = _outer_exit(kind, s, faces, margin, z, w)
    if exact:
        return max(outer, 0.0)
    h = support_value(shape, u) - (u[0] * origin[0] + u[1] * origin[1] + u[2] * origin[2])
    t = min(bound, h, outer)
    for _ in range(_RAY_STEPS):
        f, n = point_distance(shape, origin + t * u)
        slope = n[0] * u[0] + n[1] * u[1] + n[2] * u[2]
        if f <= 1e-13 or slope <= 0.0:
            break
        t -= f / slope
    return max(t, 0.0)


@njit(cache=True, nogil=True)
def gamma_normal(shape: tuple, bound: float, x: np.ndarray) -> tuple[float, np.ndarray]:
    """Huber's Γ = |x - c| / ρ(u) of the (grown) shape seen from its centre c (ρ the radial
    function along u = (x - c)/|x - c|), and the outward normal (3,) at x (3,); ``bound``
    as for :func:`ray_exit`."""
    c = shape[1]
    rel = x - c
    norm = norm3(rel)
    _, n = point_distance(shape, x)
    if norm <= 0.0:
        return 0.0, n
    u = rel / norm
    rho = ray_exit(shape, bound, c, u)
    return norm / rho, n
