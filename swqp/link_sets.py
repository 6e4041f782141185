"""The obstacles of a tick in the forms the stages use, and what the link rows see:
the sets the link capsules keep off, the links' clearance to the real obstacles, and
the points the star world must keep outside its proxies."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from swqp.config import ControllerConfig
from swqp.geometry.base import Obstacle
from swqp.geometry.table import ShapeTable
from swqp.robots.base import RobotModel
from swqp.starworld.hull import Proxy
from swqp.starworld.inflation import goal_reduced_inflation
from swqp.starworld.kernel import SIMPLEX


@dataclass(frozen=True)
class TickScene:
    """The obstacles of a tick in the forms the stages use (kept while they are the same
    objects: a static scene hands the same obstacles every tick).

    Attributes:
        obstacles: the (uninflated) obstacles.
        raw: their shape table (margins 0): clearance, the goal's containment.
        grown: the same grown by the margin (exactly: rounded edges and corners).
        margin_m: the margin, m.
        sets: one exact proxy per obstacle grown by the margin: raw mode's sets, and the
            link rows' sets when they are on the obstacles (made at the first use: the
            star world's link rows go to its proxies; the last tick's sets of the
            unmoved obstacles are kept).
    """

    obstacles: tuple[Obstacle, ...]
    raw: ShapeTable
    grown: ShapeTable
    margin_m: float
    #: (the last tick's sets, the rows that changed since), or None: all made anew
    reuse: tuple[tuple[Proxy, ...], np.ndarray] | None = field(default=None, repr=False)

    @functools.cached_property
    def sets(self) -> tuple[Proxy, ...]:
        if self.reuse is None:
            return tuple(_exact_set(i, o, self.margin_m) for i, o in enumerate(self.obstacles))
        sets = list(self.reuse[0])
        for i in self.reuse[1].tolist():
            sets[i] = _exact_set(i, self.obstacles[i], self.margin_m)
        object.__setattr__(self, "reuse", None)  # the last tick's sets are not held on
        return tuple(sets)


def scene_of(last: TickScene | None, obstacles: list[Obstacle], margin_m: float) -> TickScene:
    """The tick's :class:`TickScene`: ``last`` if the obstacles are the same objects; the
    rows and sets of ``last`` that still hold when they are the same bodies, some moved
    (:meth:`ShapeTable.moved`: a moving obstacle handed anew every tick)."""
    moved = None if last is None else last.raw.moved(last.obstacles, obstacles)
    if moved is None:
        raw = ShapeTable(obstacles)
        return TickScene(tuple(obstacles), raw, raw.with_margin(margin_m), margin_m)
    raw, changed = moved
    if raw is last.raw:
        return last
    made = last.__dict__.get("sets")  # only sets already made are kept: no chain of ticks
    reuse = None if made is None else (made, changed)
    return TickScene(tuple(obstacles), raw, raw.with_margin(margin_m), margin_m, reuse)


def field_scene(
    last: tuple | None, scene: TickScene, target: int | None, margin_m: float
) -> tuple[TickScene, int | None, TickScene]:
    """``(scene, target, the obstacles the end effector's field and the star world
    avoid)``: all but a grasp ``target``; ``last`` while the scene and the target are the
    same."""
    if target is None:
        return scene, None, scene
    if last is not None and last[0] is scene and last[1] == target:
        return last
    rest = [o for i, o in enumerate(scene.obstacles) if i != target]
    return scene, target, scene_of(None, rest, margin_m)


def _exact_set(i: int, obstacle: Obstacle, margin_m: float) -> Proxy:
    """Obstacle ``i`` grown by the margin, as an exact proxy."""
    kernel = obstacle.center + 1e-9 * SIMPLEX[obstacle.dim][:, : obstacle.dim]
    return Proxy.exact(i, obstacle, margin_m, 0.0, kernel)


def goal_sets(last: tuple, scene: TickScene, goal: np.ndarray, config: ControllerConfig) -> tuple:
    """Raw mode's sets with goal-aware inflation (docs/design.md §3.1), as ``(scene,
    key, sets)``: ``last`` while the scene and the goal's room are the same, the
    scene's own sets while no obstacle's inflation comes within ``goal_room_m`` of the
    goal."""
    if config.goal_room_m is None or not scene.obstacles:
        return scene, b"", scene.sets
    room = goal_reduced_inflation(scene.raw, goal, config.margin_m, config.goal_room_m)
    key = room.tobytes()
    if last[0] is scene and last[1] == key:
        return last
    if not room.any():
        return scene, key, scene.sets
    sets = tuple(
        p if room[i] == 0.0 else Proxy.exact(
            i, p.obstacle, config.margin_m - room[i], float(room[i]), p.kernel_points
        )
        for i, p in enumerate(scene.sets)
    )  # fmt: skip
    return scene, key, sets


def link_sets(
    world: object | None,
    sets: tuple,
    scene: TickScene,
    stale: bool,
    config: ControllerConfig,
    links_on_members: bool,
) -> tuple[float, tuple, bool]:
    """(safety distance d_s, the sets of the link rows, whether those are the obstacles
    grown by the margin: ``scene.sets``).

    The rows go to the star world's proxies (``link_constraints == "proxies"``) unless
    the recovery moved them to the obstacles (``links_on_members``), the proxies are
    ``stale`` (built from other obstacles than the tick's) or goal-aware inflation
    reduced a member (the rows keep the real clearance from every obstacle).
    """
    cfg = config
    safety = cfg.link_clearance_m - cfg.margin_m
    # proxies contain their grown members, so either choice keeps the links
    # link_clearance_m from the real obstacles
    on_proxies = (
        world is not None
        and cfg.link_constraints == "proxies"
        and not links_on_members
        and not stale
        # a proxy of a goal-reduced member need not hold it grown by the margin
        and not world.goal_reduced  # type: ignore[attr-defined]
    )
    if not on_proxies:
        return safety, scene.sets, True
    # gap-aware proxies hold their members with the inflation reduced by up to
    # world.shrink: the links must stay that much farther out
    shrink = world.shrink  # type: ignore[attr-defined]
    return safety + (float(shrink.max()) if shrink.size else 0.0), sets, False


def link_clearance(
    robot: RobotModel,
    movable: np.ndarray,
    segments: tuple[np.ndarray, np.ndarray],
    scene: TickScene,
    config: ControllerConfig,
) -> float:
    """Smallest distance from a ``movable`` link capsule to a real obstacle within reach,
    m (else inf)."""
    if not scene.obstacles:
        return math.inf
    idx = movable
    p0, p1 = segments
    reach = config.link_clearance_m + config.influence_distance_m
    dist = scene.raw.capsule_pairs(p0[idx], p1[idx], robot.capsule_radii[idx], reach)[2]
    return float(dist.min()) if dist.size else math.inf


def excluded_points(
    x: np.ndarray,
    segments: tuple[np.ndarray, np.ndarray],
    scene: TickScene,
    movable: np.ndarray,
) -> np.ndarray:
    """End-effector and link-axis points the star world must keep outside every proxy.

    Axis points already inside a grown obstacle are left out: the links may enter the
    inflation layer (the QP keeps them ``link_clearance_m`` from the real obstacle), and
    such a point cannot be excluded from a set that contains it.
    """
    p0, p1 = segments
    mov = movable
    points = np.concatenate([x[None, :], p0[mov], 0.5 * (p0[mov] + p1[mov]), p1[mov]])
    grown = scene.grown
    if len(grown):
        keep = ~grown.inside(np.arange(len(grown)), points).any(axis=0)
        keep[0] = True
        points = points[keep]
    return points
