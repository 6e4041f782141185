"""Which link capsules of an arm are kept apart from each other: the self-collision pairs.

A pair of capsules gets self-collision rows in the QP (:mod:`swqp.qp.self_collision`)
unless

* both are fixed to the same rigid body (the same moving joint: they never move
  relative to each other);
* their bodies are *adjacent*: one body's joint is the parent of the other's, so the
  joint between them is where they touch (their capsules overlap there);
* both are on the fixed base;
* an SRDF disables the pair of their links (``<disable_collisions link1 link2>``,
  MoveIt's "adjacent", "never" and "default" pairs);
* they are closer than the self clearance at the nominal posture: capsules are larger
  than the links they contain, and a pair in contact at rest would block the arm from
  its first tick.

The same rule serves every robot model, so the MuJoCo Panda and the URDF Panda have
the same pairs.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from swqp.errors import RobotModelError
from swqp.geometry._distance import segment_pairs_closest
from swqp.robots.base import Capsule


def read_srdf_disabled(path: str | Path) -> frozenset[frozenset[str]]:
    """The link pairs an SRDF file disables (``<disable_collisions link1= link2=>``).

    Raises:
        RobotModelError: the file is missing or is not XML.
    """
    file = Path(path)
    try:
        root = ET.parse(file).getroot()
    except (OSError, ET.ParseError) as exc:
        raise RobotModelError(f"could not read the SRDF {file}: {exc}") from exc
    pairs = set()
    for item in root.iter("disable_collisions"):
        a, b = item.get("link1"), item.get("link2")
        if a and b:
            pairs.add(frozenset((a, b)))
    return frozenset(pairs)


def capsule_pair_distances(
    segments: tuple[np.ndarray, np.ndarray], radii: np.ndarray, pairs: np.ndarray
) -> np.ndarray:
    """(p,) surface-to-surface distance of each capsule pair (p, 2), m (< 0: overlap)."""
    p0, p1 = segments
    a, b = pairs[:, 0], pairs[:, 1]
    e, f = p1[a] - p0[a], p1[b] - p0[b]
    s, t = segment_pairs_closest(p0[a], e, p0[b], f)
    gap = p0[a] + s[:, None] * e - p0[b] - t[:, None] * f
    return np.linalg.norm(gap, axis=1) - radii[a] - radii[b]


def self_collision_pairs(
    capsules: Sequence[Capsule],
    movers: np.ndarray,
    parent_mover: Mapping[int, int],
    movable: np.ndarray,
    segments: tuple[np.ndarray, np.ndarray],
    clearance_m: float,
    disabled: frozenset[frozenset[str]] = frozenset(),
) -> np.ndarray:
    """The capsule pairs kept apart (module docstring), as a (p, 2) int array, i < j.

    Args:
        capsules: the robot's capsules (their ``body`` names the link, for the SRDF).
        movers: (c,) an id of the rigid body that moves each capsule (its joint).
        parent_mover: the id of each mover's parent mover (the base's may be absent).
        movable: (c,) False for capsules on the fixed base.
        segments: world end points (c, 3), (c, 3) at the nominal posture.
        clearance_m: pairs closer than this at the nominal posture are left out, m.
        disabled: link-name pairs to leave out (:func:`read_srdf_disabled`).
    """
    count = len(capsules)
    candidates = []
    for i in range(count):
        for j in range(i + 1, count):
            mi, mj = int(movers[i]), int(movers[j])
            if mi == mj or not (movable[i] or movable[j]):
                continue
            if parent_mover.get(mi) == mj or parent_mover.get(mj) == mi:
                continue
            if frozenset((capsules[i].body, capsules[j].body)) in disabled:
                continue
            candidates.append((i, j))
    pairs = np.array(candidates, dtype=int).reshape(-1, 2)
    if pairs.shape[0] == 0:
        return pairs
    radii = np.array([c.radius for c in capsules])
    clear = capsule_pair_distances(segments, radii, pairs) >= clearance_m
    return pairs[clear]
