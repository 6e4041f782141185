"""The tool bias of the circumvention side (``StarWorld.build(tool=...)``).

A Panda hand pointing down sticks up about 0.2 m above the tool centre point; an
end effector that passes *under* a cluster drives the hand through it. With a
tool vector the star world puts the kernel on the side away from the tool, so
the modulated flow passes the cluster on the side the tool points to.
"""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.modulation import modulate
from swqp.starworld import StarWorld

EE = np.array([0.5, -0.4, 0.45])
GOAL = np.array([0.5, 0.4, 0.45])
M = 0.1


def _cluster(kind: str) -> list[swqp.Obstacle]:
    """Two overlapping inflated shapes on the EE-goal axis, symmetric about z = 0.45."""
    centers = ([0.5, -0.03, 0.45], [0.5, 0.05, 0.45])
    if kind == "sphere":
        return [swqp.Sphere(c, 0.05).inflated(M) for c in centers]
    return [swqp.Box(c, [0.04, 0.045, 0.04]).inflated(M) for c in centers]


@pytest.mark.parametrize("kind", ["sphere", "box"])
@pytest.mark.parametrize("up", [1.0, -1.0])
def test_kernel_goes_away_from_the_tool(kind: str, up: float) -> None:
    tool = np.array([0.0, 0.0, 0.2 * up])
    world = StarWorld.build(_cluster(kind), robot=EE, goal=GOAL, tool=tool)
    assert len(world.proxies) == 1
    ref = world.proxies[0].reference_point
    # the kernel sits on the side opposite to the tool, clearly off the axis
    assert up * (ref[2] - EE[2]) < -0.01
    # and the flow at the start leaves the axis toward the tool side
    v = modulate(EE + np.array([0.0, 0.05, 0.0]), GOAL, world.proxies).velocity
    assert up * v[2] > 0.0


def test_tool_must_match_the_dimension() -> None:
    with pytest.raises(swqp.InvalidInputError):
        StarWorld.build(_cluster("sphere"), robot=EE, goal=GOAL, tool=[0.0, 0.2])
