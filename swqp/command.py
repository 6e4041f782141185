"""What a control tick returns: the :class:`Command` and the flags of its conditions."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# The flags of a tick. ``Command.status`` joins every flag of the tick with "+",
# most severe first (``"ok"`` when there is none), so that no condition hides another.
FLAG_INTERNAL_ERROR = "internal_error"
STATUS_FALLBACK = "solver_failure"
STATUS_SLACK = "distance_slack"
FLAG_CLEARANCE_BREACH = "clearance_breach"
STATUS_JOINT_RECOVERY = "joint_limit_recovery"
STATUS_UNREACHABLE = "unreachable"
STATUS_STAGNATION = "stagnation"
FLAG_SIDES_TURNED = "sides_turned"
STATUS_GOAL = "goal_reached"
STATUS_OK = "ok"
# the global guide's (swqp.guide): a plan failed, asked, found; a path followed
FLAG_GUIDE_FAILED = "guide_failed"
FLAG_GUIDE_ASKED = "guide_asked"
FLAG_GUIDE_FOUND = "guide_found"
FLAG_GUIDED = "guided"
#: a link is reported in breach (``clearance_breach``) when it is this much inside the
#: link clearance, m
BREACH_TOLERANCE_M = 1e-4
#: every flag, most severe first
SEVERITY = (
    FLAG_INTERNAL_ERROR,
    STATUS_FALLBACK,
    STATUS_SLACK,
    FLAG_CLEARANCE_BREACH,
    STATUS_JOINT_RECOVERY,
    STATUS_UNREACHABLE,
    STATUS_STAGNATION,
    FLAG_SIDES_TURNED,
    FLAG_GUIDE_FAILED,
    FLAG_GUIDE_ASKED,
    FLAG_GUIDE_FOUND,
    STATUS_GOAL,
    FLAG_GUIDED,
)
_RANK = {flag: i for i, flag in enumerate(SEVERITY)}


def by_severity(flags: set[str]) -> tuple[str, ...]:
    """The flags, most severe first (:data:`SEVERITY`)."""
    return tuple(sorted(flags, key=_RANK.__getitem__))


@dataclass(frozen=True)
class Command:
    """What :meth:`Controller.step` returns.

    Attributes:
        qdot: (nv,) joint velocity command, rad/s: finite, inside every joint
            limit, within ``a_max * dt`` of the previous command, and meeting every
            distance damper unless the flags say otherwise.
        ee_velocity: (3,) the end-effector velocity target of the tick, m/s.
        world: the star world of this tick (``"starworld"`` mode), else ``None``.
        obstacles: the sets the tick avoided: proxies, or inflated obstacles.
        status: every flag of the tick joined by ``"+"``, most severe first, or
            ``"ok"``; test one with ``"distance_slack" in cmd.flags``.
        flags: the conditions of the tick, most severe first (:data:`SEVERITY`):
            ``"internal_error"`` (an unexpected error in the tick, see
            :attr:`swqp.Controller.last_error`; the arm brakes), ``"solver_failure"``
            (no QP answer: the arm brakes within the limits), ``"distance_slack"``
            (the distance rows could not all be met: an obstacle approaches faster
            than the arm can yield; a link inside its safety distance still keeps its
            distance if the limits allow), ``"clearance_breach"`` (a link is closer
            than ``link_clearance_m`` to a real obstacle), ``"joint_limit_recovery"``
            (a joint is inside its margin band, or had to brake harder than its
            limits allowed), ``"unreachable"`` (the goal is beyond the arm's reach or
            inside an obstacle: the arm settles), ``"stagnation"`` (no progress to
            the goal; after ``settle_after_s`` the arm settles), ``"sides_turned"``
            (stagnation recovery turned the star world's circumvention sides),
            ``"guide_failed"``, ``"guide_asked"``, ``"guide_found"`` (a plan of the
            global guide failed, was asked, arrived: :mod:`swqp.guide`),
            ``"goal_reached"``, ``"guided"`` (a guide's path is followed).
        timings: seconds per stage: ``"starworld"``, ``"modulation"``,
            ``"qp_build"``, ``"qp_solve"``, ``"total"``.
        min_distance: smallest capsule-to-set distance among the QP's rows, m
            (``inf`` when no pair is within the influence distance).
        clearance: smallest distance from a link capsule to a real (uninflated)
            obstacle, m, when it is below ``link_clearance_m + influence_distance_m``
            (else ``inf``).
        slack: largest slack of a distance row, m/s (0 when every row is met).
        active_pairs: number of distance rows in the QP.
    """

    qdot: np.ndarray
    ee_velocity: np.ndarray
    world: object | None
    obstacles: tuple
    status: str
    flags: tuple[str, ...]
    timings: dict[str, float]
    min_distance: float
    clearance: float
    slack: float
    active_pairs: int
