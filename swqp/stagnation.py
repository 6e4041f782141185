"""Progress toward the goal: stagnation watch, settling, and the recovery that turns
the star world's circumvention sides (docs/reliability.md)."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from swqp.command import FLAG_SIDES_TURNED, STATUS_GOAL, STATUS_STAGNATION, STATUS_UNREACHABLE
from swqp.config import ControllerConfig
from swqp.geometry.base import Obstacle

#: successive turns of the circumvention side on stagnation, rad: reverse, then a
#: quarter turn, so that four sides are tried in 3-D
_TURNS = (np.pi, 0.5 * np.pi)
#: a settled arm wakes when an obstacle moved by more than this, m
_WAKE_MOTION_M = 0.01


@dataclass
class Stagnation:
    """No progress toward the goal: the distance fell by less than ``progress_m`` in the window.

    ``history`` holds the (time, distance) samples of the window that are larger
    than every later one (a monotonic queue), so its first entry is the window's
    largest distance without a scan of the window per tick.
    """

    window_s: float
    progress_m: float
    history: deque = field(default_factory=deque)
    clock: float = 0.0

    def update(self, distance: float, dt: float) -> bool:
        self.clock += dt
        history = self.history
        while history and history[-1][1] <= distance:
            history.pop()
        history.append((self.clock, distance))
        while self.clock - history[0][0] > self.window_s:
            history.popleft()
        if self.clock < self.window_s:
            return False
        return history[0][1] - distance < self.progress_m


@dataclass
class Settling:
    """When the arm gives up on its goal, and how far its targets have faded.

    ``factor`` multiplies every task's target (the end-effector velocity, the posture
    and orientation gains, the body repulsion): 1 in normal motion, fading to 0 over
    ``settle_time_s`` while the goal is unreachable or a stagnation has lasted
    ``settle_after_s``, and back to 1 once that ends. A lasting stagnation is
    latched with the goal and the obstacle centres of its moment; it ends when the
    goal moves by more than the goal tolerance or an obstacle by more than 1 cm.
    """

    factor: float = 1.0
    stagnant_s: float = 0.0
    latched_goal: np.ndarray | None = None
    latched_centers: list[np.ndarray] = field(default_factory=list)

    def latch(self, goal: np.ndarray, obstacles: list[Obstacle]) -> None:
        self.latched_goal = goal.copy()
        self.latched_centers = [o.center for o in obstacles]

    def released(self, goal: np.ndarray, obstacles: list[Obstacle], tolerance_m: float) -> bool:
        """Whether the goal or the obstacles changed since the latch."""
        if self.latched_goal is None:
            return False
        if np.linalg.norm(goal - self.latched_goal) > tolerance_m:
            return True
        if len(obstacles) != len(self.latched_centers):
            return True
        return any(
            np.linalg.norm(o.center - c) > _WAKE_MOTION_M
            for o, c in zip(obstacles, self.latched_centers, strict=True)
        )

    def fade(self, settle: bool, dt: float, settle_time_s: float) -> float:
        step = dt / settle_time_s
        self.factor = max(self.factor - step, 0.0) if settle else min(self.factor + step, 1.0)
        return self.factor


class GoalProgress:
    """One motion toward one goal: its stagnation watch, settling and recovery turns.

    A new motion starts when the goal moves by more than ``goal_tolerance_m``
    (:meth:`toward`); it keeps the settling factor, so that the targets do not jump.

    Attributes:
        goal: (3,) the goal of the motion, m (``None`` before the first tick).
        stagnation, settling: the :class:`Stagnation` watch and the :class:`Settling`.
        turns: circumvention turns so far; since_turn: time since the last, s.
        links_on_members: whether the link rows moved from the proxies to the inflated
            obstacles (from the first stagnation on, see :meth:`update`).
    """

    def __init__(self, config: ControllerConfig, factor: float = 1.0) -> None:
        self.config = config
        self.stagnation = Stagnation(config.stagnation_time_s, config.stagnation_progress_m)
        self.settling = Settling(factor=factor)
        self.goal: np.ndarray | None = None
        self.turns = 0
        self.since_turn = np.inf
        self.links_on_members = False

    def toward(self, goal: np.ndarray) -> GoalProgress:
        """This motion, or a new one when the goal moved."""
        if self.goal is None:
            self.goal = goal.copy()
            return self
        if np.linalg.norm(goal - self.goal) <= self.config.goal_tolerance_m:
            return self
        fresh = GoalProgress(self.config, self.settling.factor)
        fresh.goal = goal.copy()
        return fresh

    def settle(
        self,
        goal: np.ndarray,
        obstacles: list[Obstacle],
        unreachable: bool,
        dt: float,
        flags: set,
    ) -> float:
        """The factor of every task's target this tick (:class:`Settling`)."""
        cfg = self.config
        settling = self.settling
        if settling.released(goal, obstacles, cfg.goal_tolerance_m):
            settling.latched_goal = None
            settling.stagnant_s = 0.0
        if unreachable:
            flags.add(STATUS_UNREACHABLE)
        settle = unreachable or settling.latched_goal is not None
        return settling.fade(settle, dt, cfg.settle_time_s)

    def update(
        self,
        flags: set,
        goal: np.ndarray,
        x: np.ndarray,
        dt: float,
        obstacles: tuple[Obstacle, ...],
        updater: object | None,
        to_go_m: float | None = None,
        turn_rad: float | None = None,
    ) -> None:
        """Goal reached, stagnation (with its recovery through the star world's
        ``updater``, ``None`` in raw mode, and, when it lasts, settling). The watch
        measures ``to_go_m`` when given (a guide's path: the distance along it), else
        the straight distance to the goal. ``turn_rad``: for a pose goal, the angle
        between the tool's rotation and the goal's (``goal_tolerance_rad``)."""
        cfg = self.config
        d = goal - x
        distance_to_goal = math.sqrt(float(d @ d))
        settling = self.settling
        self.since_turn += dt
        if distance_to_goal <= cfg.goal_tolerance_m:
            if turn_rad is None or turn_rad <= cfg.goal_tolerance_rad:
                flags.add(STATUS_GOAL)
            settling.stagnant_s = 0.0
            return
        watched = distance_to_goal if to_go_m is None else to_go_m
        if not self.stagnation.update(watched, dt):
            settling.stagnant_s = 0.0
            return
        flags.add(STATUS_STAGNATION)
        settling.stagnant_s += dt
        if settling.latched_goal is not None or STATUS_UNREACHABLE in flags:
            return
        if cfg.settle_after_s is not None and settling.stagnant_s >= cfg.settle_after_s:
            settling.latch(goal, list(obstacles))
            return
        if self._recover(d, updater):
            flags.add(FLAG_SIDES_TURNED)

    def _recover(self, axis: np.ndarray, updater: object | None) -> bool:
        """Deadlock recovery: go around the clusters on another side.

        At the first stagnation, then at most once per two stagnation windows (the
        way around the other side may lead away from the goal for a while). The
        first stagnation also moves the link rows from the proxies to the inflated
        obstacles for the rest of the motion: a link resting on a proxy may then
        slide into the gap the reshaping filled, still ``link_clearance_m`` from every
        real obstacle; and the body repulsion becomes
        ``stagnation_body_repulsion_weight``, which pushes pinned links off their
        rows in the end effector's null space. Returns True when sides were turned
        (the world is then to be rebuilt on the next tick).
        """
        cfg = self.config
        if updater is None or not cfg.stagnation_recovery:
            return False
        self.links_on_members = True
        if self.since_turn < 2.0 * cfg.stagnation_time_s:
            return False
        if not updater.turn_sides(axis, _TURNS[self.turns % len(_TURNS)]):  # type: ignore[attr-defined]
            return False
        self.turns += 1
        self.since_turn = 0.0
        return True
