r"""Admissible kernel of a cluster: side, candidates, certificates, score (Algorithm 2).

A kernel point k is admissible for a cluster when no excluded point :math:`\bar x`
(robot points, goal) lies in :math:`\mathrm{CH}(O_i \cup \{k\})` for a member
:math:`O_i` with :math:`\bar x \notin O_i`: k must avoid every *shadow*
:math:`\bar x + \mathrm{cone}(\bar x - O_i)`. The kernel is a small ball B(k, ρ)
(its points K a simplex inscribed in it), certified by a separating direction per
shadow (:func:`swqp.starworld._kernels.shadow_certificates`). The search, for every
cluster alike (any shapes):

1. **side**: the kernel goes to the side of the robot-goal axis where the cluster
   reaches farther (so the end effector takes the short way round), biased by the
   tool: the score of side s is ``reach(s) - s . tool`` (the hand then trails outside
   the cluster); a remembered side is kept (temporal coherence);
2. **memory**: a remembered kernel centre that is still admissible is kept;
3. **candidates**: the deepest common point of the members, the middle of each
   pairwise overlap, the members' centres, and points pushed from the common point
   and the centres toward the side;
4. **score** (lower is better): the hull growth (how far the kernel ball sticks out of
   the members), a penalty near the robot-goal segment (near-equilibria of the field),
   a penalty on the wrong side; the winner must have a certified ball of radius at
   least ``min_kernel_radius_m``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from swqp.geometry.table import ShapeTable
from swqp.starworld._kernels import search_kernel, shadow_certificates

#: candidates pushed from the common point toward the side, in cluster radii
PUSHES = np.array([0.25, 0.5, 0.75])
#: side directions about the robot-goal axis in 3-D
RING = 8
#: the deepest-common-point iteration's steps
DEEPEST_STEPS = 12
_NO_PERPS = np.zeros((0, 3))
_ZERO3 = np.zeros(3)


def regular_simplex(dim: int) -> np.ndarray:
    """(n+1, 3) vertices of a regular simplex centred at 0 on the unit sphere (z = 0 in 2-D)."""
    if dim == 2:
        ang = np.pi / 2 + 2 * np.pi * np.arange(3) / 3
        return np.stack([np.cos(ang), np.sin(ang), np.zeros(3)], axis=1)
    return np.array(
        [[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]]
    ) / np.sqrt(3.0)


SIMPLEX = {n: regular_simplex(n) for n in (2, 3)}


@dataclass
class Kernel:
    """A certified kernel of a cluster.

    Attributes:
        center: (3,) centre k, m; radius: ρ, m.
        separators: (P, q, 3) per member and excluded point the separating face
            (``-u`` of the certificate); rows of invalid pairs are arbitrary.
        valid: (P, q) the pairs that are constrained (the point is outside the member).
        side: (3,) the circumvention side the kernel is on (zeros: none).
    """

    center: np.ndarray
    radius: float
    separators: np.ndarray
    valid: np.ndarray
    side: np.ndarray

    def points(self, dim: int) -> np.ndarray:
        """(n+1, n) kernel points: a regular simplex inscribed in B(k, ρ)."""
        return (self.center + max(self.radius, 1e-9) * SIMPLEX[dim])[:, :dim]


@dataclass(frozen=True)
class Memory:
    """What the updater remembers of a cluster between builds.

    Attributes:
        center: (3,) previous kernel centre, m, or ``None`` after the side was turned.
        side: (3,) the side the kernel sat on, or zeros.
    """

    center: np.ndarray | None
    side: np.ndarray


@dataclass
class Search:
    """The build's shared data for kernel searches.

    Attributes:
        table: the scene's shapes grown by their (reduced) inflations.
        support: (N, D) their support values on the shared directions.
        directions: (D, 3) the shared directions.
        excluded: (q, 3) excluded points (robot points, then the goal).
        distance, normal: (N, q) signed distances and (N, q, 3) outward normals of each
            excluded point to each shape.
        origin, axis: the robot-goal segment's start and unit direction (``None``
            without one); length: its length, m.
        perps: (s, 3) the side directions about the axis.
        tool: (3,) the tool vector, or ``None``.
        dim: 2 or 3.
    """

    table: ShapeTable
    support: np.ndarray
    directions: np.ndarray
    excluded: np.ndarray
    distance: np.ndarray
    normal: np.ndarray
    origin: np.ndarray | None
    axis: np.ndarray | None
    length: float
    perps: np.ndarray
    tool: np.ndarray | None
    dim: int


_RING_COS = np.cos(2.0 * np.pi * np.arange(RING) / RING)[:, None]
_RING_SIN = np.sin(2.0 * np.pi * np.arange(RING) / RING)[:, None]


def side_directions(axis: np.ndarray, dim: int) -> np.ndarray:
    """(s, 3) unit directions perpendicular to ``axis``: 2 in 2-D, a ring of 8 in 3-D."""
    if dim == 2:
        e = np.array([-axis[1], axis[0], 0.0])
        return np.stack([e, -e])
    x, y, z = (float(v) for v in axis)
    k = int(np.argmin(np.abs(axis)))  # axis x e_k, spelled out (np.cross costs more)
    e1 = (0.0, z, -y) if k == 0 else (-z, 0.0, x) if k == 1 else (y, -x, 0.0)
    n = math.sqrt(e1[0] ** 2 + e1[1] ** 2 + e1[2] ** 2)
    a, b, c = e1[0] / n, e1[1] / n, e1[2] / n
    e2 = np.array([y * c - z * b, z * a - x * c, x * b - y * a])
    return _RING_COS * np.array([a, b, c]) + _RING_SIN * e2


def kept_side(prev: np.ndarray | None, axis: np.ndarray) -> np.ndarray | None:
    """A remembered side made perpendicular to the current axis, or ``None``."""
    if prev is None or not np.linalg.norm(prev) > 0.0:
        return None
    ps = prev - axis * float(prev @ axis)
    norm = float(np.linalg.norm(ps))
    return ps / norm if norm > 1e-9 else None


def cluster_side(s: Search, members: np.ndarray, prev_side: np.ndarray | None) -> np.ndarray:
    """The side of the axis the kernel goes to (module docstring, step 1)."""
    kept = kept_side(prev_side, s.axis)
    if kept is not None:
        return kept
    centroid = s.table.center[members].mean(axis=0)
    foot = s.origin + s.axis * float((centroid - s.origin) @ s.axis)
    reach = s.table.support(members, s.perps).max(axis=0) - s.perps @ foot
    if s.tool is not None:
        reach = reach - s.perps @ s.tool
    return s.perps[int((reach - 1e-9 * np.arange(reach.size)).argmax())]


def member_depth(s: Search, members: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(P, m) signed distances of points to the (grown) members, m."""
    return s.table.point_distance(members, points)[0]


def certify(
    s: Search, members: np.ndarray, candidates: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c,) certified clearances of candidate centres, the certificates (P, q, c, 3) and
    the (P, q) pairs that are constrained."""
    valid = s.distance[members] > 0.0
    clearance, directions = shadow_certificates(
        s.table.arrays, members, s.excluded, -s.normal[members], valid,
        np.ascontiguousarray(candidates), True, 0.0, 0.0,
    )  # fmt: skip
    return clearance, directions, valid


def radii(clearance: np.ndarray, depth: np.ndarray, cap: float) -> np.ndarray:
    """(c,) kernel radii: half the clearance, at most ``cap``, and at most the depth of a
    candidate inside every member (at least a quarter of the cap there)."""
    rho = np.minimum(cap, 0.5 * clearance)
    worst = depth.max(axis=0)
    return np.where(worst < 0.0, np.minimum(rho, np.maximum(-worst, 0.25 * cap)), rho)


def select_kernel(
    s: Search,
    members: np.ndarray,
    memory: Memory | None,
    prev_side: np.ndarray | None,
    restricted: bool,
    params: object,
) -> Kernel | None:
    """The certified kernel of a cluster (module docstring), or ``None`` if none is found.

    ``restricted``: search without a side (minimum hull growth only), the fallback of a
    merge whose unrestricted kernel failed.
    """
    p = params
    cap = p.kernel_radius_m
    side = None
    if s.axis is not None and not restricted:
        side = cluster_side(s, members, prev_side)
    side_vec = side if side is not None else np.zeros(3)
    if memory is not None and memory.center is not None:
        prev = memory.center[None, :]
        clearance, directions, valid = certify(s, members, prev)
        rho = radii(clearance, member_depth(s, members, prev), cap)
        if rho[0] >= p.min_kernel_radius_m:
            return _kernel(prev[0], float(rho[0]), directions[:, :, 0], valid, side_vec)

    has_side = side is not None
    settings = np.array([
        cap, p.min_kernel_radius_m, p.axis_clearance, p.axis_weight, p.side_weight,
        1.0 if has_side else 0.0,
    ])  # fmt: skip
    found, center, rho = search_kernel(
        s.table.arrays, members, s.excluded, -s.normal[members], s.distance[members] > 0.0,
        side_vec, s.perps if has_side else _NO_PERPS,
        s.origin if has_side else _ZERO3, s.axis if has_side else _ZERO3, float(s.length),
        settings, PUSHES, DEEPEST_STEPS,
    )  # fmt: skip
    if not found:
        return None
    directions, valid = certify(s, members, center[None, :])[1:]
    return _kernel(center, float(rho), directions[:, :, 0], valid, side_vec)


def _kernel(
    center: np.ndarray, radius: float, u: np.ndarray, valid: np.ndarray, side: np.ndarray
) -> Kernel:
    return Kernel(center.copy(), radius, -u, valid, side)


def exact_kernel(table: ShapeTable, i: int, cap: float, dim: int) -> Kernel:
    """The kernel ball of an isolated obstacle: at its centre, inside it."""
    depth = -float(table.point_distance(np.array([i]), table.center[i : i + 1])[0][0, 0])
    radius = min(cap, 0.5 * max(depth, 0.0))
    return Kernel(
        table.center[i].copy(), radius, np.zeros((1, 0, 3)), np.zeros((1, 0), bool), np.zeros(3)
    )
