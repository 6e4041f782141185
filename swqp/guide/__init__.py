"""A global guide for the reactive controller: joint paths through the static obstacles,
planned with OMPL in a worker process and followed by the tick (docs/design.md §9).

Turned on with ``ControllerConfig(guide="ompl")``; needs the extra ``swqp[guide]``.
"""

from swqp.guide.guide import (
    FLAG_GUIDE_ASKED,
    FLAG_GUIDE_FAILED,
    FLAG_GUIDE_FOUND,
    FLAG_GUIDED,
    GUIDES,
    Guide,
    Steering,
    check_available,
)
from swqp.guide.planning import Plan, PlanRequest, plan

__all__ = [
    "FLAG_GUIDED",
    "FLAG_GUIDE_ASKED",
    "FLAG_GUIDE_FAILED",
    "FLAG_GUIDE_FOUND",
    "GUIDES",
    "Guide",
    "Plan",
    "PlanRequest",
    "Steering",
    "check_available",
    "plan",
]
