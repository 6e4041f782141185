"""Peer methods: other papers' reactive controllers written on swqp's robot model, so that
a campaign can run them on the same seeds as swqp (docs/campaigns.md).

* :mod:`~swqp.peers.neo` -- NEO (Haviland & Corke 2021): a reactive QP with velocity
  dampers, manipulability and slack on the end-effector velocity.
"""

from swqp.peers.manipulability import manipulability_jacobian
from swqp.peers.neo import (
    NeoController,
    NeoParams,
    NeoProblem,
    NeoStep,
    neo_problem,
    solve_neo,
)

__all__ = [
    "manipulability_jacobian",
    "neo_problem",
    "NeoController",
    "NeoParams",
    "NeoProblem",
    "NeoStep",
    "solve_neo",
]
