r"""The whole-body QP of one tick as plain values, before it is solved.

The variables are the joint velocities :math:`\dot q` (nv), rad/s:

.. math::

    \min_{\dot q}\ \tfrac12 \dot q^T H \dot q + c^T \dot q
    \quad\text{s.t.}\quad l \le \dot q \le u,\qquad D \dot q \ge r

The box ``l, u`` is every joint limit at once (:mod:`swqp.qp.limits`); the rows
``D, r`` are the velocity dampers between link capsules and obstacles
(:mod:`swqp.qp.distance`). When the rows cannot all be met inside the box (an
obstacle approaches faster than the arm can yield within its acceleration limits),
:func:`swqp.qp.solvers.solve` adds one slack per row, first capped so that a link
inside its safety distance still keeps its distance (``slack_cap``), and only if
even that is impossible without the caps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Objective:
    """Quadratic objective ``1/2 qdot^T H qdot + c^T qdot``.

    Attributes:
        H: (nv, nv) symmetric positive definite.
        c: (nv,).
    """

    H: np.ndarray
    c: np.ndarray

    def __add__(self, other: Objective) -> Objective:
        return Objective(self.H + other.H, self.c + other.c)


@dataclass(frozen=True)
class JointBox:
    """Per-joint box on qdot, rad/s, intersected from every joint limit.

    Attributes:
        lower, upper: (nv,) the box imposed; it always lies within the rate limit
            ``|qdot - qdot_prev| <= a_max dt``.
        pinned: (nv,) True where a position or velocity bound could not be met
            within the rate limit (the joint then brakes as hard as allowed).
        band_depth: (nv,) how far each joint is inside its margin band (closer to a
            limit than ``joint_margin_rad``), rad: > 0 past the lower band edge, < 0
            past the upper one, 0 outside the band. A joint in the band may not move
            deeper; the objective pulls it back out.
    """

    lower: np.ndarray
    upper: np.ndarray
    pinned: np.ndarray
    band_depth: np.ndarray

    @property
    def recovering(self) -> np.ndarray:
        """(nv,) True for the joints inside their margin band."""
        return self.band_depth != 0.0


@dataclass(frozen=True)
class Sidestep:
    r"""How the links near moving sets would leave their paths (:mod:`swqp.qp.distance`).

    Attributes:
        matrix: (m, nv) rows :math:`t^T J_p(w)`: the rate, per unit joint velocity, at
            which each pair's witness moves along t, the tangent of the pair's normal
            pointing away from the set's line of travel.
        speed: (m,) the set's approach speed :math:`n^T v_{obs} > 0`, m/s.
        distance: (m,) the pair's distance, m.
    """

    matrix: np.ndarray
    speed: np.ndarray
    distance: np.ndarray

    @staticmethod
    def join(first: Sidestep | None, second: Sidestep | None) -> Sidestep | None:
        """The rows of both (either may be ``None``)."""
        if first is None or second is None:
            return second if first is None else first
        return Sidestep(
            np.vstack([first.matrix, second.matrix]),
            np.concatenate([first.speed, second.speed]),
            np.concatenate([first.distance, second.distance]),
        )


@dataclass(frozen=True)
class DistanceRows:
    r"""Velocity-damper rows ``D qdot >= r`` of (capsule, set) pairs.

    Attributes:
        matrix: (k, nv) rows :math:`n^T J_p(w)`: the rate of each pair's distance per
            unit joint velocity.
        rhs: (k,) right-hand sides :math:`-\xi (d - d_s)/d_i + n^T v_{obs}`, m/s.
        distance: (k,) current distance of each pair (capsule surface to set), m.
        slack_cap: (k,) the slack a row may take in the first relaxation, m/s: a row
            inside the safety distance then still holds its distance (its rate is
            at least the set's own), a row outside it may at most reach it within the
            tick.
        capsule: (k,) capsule index of each row.
        obstacle: (k,) index of each row's set; ``-1 - b`` for a self-collision row
            against capsule b (:mod:`swqp.qp.self_collision`).
        sidestep: of the rows whose set approaches, the way out of its path;
            ``None`` when no set in the rows moves toward a link.
    """

    matrix: np.ndarray
    rhs: np.ndarray
    distance: np.ndarray
    slack_cap: np.ndarray
    capsule: np.ndarray
    obstacle: np.ndarray
    sidestep: Sidestep | None = None

    @property
    def count(self) -> int:
        return int(self.rhs.shape[0])

    def stacked(self, other: DistanceRows) -> DistanceRows:
        """These rows, then ``other``'s (e.g. the obstacle rows, then the self-collision rows)."""
        if other.count == 0:
            return self
        if self.count == 0:
            return other
        return DistanceRows(
            np.vstack([self.matrix, other.matrix]),
            np.concatenate([self.rhs, other.rhs]),
            np.concatenate([self.distance, other.distance]),
            np.concatenate([self.slack_cap, other.slack_cap]),
            np.concatenate([self.capsule, other.capsule]),
            np.concatenate([self.obstacle, other.obstacle]),
            Sidestep.join(self.sidestep, other.sidestep),
        )

    @staticmethod
    def empty(nv: int) -> DistanceRows:
        """No rows."""
        none = np.zeros(0)
        index = np.zeros(0, dtype=int)
        return DistanceRows(np.zeros((0, nv)), none, none, none, index, index)


@dataclass(frozen=True)
class QpProblem:
    """Everything a back-end needs; inspectable before it is solved.

    Attributes:
        objective: the tick's objective.
        box: the joint box.
        rows: the distance rows.
        slack_weight: linear penalty per m/s of row slack (an exact penalty: no slack
            is used when the rows can be met).
    """

    objective: Objective
    box: JointBox
    rows: DistanceRows
    slack_weight: float

    @property
    def nv(self) -> int:
        return int(self.objective.c.shape[0])

    def residuals(self, qdot: np.ndarray, slack: np.ndarray | None = None) -> tuple[float, float]:
        """Worst violation of the box and of the rows by ``qdot`` (with ``slack``).

        Returns:
            (box violation, rad/s; row violation, m/s), both >= 0.
        """
        box = max(
            0.0,
            float((self.box.lower - qdot).max(initial=0.0)),
            float((qdot - self.box.upper).max(initial=0.0)),
        )
        if self.rows.count == 0:
            return box, 0.0
        lhs = self.rows.matrix @ qdot
        if slack is not None:
            lhs = lhs + slack
        return box, max(0.0, float((self.rows.rhs - lhs).max()))
