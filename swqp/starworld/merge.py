"""Whether two proxies intersect (Algorithm 2, step 4: intersecting proxies are merged).

Each proxy is a union of polytope pieces whose first faces are the shared symmetric
direction set (an exact proxy: the outer polytope of its grown obstacle on those
directions, a superset of it). Two pieces are disjoint when a shared direction
separates them, ``b_p[d] + b_q[opposite(d)] < 0``, or their bounding balls do
(:func:`swqp.starworld._kernels.unseparated_pieces`); the pairs that no shared direction
separates are decided exactly: the distance between the two polytopes, a small QP
(DAQP), is positive. Using an outer polytope for an exact proxy can only report an
intersection that is not there, never miss one: the star world stays disjoint.
"""

from __future__ import annotations

import daqp
import numpy as np

from swqp._validation import plain
from swqp.geometry.table import embed_point
from swqp.starworld._kernels import unseparated_pieces
from swqp.starworld.hull import Proxy

#: two pieces closer than this are taken to intersect, m
TOUCH_M = 1e-9
#: regularisation of the distance QP (it is only positive semidefinite)
_REGULARISATION = 1e-10


def pieces_of(
    proxy: Proxy, directions: np.ndarray, support: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """(P, F, 3) faces and (P, F) offsets of ``proxy``'s pieces; an exact proxy's is the
    outer polytope of its grown obstacle on ``directions`` (``support``: (D,) values)."""
    if proxy.pieces is not None:
        return proxy.pieces
    return directions[None, :, :], support[None, :]


def polytope_distance_positive(
    A1: np.ndarray, b1: np.ndarray, A2: np.ndarray, b2: np.ndarray
) -> bool:
    """Whether {A1 y <= b1} and {A2 z <= b2} are more than :data:`TOUCH_M` apart."""
    H = np.zeros((6, 6))
    H[:3, :3] = H[3:, 3:] = np.eye(3) * (1.0 + _REGULARISATION)
    H[:3, 3:] = H[3:, :3] = -np.eye(3)
    G = np.zeros((A1.shape[0] + A2.shape[0], 6))
    G[: A1.shape[0], :3] = A1
    G[A1.shape[0] :, 3:] = A2
    upper = np.concatenate([b1, b2])
    lower = np.full(upper.shape, -1e30)
    sense = np.zeros(upper.shape[0], dtype=np.int32)
    x, _, exitflag, _ = daqp.solve(H, np.zeros(6), G, upper, lower, sense)
    if exitflag < 0:  # no solution: one of the polytopes is empty (cannot happen here)
        return False
    return float(np.linalg.norm(x[:3] - x[3:])) > TOUCH_M


def proxies_intersect(
    a: Proxy,
    b: Proxy,
    directions: np.ndarray,
    opposite: np.ndarray,
    support_a: np.ndarray,
    support_b: np.ndarray,
) -> bool:
    """Whether the proxies ``a`` and ``b`` intersect (module docstring).

    ``support_a``, ``support_b``: (D,) the grown obstacle's support values for an exact
    proxy (ignored for a hull).
    """
    (ca, ra), (cb, rb) = a.bounding_ball(), b.bounding_ball()
    if float(np.linalg.norm(np.asarray(ca) - np.asarray(cb))) > ra + rb:
        return False
    Aa, ba = pieces_of(a, directions, support_a)
    Ab, bb = pieces_of(b, directions, support_b)
    (pa, ra_), (pb, rb_) = _balls(a), _balls(b)
    # stored pieces are read-only: the kernel is loaded for writable arrays
    first, second = unseparated_pieces(
        plain(ba), plain(pa), plain(ra_), plain(bb), plain(pb), plain(rb_), opposite, TOUCH_M
    )
    for i, j in zip(first.tolist(), second.tolist(), strict=True):
        if not polytope_distance_positive(Aa[i], ba[i], Ab[j], bb[j]):
            return True
    return False


def _balls(proxy: Proxy) -> tuple[np.ndarray, np.ndarray]:
    """(P, 3) centres and (P,) radii of balls holding each piece (the proxy's own ball for
    an exact proxy)."""
    if proxy.piece_balls is not None:
        return proxy.piece_balls
    center, radius = proxy.bounding_ball()
    return embed_point(np.asarray(center))[None, :], np.array([radius])
