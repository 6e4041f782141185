"""The sidestep around an approaching moving obstacle (docs/design.md §5.3).

Without it, an obstacle coming straight at the end effector (or at a link) is a
saddle of the relative flow: the field and the damper rows only ask to move along
its direction of travel, and the arm is pushed ahead of it.
"""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp import Controller, ControllerConfig, Sphere
from swqp.modulation import ModulationParams, modulate
from swqp.qp import distance_rows, pair_distances

DT = 0.01


@pytest.fixture(scope="module")
def panda():
    return swqp.Panda()


def _field(x, sphere, sidestep: float, goal=None) -> np.ndarray:
    goal = np.asarray(x, float) if goal is None else goal
    return modulate(x, goal, [sphere], ModulationParams(sidestep=sidestep)).velocity


@pytest.mark.parametrize("offset", [0.0, 0.03, -0.05])
def test_field_leaves_the_line_of_travel_of_a_head_on_obstacle(offset: float) -> None:
    """x holds its goal, a sphere comes at it along +x: without the sidestep x only
    runs ahead of it along +x; with it, x also moves across the line of travel, away
    from it (toward -y when the line passes at +y), as fast as the gain asks."""
    v = np.array([0.15, 0.0, 0.0])
    sphere = Sphere([-0.35, offset, 0.0], 0.25, velocity=v)
    x = np.zeros(3)
    plough = _field(x, sphere, 0.0)
    side = _field(x, sphere, 1.0)
    lateral = np.linalg.norm(plough[1:])
    if offset == 0.0:  # on the saddle line: along it only
        assert lateral <= 1e-12
    else:  # away from the line, not toward it
        assert np.sign(side[1]) == -np.sign(offset)
    assert np.linalg.norm(side[1:]) > lateral + 0.1
    assert np.all(np.isfinite(side)) and np.linalg.norm(side) <= 0.25 + 0.15 + 1e-9


def test_sidestep_is_tangent_on_the_boundary() -> None:
    """On the moving sphere's surface the velocity relative to it is not inward, with or
    without the sidestep (it adds a tangent part only)."""
    v = np.array([0.0, 0.2, 0.0])
    rng = np.random.default_rng(3)
    for _ in range(200):
        n = rng.normal(size=3)
        n /= np.linalg.norm(n)
        centre = rng.uniform(-0.3, 0.3, 3)
        sphere = Sphere(centre, 0.2, velocity=v)
        x = centre + 0.2 * (1 + 1e-9) * n
        for gain in (1.0, 3.0):
            u = _field(x, sphere, gain, goal=centre + rng.uniform(-0.5, 0.5, 3))
            assert np.all(np.isfinite(u))
            assert n @ (u - v) >= -1e-9


@pytest.mark.parametrize(
    "velocity", [[0.0, 0.0, 0.0], [-0.15, 0.0, 0.0]], ids=["static", "receding"]
)
def test_sidestep_leaves_static_and_receding_obstacles_alone(velocity) -> None:
    sphere = Sphere([-0.35, 0.03, 0.0], 0.25, velocity=velocity)
    for x in ([0.0, 0.0, 0.0], [0.05, 0.1, -0.02]):
        goal = np.array([-0.6, 0.0, 0.0])
        np.testing.assert_array_equal(_field(x, sphere, 0.0, goal), _field(x, sphere, 1.0, goal))


def test_params_reject_a_negative_sidestep() -> None:
    with pytest.raises(swqp.InvalidInputError, match="sidestep"):
        ModulationParams(sidestep=-0.1)
    with pytest.raises(swqp.InvalidInputError, match="sidestep"):
        ControllerConfig(sidestep_gain=float("nan"))


def test_link_sidestep_rows_lead_off_the_line_of_travel(panda) -> None:
    """distance_rows gives sidestep rows for the approaching moving set only; moving the
    joints along a row moves its witness point away from the set's line of travel,
    without changing its distance to first order beyond what the row's tangent gives."""
    q = panda.q_nominal.copy()
    panda.forward(q)
    hand = panda.ee_position().copy()
    v = np.array([0.0, 0.2, 0.0])
    obstacles = [
        Sphere(hand + [0.0, -0.2, 0.04], 0.06, velocity=v),  # coming at the hand
        Sphere(hand + [0.0, 0.25, 0.0], 0.06, velocity=v),  # moving away from it
        Sphere(hand + [0.25, 0.0, -0.1], 0.06),  # static
    ]
    sets = [swqp.Proxy.exact(i, o, 0.0, 0.0, np.zeros((4, 3))) for i, o in enumerate(obstacles)]
    segments = panda.capsule_segments()
    pairs = pair_distances(segments, panda.capsule_radii, panda.capsule_movable, sets, 0.3)
    rows = distance_rows(panda, segments, pairs, sets, 0.02, 0.15, 0.5, DT)
    approaching = (pairs.obstacle == 0) & (pairs.normal @ v > 0.0)
    assert rows.sidestep is not None
    assert len(rows.sidestep.speed) == int(approaching.sum()) > 0
    np.testing.assert_allclose(rows.sidestep.speed, pairs.normal[approaching] @ v)
    np.testing.assert_allclose(rows.sidestep.distance, pairs.distance[approaching])

    def offset_from_line(config, k):
        panda.forward(config)
        p0, p1 = panda.capsule_segments()
        c = pairs.capsule[k]
        w = p0[c] + pairs.t[k] * (p1[c] - p0[c])
        rel = w - obstacles[0].center
        return np.linalg.norm(rel - (rel @ v) * v / (v @ v))

    moved = 0
    for row, k in zip(rows.sidestep.matrix, np.flatnonzero(approaching), strict=True):
        if np.linalg.norm(row) < 1e-9:  # a capsule the joints cannot move sideways
            continue
        dq = 1e-4 * row / np.linalg.norm(row)
        assert offset_from_line(q + dq, k) > offset_from_line(q, k)
        moved += 1
    assert moved > 0
    panda.forward(q)


def _head_on(panda, gain: float, direction) -> tuple[float, float]:
    """A 6 cm ball at 0.25 m/s straight at the holding hand (3 cm above its line): how
    far the hand is pushed along the ball's travel, and the least link clearance, m."""
    q = panda.q_nominal.copy()
    panda.forward(q)
    x0 = panda.ee_position().copy()
    v = 0.25 * np.asarray(direction, float)
    c0 = x0 - 1.8 * v + np.array([0.0, 0.0, 0.03])
    ctrl = Controller(panda, mode="starworld", config=ControllerConfig(sidestep_gain=gain))
    push, clearance = 0.0, np.inf
    for i in range(400):
        ball = Sphere(c0 + v * i * DT, 0.06, velocity=v)
        q = q + ctrl.step(q, x0, [ball], DT).qdot * DT
        panda.forward(q)
        push = max(push, float((panda.ee_position() - x0) @ v / 0.25))
        p0, p1 = panda.capsule_segments()
        gap = ball.segment_distance(p0, p1).distance - panda.capsule_radii
        clearance = min(clearance, float(gap.min()))
    return push, clearance


@pytest.mark.parametrize("direction", [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]], ids=["+y", "-y"])
def test_arm_steps_aside_instead_of_being_pushed(panda, direction) -> None:
    """Closed loop: without the sidestep the hand is ploughed 30 cm or more ahead of the
    ball; with it, the hand steps aside and is back at its goal once the ball passed.
    The link clearance holds either way."""
    cfg = ControllerConfig()
    pushed, clear_plough = _head_on(panda, 0.0, direction)
    aside, clear_side = _head_on(panda, cfg.sidestep_gain, direction)
    assert pushed > 0.15
    assert aside < 0.05
    tol = cfg.constraint_tolerance
    assert min(clear_plough, clear_side) >= cfg.link_clearance_m - tol
