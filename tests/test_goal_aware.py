"""Goal-aware inflation: an obstacle whose inflation would hold the goal grows less, so
that the end effector's field can arrive, while the link rows keep the real clearance."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.starworld import StarWorldUpdater

ROOM = 0.02


def _shelf_slot() -> tuple[list, np.ndarray]:
    """A can on a board, the board above 0.14 m higher: the pre-grasp 7 cm above the
    can is within the 0.10 m inflation of both."""
    can = swqp.Cylinder([0.5, 0.0, 0.3], 0.04, 0.05, name="can")
    board = swqp.Box([0.5, 0.0, 0.5], [0.2, 0.3, 0.01], name="board above")
    floor = swqp.Box([0.5, 0.0, 0.24], [0.2, 0.3, 0.01], name="board below")
    return [can, board, floor], np.array([0.5, 0.0, 0.42])


def _real_distances(obstacles: list, point: np.ndarray) -> np.ndarray:
    return np.array([o.signed_distance(point[None])[0] for o in obstacles])


@pytest.mark.parametrize("room", [0.0, ROOM, 0.04])
def test_the_goal_lies_room_outside_every_proxy_and_the_proxies_hold_the_real_shapes(room):
    obstacles, goal = _shelf_slot()
    start = np.array([[0.2, -0.4, 0.35]])
    world = swqp.StarWorld.build(obstacles, robot=start, goal=goal, goal_room_m=room)
    near = _real_distances(obstacles, goal) < 0.10 + room
    assert set(world.goal_reduced) <= set(np.flatnonzero(near).tolist())
    if room >= ROOM:  # at 0 the gap rule (half the 14 cm slot, less 5 mm) is enough
        assert world.goal_reduced and "goal-aware inflation" in world.status
    assert not world.contains(goal[None])[0]
    # the goal is `room` outside the grown shapes (up to the proxies' own rounding)
    margins = 0.10 - world.shrink
    assert np.all(_real_distances(obstacles, goal) - margins >= room - 1e-9)
    for o in obstacles:  # every real obstacle is still inside its proxy
        pts = o.support_point(np.vstack([np.eye(3), -np.eye(3)]))
        assert world.contains(0.999 * pts + 0.001 * o.center).all()


def test_without_goal_room_the_inflation_is_the_margin_or_the_gap_rule():
    obstacles, goal = _shelf_slot()
    start = np.array([[0.2, -0.4, 0.35]])
    on = swqp.StarWorld.build(obstacles, robot=start, goal=goal)
    off = swqp.StarWorld.build(obstacles, robot=start, goal=goal, goal_room_m=None)
    assert off.goal_reduced == () and "goal-aware" not in off.status
    assert np.all(on.shrink >= off.shrink) and np.any(on.shrink > off.shrink)


def test_an_updater_rebuilds_when_the_goal_moves_into_an_inflation():
    obstacles, goal = _shelf_slot()
    start = np.array([[0.2, -0.4, 0.35]])
    updater = StarWorldUpdater(margin=0.10)
    far = np.array([0.1, 0.5, 0.6])
    first = updater.update(obstacles, robot=start, goal=far)
    assert first.goal_reduced == ()
    again = updater.update(obstacles, robot=start, goal=far)
    assert again.goal_reduced == () and updater.world_reuses == 1
    moved = updater.update(obstacles, robot=start, goal=goal)
    assert moved.goal_reduced and not moved.contains(goal[None])[0]


def test_star_world_params_reject_a_bad_goal_room():
    with pytest.raises(swqp.InvalidInputError, match="goal_room_m"):
        swqp.StarWorldParams(goal_room_m=-0.01)
    with pytest.raises(swqp.InvalidInputError, match="goal_room_m"):
        swqp.StarWorldParams(goal_room_m=float("nan"))
