"""The controller's side of the global guide: when to ask for a plan, and how the tick
follows the path that comes back (docs/design.md §9).

A plan is asked on a new goal, when obstacles are added or removed or one that moved
comes to rest, and when the motion stagnates (at most once per ``stagnation_time_s``);
one that found no path is asked again at once, with the next seed, up to
:data:`_RETRIES` times per goal; every failed plan doubles the next one's time budget
(up to four times ``guide_time_s``). The plan is made among the static obstacles: those that
have had no velocity and kept their centre for :data:`_SETTLED_S` (or since the
obstacle list last changed; one that moves is left to the reactive layer), less a grasp
target. It runs in the worker process (:mod:`swqp.guide.worker`); until it arrives the
controller acts reactively as without a guide. While a path is tracked, each tick's
:class:`Steering` moves

* the end effector's attractor to the path's tool position ``guide_lookahead_rad``
  (joint-space arc length) ahead of the arm's nearest waypoint,
* the posture target to that waypoint's configuration (weight ``guide_posture_weight``),
* the tool's rotation target to that waypoint's rotation,

and the stagnation watch measures the distance to go along the path. The star world,
the modulation and the link rows avoid every obstacle as always, moving ones included.
Once the lookahead reaches the path's end, the attractor is the goal itself (ordinary
goal tracking) and the posture stays at the path's goal configuration.
"""

from __future__ import annotations

import math
import pickle
import uuid
from collections import Counter
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swqp.command import FLAG_GUIDE_ASKED, FLAG_GUIDE_FAILED, FLAG_GUIDE_FOUND, FLAG_GUIDED
from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError
from swqp.guide.planning import Plan, PlanRequest
from swqp.guide.worker import UNKNOWN_ROBOT, shared_worker

if TYPE_CHECKING:
    from swqp.geometry.table import ShapeTable
    from swqp.link_sets import TickScene

#: the guides there are (``ControllerConfig.guide``)
GUIDES = ("ompl",)
#: the nearest waypoint is searched this many waypoints ahead of the last
_WINDOW = 40
#: an obstacle that moved counts as static again once it has kept still this long, s
_SETTLED_S = 1.0
#: a plan that found no path is asked again, with the next seed, this often per goal
_RETRIES = 2


def _farther(a: np.ndarray, b: np.ndarray, distance: float) -> bool:
    """Whether the points ``a`` and ``b`` are farther apart than ``distance``."""
    d = a - b
    return float(d @ d) > distance * distance


def check_available(guide: str) -> None:
    """Raise :class:`InvalidInputError` naming the install when ``guide`` cannot run."""
    if guide not in GUIDES:
        raise InvalidInputError(f"ControllerConfig.guide must be one of {GUIDES} or None")
    try:
        import ompl  # noqa: F401, PLC0415
    except ImportError as exc:
        raise InvalidInputError(
            "ControllerConfig(guide='ompl') needs OMPL: pip install 'swqp[guide]'"
        ) from exc


@dataclass(frozen=True)
class Steering:
    """What the path asks of this tick (module docstring).

    Attributes:
        attractor: (3,) the end effector's attractor, m.
        posture: (nv,) the posture target, rad; posture_weight: its weight.
        rotation: (3, 3) the tool's rotation target.
        remaining_m: distance to go along the path, m (for the stagnation watch), or
            ``None`` past the path's end.
    """

    attractor: np.ndarray
    posture: np.ndarray
    posture_weight: float
    rotation: np.ndarray
    remaining_m: float | None


class Guide:
    """Plans asked and paths followed for one controller (module docstring).

    Attributes:
        counters: ``"asked"``, ``"found"``, ``"failed"``, ``"replaced"`` (a path found
            while another was followed), ``"stale"`` (an answer to a goal since left).
        plan_times: wall time of each answered plan (IK + planning + smoothing), s.
        failures: the reason of each failed plan.
        plan: the path followed (a :class:`swqp.guide.planning.Plan`), or ``None``.
    """

    def __init__(self, robot: object, config: ControllerConfig) -> None:
        check_available(str(config.guide))
        self.robot = robot
        self.config = config
        self._worker = shared_worker()
        self._token = uuid.uuid4().hex
        # the model goes to the worker now, not with the first plan: its few hundred kB,
        # written while a tick runs, cost that tick up to a millisecond of the GIL
        self._robot_bytes = pickle.dumps(robot)
        self._worker.send_robot(self._token, self._robot_bytes)
        self.counters: Counter[str] = Counter()
        self.plan_times: list[float] = []
        self.failures: list[str] = []
        self.reset()

    def reset(self) -> None:
        """Forget the goal, the path and any plan in flight (the counters stay)."""
        self.plan: Plan | None = None
        self._pending: tuple[int, np.ndarray] | None = None  # (request id, its goal)
        self._goal: np.ndarray | None = None
        self._seen: ShapeTable | None = None  # the last tick's shapes, and which move
        self._moving = np.zeros(0, dtype=bool)
        self._still = np.zeros(0)  # how long each has not moved, s (inf: never seen moving)
        self._since_ask = math.inf
        self._retries_left = _RETRIES  # plans asked again for this goal after ``no_path``
        self._retry = False
        self._failed_here = 0  # plans failed for this goal: each doubles the next budget
        self._index = 0
        self._arc = np.zeros(0)
        self._tool_arc = np.zeros(0)

    @property
    def pending(self) -> bool:
        """Whether a plan is in flight."""
        return self._pending is not None

    def steer(
        self,
        q: np.ndarray,
        x: np.ndarray,
        goal: np.ndarray,
        rotation: np.ndarray | None,
        scene: TickScene,
        target: int | None,
        stalled: bool,
        dt: float,
        flags: set,
    ) -> Steering | None:
        """This tick's :class:`Steering`, or ``None`` (no path: reactive as without a
        guide). Asks for a plan when the module docstring says so (never waits)."""
        self._since_ask += dt
        self._collect(flags)
        scene_changed = self._watch(scene.raw, dt)
        new_goal = self._goal is None or _farther(goal, self._goal, self.config.goal_tolerance_m)
        if new_goal:
            self.plan = None
            self._retries_left, self._failed_here = _RETRIES, 0
        # a stalled arm waits for the plan in flight; a new goal or scene replaces it
        idle = self._pending is None
        stalled = stalled and idle and self._since_ask >= self.config.stagnation_time_s
        if new_goal or scene_changed or stalled or (self._retry and idle):
            settled = self._still >= _SETTLED_S
            static = tuple(o for i, o in enumerate(scene.obstacles) if i != target and settled[i])
            self._ask(q, goal, rotation, static, flags)
        return None if self.plan is None else self._follow(q, x, goal, flags)

    def wait(self, timeout: float | None = None) -> None:
        """Block until the plan in flight is answered (simulation only: a real loop
        keeps ticking). Its path is taken up on the next :meth:`steer`."""
        if self._pending is not None:
            self._worker.wait(self._pending[0], timeout)

    def _watch(self, table: ShapeTable, dt: float) -> bool:
        """Time how long each obstacle of the tick's shape ``table`` has kept still (no
        velocity, the same centre); whether the list of obstacles changed since the last
        tick (another number or kind), or one came to rest for :data:`_SETTLED_S`
        (something new that a path may have to go around)."""
        changed, moving = False, self._moving
        if table is not self._seen:  # bodies moved (the same table: where they were)
            last = self._seen
            changed = last is None or not np.array_equal(table.kind, last.kind)
            # what the bodies of this table do until the next
            self._moving = (table.velocity != 0.0).any(axis=1)
            if changed:  # a new list: every obstacle static until it is seen moving
                self._still = np.full(len(table.kind), np.inf)
                moving = self._moving
            else:
                moving = self._moving | (table.center != last.center).any(axis=1)
            self._seen = table
        was = self._still < _SETTLED_S
        self._still += dt
        self._still[moving] = 0.0
        return changed or bool((was & (self._still >= _SETTLED_S)).any())

    # ------------------------------------------------------------------ plans
    def _ask(self, q: np.ndarray, goal: np.ndarray, rotation: np.ndarray | None,
             static: tuple, flags: set) -> None:  # fmt: skip
        cfg = self.config
        request = PlanRequest(
            q_start=q.copy(), goal=goal.copy(),
            rotation=None if rotation is None else np.array(rotation, dtype=float),
            obstacles=static, clearance_m=cfg.guide_clearance_m,
            self_clearance_m=cfg.self_clearance_m,
            joint_margin_rad=cfg.joint_margin_rad,
            time_s=cfg.guide_time_s * 2.0 ** min(self._failed_here, 2),
            seed=self.counters["asked"],
        )  # fmt: skip
        if self._pending is not None:
            self._worker.forget(self._pending[0])
        rid = self._worker.submit(self._token, request)
        self._pending = (rid, goal.copy())
        self._goal = goal.copy()
        self._since_ask = 0.0
        self._retry = False
        self.counters["asked"] += 1
        flags.add(FLAG_GUIDE_ASKED)

    def _collect(self, flags: set) -> None:
        """Take up the answer in flight, if it is in."""
        if self._pending is None:
            return
        rid, goal = self._pending
        done, answer = self._worker.take(rid)
        if not done:
            if not self._worker.answering:  # a crashed worker: restart on the next ask
                self._worker = shared_worker()
                self._worker.send_robot(self._token, self._robot_bytes)
                self._pending = None
                self._fail("worker_died", flags)
            return
        self._pending = None
        if isinstance(answer, str):
            self._fail(answer, flags)
            if answer == UNKNOWN_ROBOT:  # the worker let it go: send it again, ask again
                self._worker.send_robot(self._token, self._robot_bytes)
                self._retry = True
            return
        self.plan_times.append(answer.ik_s + answer.plan_s)
        if not answer.found:
            self._fail(answer.reason, flags)
            # a sampling planner may find a path the next time, with another seed
            if answer.reason == "no_path" and self._retries_left > 0:
                self._retries_left -= 1
                self._retry = True
            return
        if self._goal is None or _farther(goal, self._goal, self.config.goal_tolerance_m):
            self.counters["stale"] += 1
            return
        self.counters["found"] += 1
        if self.plan is not None:
            self.counters["replaced"] += 1
        flags.add(FLAG_GUIDE_FOUND)
        self._install(answer)

    def _fail(self, reason: str, flags: set) -> None:
        self._failed_here += 1
        self.counters["failed"] += 1
        self.failures.append(reason)
        flags.add(FLAG_GUIDE_FAILED)

    def _install(self, plan: Plan) -> None:
        self.plan = plan
        steps = np.linalg.norm(np.diff(plan.path, axis=0), axis=1)
        self._arc = np.concatenate([[0.0], np.cumsum(steps)])
        tool_steps = np.linalg.norm(np.diff(plan.tool, axis=0), axis=1)
        self._tool_arc = np.concatenate([[0.0], np.cumsum(tool_steps)])
        self._index = -1  # the nearest waypoint is searched along the whole path once

    # ------------------------------------------------------------------ path
    def _follow(self, q: np.ndarray, x: np.ndarray, goal: np.ndarray, flags: set) -> Steering:
        plan, cfg = self.plan, self.config
        last = len(plan.path) - 1
        if self._index < 0:
            low, high = 0, last + 1
        else:
            low, high = self._index, min(last + 1, self._index + _WINDOW)
        gaps = plan.path[low:high] - q
        gaps *= gaps
        i = self._index = low + int(gaps.sum(axis=1).argmin())
        j = min(int(self._arc.searchsorted(self._arc[i] + cfg.guide_lookahead_rad)), last)
        flags.add(FLAG_GUIDED)
        if j == last:
            return Steering(goal, plan.path[last], cfg.guide_posture_weight, plan.rotations[last],
                            None)  # fmt: skip
        d = x - plan.tool[i]
        to_go = float(self._tool_arc[last] - self._tool_arc[i]) + math.sqrt(float(d @ d))
        return Steering(plan.tool[j], plan.path[j], cfg.guide_posture_weight, plan.rotations[j],
                        to_go)  # fmt: skip
