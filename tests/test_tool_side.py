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


# ------------------------------------------------------ stagnation recovery
def test_turn_sides_sends_the_robot_around_the_other_side() -> None:
    updater = swqp.StarWorldUpdater(margin=M)
    tool = np.array([0.0, 0.0, 0.2])
    before = updater.update(_cluster("sphere"), robot=EE, goal=GOAL, tool=tool)
    z_before = before.proxies[0].reference_point[2] - EE[2]
    assert updater.turn_sides(GOAL - EE, np.pi) == 1
    after = updater.update(_cluster("sphere"), robot=EE, goal=GOAL, tool=tool)
    z_after = after.proxies[0].reference_point[2] - EE[2]
    assert z_before < -0.01 < 0.01 < z_after
    # and the new side is kept on the next ticks (temporal coherence)
    again = updater.update(_cluster("sphere"), robot=EE, goal=GOAL, tool=tool)
    assert np.allclose(again.proxies[0].reference_point, after.proxies[0].reference_point)


def test_quarter_turn_is_perpendicular() -> None:
    updater = swqp.StarWorldUpdater(margin=M)
    updater.update(_cluster("box"), robot=EE, goal=GOAL, tool=[0.0, 0.0, 0.2])
    (side,) = [m.side for m in updater.world.memory.values()]
    updater.turn_sides(GOAL - EE, 0.5 * np.pi)
    (turned,) = [m.side for m in updater._memory.values()]
    assert abs(float(side @ turned)) < 1e-9
    assert np.isclose(np.linalg.norm(turned), 1.0)


def test_a_stalled_controller_turns_the_sides_once_per_two_windows() -> None:
    """The arm is held still (q never integrated): stagnation, then one turn per 2 windows."""
    from swqp.command import FLAG_SIDES_TURNED  # noqa: PLC0415

    panda = swqp.Panda()
    cfg = swqp.ControllerConfig(stagnation_time_s=0.5)
    ctrl = swqp.Controller(panda, mode="starworld", config=cfg)
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    goal = x + np.array([0.0, 0.5, 0.0])
    mid = x + np.array([0.0, 0.25, 0.0])
    offsets = ([0.0, -0.04, 0.0], [0.0, 0.04, 0.0])
    cluster = [swqp.Sphere(mid + d, 0.05) for d in offsets]
    turned_at, refs = [], []
    for k in range(250):  # 2.5 s at 100 Hz
        cmd = ctrl.step(q, goal, cluster, 0.01)
        assert np.all(np.isfinite(cmd.qdot))
        if FLAG_SIDES_TURNED in cmd.flags:
            turned_at.append(k)
            assert "stagnation" in cmd.flags
        refs.append(cmd.world.proxies[0].reference_point - mid)
    # first stagnation after one window (0.5 s), then every 2 windows (1 s)
    assert turned_at == [49, 149, 249]
    # the reversal put the kernel on the other side of the robot-goal axis
    lateral = [r - (r @ [0.0, 1.0, 0.0]) * np.array([0.0, 1.0, 0.0]) for r in refs]
    assert float(lateral[40] @ lateral[60]) < 0.0
    # the quarter turn after it, perpendicular
    assert abs(float(lateral[140] @ lateral[160])) < 0.2 * float(
        np.linalg.norm(lateral[140]) * np.linalg.norm(lateral[160])
    )
