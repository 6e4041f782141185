"""The controller: one call per control tick, plain arrays in and out (DESIGN §1, §2).

Each :meth:`Controller.step`

1. inflates the obstacles by the safety margin,
2. in ``"starworld"`` mode reshapes them into a disjoint star world
   (:class:`swqp.StarWorldUpdater`); in ``"raw"`` mode keeps one inflated
   obstacle per obstacle (the paper's baseline),
3. modulates the nominal attractor around those sets (:mod:`swqp.modulation`),
4. solves the whole-body QP (:mod:`swqp.qp`) whose hard constraints are the
   joint limits and one velocity damper per (link capsule, set) pair,
5. checks the solution against every constraint and returns it, or a safe
   decelerating command with a status saying why.

``step`` raises only for invalid input (a :class:`swqp.InvalidInputError`
naming the problem); for any valid state it returns a finite command.
"""

from __future__ import annotations

import math
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from swqp._kernels import robot_points
from swqp._kernels import warm_up as kernels_warm_up
from swqp._modulation_kernels import warm_up as modulation_kernels_warm_up
from swqp._validation import as_positive, as_vector, plain
from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.geometry.box import Box
from swqp.geometry.cylinder import Cylinder
from swqp.geometry.ellipsoid import Ellipsoid
from swqp.geometry.sphere import Sphere
from swqp.ik_apf import ApfIk
from swqp.modulation import ModulationParams, WorkspaceBoundary, modulate
from swqp.qp import (
    JointBounds,
    QpProblem,
    distance_rows,
    joint_velocity_bounds,
    make_backend,
    pair_distances,
    tick_objective,
)
from swqp.robots.base import RobotModel
from swqp.starworld.hull import HullPack

MODES = ("raw", "starworld")
#: execution layers: our whole-body QP, or the paper's IK + null-space APF
IK_LAYERS = ("qp", "apf")

#: statuses of a command, most severe last
STATUS_OK = "ok"
STATUS_GOAL = "goal_reached"
STATUS_STAGNATION = "stagnation"
#: flag (not a status) of a tick on which stagnation recovery turned the sides
FLAG_SIDES_TURNED = "sides_turned"
#: successive turns of the circumvention side on stagnation, rad: reverse, then a
#: quarter turn, so that four sides are tried in 3-D
_TURNS = (np.pi, 0.5 * np.pi)
STATUS_JOINT_RECOVERY = "joint_limit_recovery"
STATUS_SLACK = "distance_slack"
STATUS_FALLBACK = "solver_failure"
#: shapes whose ``inflated`` is a strict superset of the Minkowski sum with the
#: margin's ball (the link rows take their real shape and the margin as an offset)
_GROWN_SUPERSETS = frozenset((Box, Cylinder, Ellipsoid))


@dataclass(frozen=True)
class Command:
    """What :meth:`Controller.step` returns.

    Attributes:
        qdot: (nv,) joint velocity command, rad/s; finite, inside every joint
            limit, and meeting every distance damper unless ``status`` says not.
        ee_velocity: (3,) the modulated end-effector velocity target, m/s.
        world: the star world of this tick (``"starworld"`` mode), else ``None``.
        obstacles: the sets the tick avoided: proxies, or inflated obstacles.
        status: ``"ok"``, ``"goal_reached"``, ``"stagnation"``,
            ``"joint_limit_recovery"`` (an acceleration limit gave way to a
            position limit), ``"distance_slack"`` (a distance damper could not be
            met: an obstacle approaches faster than the arm can yield) or
            ``"solver_failure"`` (the QP failed; ``qdot`` decelerates within the
            joint limits).
        flags: every condition of the tick, ``status`` being the most severe.
        timings: seconds per stage: ``"starworld"``, ``"modulation"``,
            ``"qp_build"``, ``"qp_solve"``, ``"total"``.
        min_distance: smallest capsule-to-set distance among the QP's pairs, m
            (``inf`` when no pair is within the influence distance).
        slack: distance-row slack used, m/s.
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
    slack: float
    active_pairs: int


@dataclass
class _Stagnation:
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


class Controller:
    """Reactive whole-body controller of a robot arm.

    Args:
        robot: a :class:`swqp.robots.RobotModel` (e.g. :class:`swqp.Panda`).
        mode: ``"starworld"`` (reshape, then modulate) or ``"raw"`` (modulate
            around each inflated obstacle, the paper's baseline).
        config: tunables; :class:`ControllerConfig` defaults if ``None``.
        boundary: reachable-workspace boundary for the DS; by default, in
            ``"starworld"`` mode, a ball of ``config.workspace_radius_m`` about
            ``robot.workspace_center`` (the shoulder), so that the field does not
            push the end-effector where the arm cannot go.
        ik: ``"qp"`` (the whole-body QP with hard constraints, default) or
            ``"apf"`` (the seed paper's damped least-squares IK with null-space
            APF, :class:`swqp.ik_apf.ApfIk`: no hard constraints, kept as the
            baseline that separates the reshaping from the execution layer).
    """

    def __init__(
        self,
        robot: RobotModel,
        mode: str = "starworld",
        config: ControllerConfig | None = None,
        boundary: WorkspaceBoundary | None = None,
        ik: str = "qp",
    ) -> None:
        if mode not in MODES:
            raise InvalidInputError(f"mode must be one of {MODES}, got {mode!r}")
        if ik not in IK_LAYERS:
            raise InvalidInputError(f"ik must be one of {IK_LAYERS}, got {ik!r}")
        self.robot = robot
        self.mode = mode
        self.ik = ik
        self._apf = ApfIk(robot) if ik == "apf" else None
        self.config = config or ControllerConfig()
        cfg = self.config
        self._backend = make_backend(
            cfg.solver, robot.nv, cfg.eps_abs, cfg.eps_rel, cfg.max_iter, cfg.active_set_start
        )
        self._params = ModulationParams.from_config(cfg)
        center = getattr(robot, "workspace_center", None)
        if (
            boundary is None
            and mode == "starworld"
            and cfg.workspace_radius_m
            and center is not None
        ):
            boundary = WorkspaceBoundary(center, radius=cfg.workspace_radius_m)
        self._boundary = boundary
        self._updater = None
        self._movable = np.flatnonzero(robot.capsule_movable)
        self._points = np.empty((1 + 3 * self._movable.size, 3))  # _excluded_points
        self._keep = np.empty(self._points.shape[0], dtype=bool)
        self._hull_pack = HullPack()  # the link rows' packed hull proxies (pair_distances)
        self._weights_of: ControllerConfig | None = None  # _objective_weights
        self._weights = np.zeros(9)
        if mode == "starworld":
            from swqp.starworld import StarWorldUpdater  # noqa: PLC0415
            from swqp.starworld import warm_up as starworld_warm_up  # noqa: PLC0415
            from swqp.starworld.directions import direction_set  # noqa: PLC0415

            self._updater = StarWorldUpdater(margin=cfg.margin_m)
            # the direction set of 3-D hulls (made once per process, ~50 ms) and the
            # builds' compiled kernels: now, not in the first control tick
            direction_set(3, self._updater.params.direction_count)
            starworld_warm_up()
        # the compiled kernels (QP polish, distances, modulation, proxy queries):
        # loaded (or compiled, the first time on this machine) now, not in the first
        # control tick
        kernels_warm_up()
        modulation_kernels_warm_up()
        self.reset()

    def reset(self) -> None:
        """Forget the previous command, orientation target, star world and QP answer."""
        self._qdot_prev = np.zeros(self.robot.nv)
        self._orientation_target: np.ndarray | None = None
        self._stagnation = _Stagnation(
            self.config.stagnation_time_s, self.config.stagnation_progress_m
        )
        self._world = None
        self._last_problem: QpProblem | None = None
        self._inflation: dict[int, tuple[Obstacle, Obstacle]] = {}
        # ids, the objects, centres and radii of the inflated spheres (_excluded_points)
        self._sphere_table: tuple = ((), (), np.zeros((0, 3)), np.zeros(0))
        self._since_reshape = np.inf
        self._built_from: list[Obstacle] = []  # the inflated obstacles of the last build
        self._turns = 0
        self._since_turn = np.inf
        self._links_on_members = False
        self._backend.reset()  # the QP's last answer (its next active-set guess)
        if self._updater is not None:
            self._updater.reset()
        if self._apf is not None:
            self._apf.reset()

    def _objective_weights(self, cfg: ControllerConfig) -> np.ndarray:
        """The weights of :func:`~swqp.qp.objective.tick_objective` for ``cfg``, made
        once per configuration (the caller writes the body repulsion's weight and the
        safety distance of the tick)."""
        if self._weights_of is not cfg:
            self._weights = np.array(
                [
                    cfg.orientation_gain,
                    cfg.tracking_weight,
                    cfg.orientation_weight,
                    cfg.posture_weight,
                    cfg.posture_gain,
                    cfg.damping_weight,
                    0.0,  # body repulsion, per tick (raised after a stagnation)
                    0.0,  # safety distance, per tick
                    cfg.influence_distance_m,
                ]
            )
            self._weights_of = cfg
        return self._weights

    # ------------------------------------------------------------------ checks
    def _validate(
        self, q: object, goal: object, obstacles: object, dt: object
    ) -> tuple[np.ndarray, np.ndarray, list[Obstacle], float]:
        robot = self.robot
        qv = as_vector(q, "q", robot.nv)
        tol = 1e-3
        low = qv < robot.q_min - tol
        high = qv > robot.q_max + tol
        if (low | high).any():
            j = int(np.flatnonzero(low | high)[0])
            raise InvalidInputError(
                f"q[{j}] = {qv[j]:.4f} rad is outside the joint limits "
                f"[{robot.q_min[j]:.4f}, {robot.q_max[j]:.4f}] of {robot.joint_names[j]}"
            )
        g = as_vector(goal, "goal", 3)
        step = as_positive(dt, "dt")
        if isinstance(obstacles, Obstacle) or not isinstance(obstacles, Sequence):
            raise InvalidInputError("obstacles must be a list of swqp obstacles")
        known = self._inflation  # last tick's obstacles, checked then (they are immutable)
        for i, obstacle in enumerate(obstacles):
            hit = known.get(id(obstacle))
            if hit is not None and hit[0] is obstacle:
                continue
            if not isinstance(obstacle, Obstacle):
                raise InvalidInputError(
                    f"obstacles[{i}] is {type(obstacle).__name__}, not an swqp obstacle"
                )
            if obstacle.dim != 3:
                raise InvalidInputError(
                    f"obstacles[{i}] is {obstacle.dim}-D; the arm needs 3-D obstacles"
                )
        return qv, g, list(obstacles), step

    # -------------------------------------------------------------------- step
    @property
    def last_problem(self) -> QpProblem | None:
        """The QP of the last :meth:`step`, for inspection (``None`` before the first)."""
        return self._last_problem

    def step(
        self,
        q: np.ndarray,
        goal: np.ndarray,
        obstacles: Sequence[Obstacle],
        dt: float,
        ee_velocity: np.ndarray | None = None,
    ) -> Command:
        """One control tick.

        Args:
            q: (nv,) measured joint positions, rad, inside the joint limits.
            goal: (3,) end-effector goal in the world frame, m.
            obstacles: current UNinflated obstacles (with their velocities).
            dt: control period, s: the command is held for ``dt``.
            ee_velocity: (3,) optional end-effector velocity target, m/s, used
                instead of the modulated one (the QP's hard constraints still
                apply): for stacks that plan the end-effector motion themselves.

        Returns:
            the :class:`Command` of this tick.
        """
        t_start = time.perf_counter()
        q, goal, obstacles, dt = self._validate(q, goal, obstacles, dt)
        cfg = self.config
        robot = self.robot
        robot.forward(q)
        # the robot model's points as the compiled kernels of the excluded points and
        # link rows take them (plain: a model may hand out read-only or
        # Fortran-ordered arrays, e.g. Eigen views)
        x = plain(robot.ee_position())
        rotation = robot.ee_rotation()
        if self._orientation_target is None:
            self._orientation_target = rotation
        inflated = self._inflate(obstacles)
        p0, p1 = robot.capsule_segments()
        segments = (plain(p0), plain(p1))

        world = None
        if self._updater is not None:
            self._since_reshape += dt
            period = 0.0 if cfg.reshape_rate_hz is None else 1.0 / cfg.reshape_rate_hz
            if self._world is None or self._since_reshape >= period - 1e-12:
                excluded = self._excluded_points(x, segments, inflated)
                tool = None
                if cfg.tool_length_m > 0.0:
                    # the hand reaches back from the TCP against its approach axis
                    tool = -cfg.tool_length_m * rotation[:, 2]
                self._world = self._updater.update(inflated, robot=excluded, goal=goal, tool=tool)
                self._since_reshape = 0.0
                self._built_from = inflated
            world = self._world
            # between rebuilds (reshape_rate_hz) the proxies are the last build's: once
            # the obstacles are not the ones it was built from, the link rows go to the
            # current inflated obstacles, which the old proxies may no longer contain
            stale = not _same_objects(inflated, self._built_from)
            sets = tuple(world.proxies)
            # an exact proxy is its obstacle: hand that over, so that the
            # modulation's closed-form sphere path applies
            modulated = tuple(p.obstacle if p.obstacle is not None else p for p in sets)
        else:
            sets = modulated = tuple(inflated)
            stale = False
        t_world = time.perf_counter()

        if ee_velocity is None:
            v_des = modulate(x, goal, modulated, self._params, boundary=self._boundary).velocity
        else:
            v_des = as_vector(ee_velocity, "ee_velocity", 3)
        t_mod = time.perf_counter()

        flags: list[str] = []
        if self._apf is not None:
            return self._apf_step(
                q, x, goal, v_des, sets, world, dt, flags, t_start, t_world, t_mod
            )
        safety = cfg.link_clearance_m - cfg.margin_m
        # proxies contain their inflated members, so either choice keeps the
        # links link_clearance_m from the real obstacles
        # (an exact proxy is handed over as its obstacle: same set, closed forms)
        on_proxies = cfg.link_constraints == "proxies" and not self._links_on_members and not stale
        link_sets = modulated if on_proxies else tuple(inflated)
        if on_proxies and world is not None:
            # gap-aware proxies hold their members with the inflation reduced by
            # up to world.shrink: the links must stay that much farther out
            shrink = world.shrink
            safety += float(shrink.max()) if shrink.size else 0.0
        link_sets, offsets = self._exact_link_sets(link_sets, inflated, obstacles)
        pairs = pair_distances(
            segments,
            robot.capsule_radii,
            robot.capsule_movable,
            link_sets,
            safety + cfg.influence_distance_m,
            self._hull_pack,
            offsets,
        )
        rows = distance_rows(
            robot, segments, pairs, link_sets, safety, cfg.influence_distance_m, cfg.damper_gain
        )
        bounds = joint_velocity_bounds(
            q,
            self._qdot_prev,
            dt,
            robot.q_min,
            robot.q_max,
            robot.v_max,
            robot.a_max,
            cfg.joint_margin_rad,
            cfg.joint_limit_gain,
        )
        if bounds.relaxed.any():
            flags.append(STATUS_JOINT_RECOVERY)
        weights = self._objective_weights(cfg)
        weights[6] = (  # raised after the first stagnation (_recover), as the link rows move
            cfg.stagnation_body_repulsion_weight
            if self._links_on_members
            else cfg.body_repulsion_weight
        )
        weights[7] = safety
        objective = tick_objective(
            self._orientation_target,
            rotation,
            robot.ee_jacobian(),
            v_des,
            q,
            robot.q_nominal,
            rows,
            weights,
        )
        problem = QpProblem(objective, bounds, rows, cfg.slack_weight)
        self._last_problem = problem
        t_build = time.perf_counter()

        solution = self._backend.solve(problem)
        qdot = np.minimum(np.maximum(solution.qdot, bounds.lower), bounds.upper)  # = np.clip
        box_violation, row_violation = problem.residuals(qdot, solution.slack)
        if not solution.ok or row_violation > cfg.constraint_tolerance:
            qdot = self._safe_command(bounds, dt)
            flags.append(STATUS_FALLBACK)
        elif solution.slack > cfg.constraint_tolerance:
            flags.append(STATUS_SLACK)
        t_solve = time.perf_counter()

        self._finish_flags(flags, goal, x, dt)
        self._qdot_prev = qdot
        status = flags[-1] if flags else STATUS_OK
        timings = {
            "starworld": t_world - t_start,
            "modulation": t_mod - t_world,
            "qp_build": t_build - t_mod,
            "qp_solve": t_solve - t_build,
            "total": time.perf_counter() - t_start,
        }
        min_distance = float(rows.distance.min()) if rows.count else float("inf")
        return Command(
            qdot=qdot,
            ee_velocity=v_des,
            world=world,
            obstacles=sets,
            status=status,
            flags=tuple(flags),
            timings=timings,
            min_distance=min_distance,
            slack=solution.slack,
            active_pairs=rows.count,
        )

    def _apf_step(
        self,
        q: np.ndarray,
        x: np.ndarray,
        goal: np.ndarray,
        v_des: np.ndarray,
        sets: tuple,
        world: object | None,
        dt: float,
        flags: list[str],
        t_start: float,
        t_world: float,
        t_mod: float,
    ) -> Command:
        """The paper's execution layer in place of the QP (``ik="apf"``)."""
        assert self._apf is not None
        qdot = self._apf.solve(q, v_des, sets, dt)
        step = self._apf.last_step
        if step is not None and step.status != "ok":
            flags.append(STATUS_FALLBACK)
        t_solve = time.perf_counter()
        self._finish_flags(flags, goal, x, dt)
        self._qdot_prev = qdot
        timings = {
            "starworld": t_world - t_start,
            "modulation": t_mod - t_world,
            "qp_build": 0.0,
            "qp_solve": t_solve - t_mod,
            "total": time.perf_counter() - t_start,
        }
        return Command(
            qdot=qdot,
            ee_velocity=v_des,
            world=world,
            obstacles=sets,
            status=flags[-1] if flags else STATUS_OK,
            flags=tuple(flags),
            timings=timings,
            min_distance=float("inf"),
            slack=0.0,
            active_pairs=0,
        )

    def _finish_flags(self, flags: list[str], goal: np.ndarray, x: np.ndarray, dt: float) -> None:
        d = goal - x
        distance_to_goal = math.sqrt(float(d @ d))
        if distance_to_goal <= self.config.goal_tolerance_m:
            flags.insert(0, STATUS_GOAL)
        elif self._stagnation.update(distance_to_goal, dt):
            flags.insert(0, STATUS_STAGNATION)
            if self._recover(goal - x):
                flags.insert(0, FLAG_SIDES_TURNED)
        self._since_turn += dt

    def _recover(self, axis: np.ndarray) -> bool:
        """Deadlock recovery: go around the clusters on another side.

        At the first stagnation, then at most once per two stagnation windows (the
        way around the other side may lead away from the goal for a while). The
        first stagnation also moves the link rows from the proxies to the inflated
        obstacles for the rest of the motion (until :meth:`reset`): a link resting
        on a proxy may then slide into the gap the reshaping filled, still
        ``link_clearance_m`` from every real obstacle; and the body repulsion
        becomes ``stagnation_body_repulsion_weight``, which pushes pinned links off
        their rows in the end effector's null space.
        Returns True when sides were turned.
        """
        cfg = self.config
        if self._updater is None or not cfg.stagnation_recovery:
            return False
        self._links_on_members = True
        if self._since_turn < 2.0 * cfg.stagnation_time_s:
            return False
        if not self._updater.turn_sides(axis, _TURNS[self._turns % len(_TURNS)]):
            return False
        self._turns += 1
        self._since_turn = 0.0
        self._since_reshape = np.inf  # rebuild on the next tick
        return True

    def _inflate(self, obstacles: list[Obstacle]) -> list[Obstacle]:
        """The obstacles inflated by ``margin_m``, reusing last tick's for the same objects.

        Obstacles are immutable, so an obstacle passed again (a static scene hands
        the same objects every tick) has the same inflation; the cache holds the
        obstacle itself, so its id cannot be reused by another object meanwhile.
        """
        margin = self.config.margin_m
        previous = self._inflation
        current: dict[int, tuple[Obstacle, Obstacle]] = {}
        out = []
        for obstacle in obstacles:
            hit = previous.get(id(obstacle))
            if hit is None or hit[0] is not obstacle:
                hit = (obstacle, obstacle.inflated(margin))
            current[id(obstacle)] = hit
            out.append(hit[1])
        self._inflation = current
        return out

    def _exact_link_sets(
        self, link_sets: tuple, inflated: list[Obstacle], obstacles: list[Obstacle]
    ) -> tuple[tuple, np.ndarray | None]:
        """The link rows' sets, with each grown box, cylinder or ellipsoid replaced by
        its real obstacle and the margin as its distance offset (None: no offsets).

        Their ``inflated`` shapes are supersets of the Minkowski sum with the margin's
        ball (the box's corners, the cylinder's rims): the distance to one is up to
        ~0.7 margin below ``d - margin`` there, and its normal is not that of ``d``. A
        row holding the grown shape's distance keeps the links ``link_clearance_m``
        away, but once a link is inside the safety distance (slack ticks), pushing it
        off the grown shape can bring it nearer the real one. ``d - margin`` is the
        exact distance to the Minkowski sum, so rows on it recover the real clearance.
        Spheres and capsules grow exactly; hull proxies keep their own distance.
        """
        index = None
        out: list | None = None
        offsets = None
        for j, s in enumerate(link_sets):
            if type(s) not in _GROWN_SUPERSETS:
                continue
            if index is None:
                index = {id(o): i for i, o in enumerate(inflated)}
            i = index.get(id(s))  # the ids of live objects: no other object has it
            if i is None:
                continue  # not one of this tick's inflated obstacles
            if out is None:
                out = list(link_sets)
                offsets = np.zeros(len(link_sets))
            out[j] = obstacles[i]
            offsets[j] = self.config.margin_m  # type: ignore[index]
        if out is None:
            return link_sets, None
        return tuple(out), offsets

    def _safe_command(self, bounds: JointBounds, dt: float) -> np.ndarray:
        """Decelerate toward rest as fast as the acceleration limits allow, inside the box."""
        step = self.robot.a_max * dt
        slowed = np.sign(self._qdot_prev) * np.maximum(np.abs(self._qdot_prev) - step, 0.0)
        return np.clip(slowed, bounds.lower, bounds.upper)

    def _excluded_points(
        self, x: np.ndarray, segments: tuple[np.ndarray, np.ndarray], inflated: list[Obstacle]
    ) -> np.ndarray:
        """End-effector and link-axis points the star world must keep outside every proxy.

        Axis points already inside an inflated obstacle are left out: the links
        may legitimately enter the inflation layer (the QP keeps them
        ``link_clearance_m`` from the real obstacle), and such a point cannot be
        excluded from a set that contains it.
        """
        p0, p1 = segments
        points = self._points  # the EE, then per movable capsule: p0, mid-point, p1
        keep = self._keep
        spheres = [o for o in inflated if type(o) is Sphere]
        key = tuple(map(id, spheres))
        if self._sphere_table[0] != key:  # the same objects every tick in a static scene
            centers = np.array([o.center for o in spheres], dtype=float).reshape(-1, 3)
            radii = np.array([o.radius for o in spheres], dtype=float)
            # the table holds the spheres, so that their ids are not reused meanwhile
            self._sphere_table = (key, tuple(spheres), centers, radii)
        _, _, centers, radii = self._sphere_table
        # the points, and which are outside every sphere (Sphere._signed_distance), compiled
        robot_points(x, p0, p1, self._movable, centers, radii, points, keep)
        if len(spheres) < len(inflated):
            for obstacle in inflated:
                if type(obstacle) is not Sphere:
                    keep &= obstacle._signed_distance(points) > 0.0
            keep[0] = True
        return points[keep]  # a new array: the buffer never leaves this method


def _same_objects(a: list[Obstacle], b: list[Obstacle]) -> bool:
    """Whether two lists hold the very same obstacle objects, in order."""
    if a is b:  # a rebuild tick: the list the build was made from
        return True
    return len(a) == len(b) and all(x is y for x, y in zip(a, b, strict=True))
