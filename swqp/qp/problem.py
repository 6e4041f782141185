"""The whole-body QP as a plain value, before it is solved (DESIGN 3.4).

Variables ``z = [qdot (nv), s]``: joint velocities, rad/s, and one non-negative
slack ``s`` shared by the distance rows. The slack carries an exact (linear)
penalty, so it stays at zero whenever ``qdot = 0`` -- or anything better -- meets
every distance row; it only becomes positive when an obstacle approaches faster
than the arm can get out of its way, and that is reported.

.. math::

    \\min_z \\tfrac12 z^T P z + c^T z
    \\quad\\text{s.t.}\\quad lb \\le z \\le ub,\\quad D z \\ge r
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class JointBounds:
    """Per-joint box on qdot, rad/s, intersected from every joint limit.

    Attributes:
        lower, upper: (nv,) the box actually imposed.
        relaxed: (nv,) True where the acceleration limit had to give way to a
            position or velocity limit (they conflicted).
    """

    lower: np.ndarray
    upper: np.ndarray
    relaxed: np.ndarray


@dataclass(frozen=True)
class DistanceRows:
    """Velocity-damper rows ``D qdot + s >= r`` for (capsule, obstacle) pairs.

    Attributes:
        matrix: (k, nv) rows n^T J_p(w): rate of change of each pair's distance
            per unit joint velocity.
        rhs: (k,) right-hand sides -xi (d - d_s)/d_i + n^T v_obs, m/s.
        distance: (k,) current distance of each pair (capsule surface to set), m.
        capsule: (k,) capsule index of each row.
        obstacle: (k,) obstacle index of each row.
    """

    matrix: np.ndarray
    rhs: np.ndarray
    distance: np.ndarray
    capsule: np.ndarray
    obstacle: np.ndarray

    @property
    def count(self) -> int:
        return int(self.rhs.shape[0])


@dataclass(frozen=True)
class Objective:
    """Quadratic objective ``1/2 qdot^T H qdot + c^T qdot`` over the joint velocities."""

    H: np.ndarray
    c: np.ndarray


@dataclass(frozen=True)
class QpProblem:
    """Everything a back-end needs; inspectable before it is solved."""

    objective: Objective
    bounds: JointBounds
    distances: DistanceRows
    slack_weight: float

    @property
    def nv(self) -> int:
        return int(self.objective.c.shape[0])

    def residuals(self, qdot: np.ndarray, slack: float = 0.0) -> tuple[float, float]:
        """Worst violation of the box and of the distance rows by ``qdot``.

        Returns:
            (box violation, rad/s; distance-row violation, m/s), both >= 0.
        """
        # the methods: np.max(..., initial=) costs ~3 us more per call
        box = max(
            0.0,
            float((self.bounds.lower - qdot).max(initial=0.0)),
            float((qdot - self.bounds.upper).max(initial=0.0)),
        )
        distances = self.distances
        if distances.rhs.shape[0] == 0:
            return box, 0.0
        rows = distances.matrix @ qdot + slack - distances.rhs
        return box, max(0.0, -float(rows.min()))
