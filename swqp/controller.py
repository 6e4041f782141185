"""The controller: one call per control tick, plain arrays in and out.

Each :meth:`Controller.step` is a straight pipeline:

1. **validate** the input (:class:`swqp.InvalidInputError` names what is wrong);
2. **goal**: is it reachable (inside the arm's reach, outside every obstacle), and
   has the arm stalled for long? Then every target fades out and the arm settles;
3. **inflate** the obstacles by the safety margin;
4. **reshape** them into a disjoint star world (``"starworld"`` mode,
   :class:`swqp.StarWorldUpdater`), or keep one set per obstacle (``"raw"``);
5. **modulate** the nominal attractor around those sets (:mod:`swqp.modulation`);
6. **QP**: the joint box (rate-limited every tick), the distance rows between link
   capsules and the sets, the tasks of the objective, solved with the relaxation
   of :func:`swqp.qp.solve` (or the paper's IK + null-space APF, ``ik="apf"``,
   clipped into the same joint box);
7. **check** the answer against every constraint and return it, or a command that
   brakes within the limits, with flags saying why.

``step`` raises only :class:`swqp.InvalidInputError` (or its subclass
:class:`swqp.InvalidObstacleError`) for invalid input. For any valid input it returns
a finite command inside every joint limit, rate-limited against the previous command
(docs/reliability.md); an unexpected error inside the tick is caught, kept in
:attr:`Controller.last_error`, and answered with the braking command
(flag ``"internal_error"``).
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
from swqp._validation import (
    MAX_COORDINATE_M,
    MAX_JOINT_SPEED,
    MAX_PERIOD_S,
    MAX_SPEED_MPS,
    as_positive,
    as_vector,
    plain,
)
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
    BodyRepulsion,
    Damping,
    DistanceRows,
    EndEffectorVelocity,
    JointBox,
    JointRecovery,
    Kinematics,
    NullSpacePosture,
    OrientationHold,
    QpProblem,
    distance_rows,
    joint_box,
    link_pairs,
    make_backend,
    pair_distances,
    solve,
    total_objective,
)
from swqp.qp.self_collision import robot_self_pairs, self_collision_rows
from swqp.robots.base import RobotModel, reach_radius
from swqp.starworld.hull import HullPack

MODES = ("raw", "starworld")
#: execution layers: our whole-body QP, or the paper's IK + null-space APF
IK_LAYERS = ("qp", "apf")

# The flags of a tick. ``Command.status`` joins every flag of the tick with "+",
# most severe first (``"ok"`` when there is none), so that no condition hides another.
FLAG_INTERNAL_ERROR = "internal_error"
STATUS_FALLBACK = "solver_failure"
STATUS_SLACK = "distance_slack"
FLAG_CLEARANCE_BREACH = "clearance_breach"
STATUS_JOINT_RECOVERY = "joint_limit_recovery"
STATUS_UNREACHABLE = "unreachable"
STATUS_STAGNATION = "stagnation"
FLAG_SIDES_TURNED = "sides_turned"
STATUS_GOAL = "goal_reached"
STATUS_OK = "ok"
#: every flag, most severe first
SEVERITY = (
    FLAG_INTERNAL_ERROR,
    STATUS_FALLBACK,
    STATUS_SLACK,
    FLAG_CLEARANCE_BREACH,
    STATUS_JOINT_RECOVERY,
    STATUS_UNREACHABLE,
    STATUS_STAGNATION,
    FLAG_SIDES_TURNED,
    STATUS_GOAL,
)
_RANK = {flag: i for i, flag in enumerate(SEVERITY)}
#: successive turns of the circumvention side on stagnation, rad: reverse, then a
#: quarter turn, so that four sides are tried in 3-D
_TURNS = (np.pi, 0.5 * np.pi)
#: shapes whose ``inflated`` is a strict superset of the Minkowski sum with the
#: margin's ball (the link rows take their real shape and the margin as an offset)
_GROWN_SUPERSETS = frozenset((Box, Cylinder, Ellipsoid))
#: a goal farther than the arm's reach by more than this is unreachable, m (the reach
#: is found by a local search, see :func:`swqp.robots.base.reach_radius`)
_REACH_ALLOWANCE_M = 0.02
#: a settled arm wakes when an obstacle moved by more than this, m
_WAKE_MOTION_M = 0.01
#: a link is reported in breach when it is this much inside the link clearance, m
_BREACH_TOLERANCE_M = 1e-4


@dataclass(frozen=True)
class Command:
    """What :meth:`Controller.step` returns.

    Attributes:
        qdot: (nv,) joint velocity command, rad/s: finite, inside every joint
            limit, within ``a_max * dt`` of the previous command, and meeting every
            distance damper unless the flags say otherwise.
        ee_velocity: (3,) the end-effector velocity target of the tick, m/s.
        world: the star world of this tick (``"starworld"`` mode), else ``None``.
        obstacles: the sets the tick avoided: proxies, or inflated obstacles.
        status: every flag of the tick joined by ``"+"``, most severe first, or
            ``"ok"``; test one with ``"distance_slack" in cmd.flags``.
        flags: the conditions of the tick, most severe first (:data:`SEVERITY`):
            ``"internal_error"`` (an unexpected error in the tick, see
            :attr:`Controller.last_error`; the arm brakes), ``"solver_failure"``
            (no QP answer: the arm brakes within the limits), ``"distance_slack"``
            (the distance rows could not all be met: an obstacle approaches faster
            than the arm can yield; a link inside its safety distance still keeps its
            distance if the limits allow), ``"clearance_breach"`` (a link is closer
            than ``link_clearance_m`` to a real obstacle), ``"joint_limit_recovery"``
            (a joint is inside its margin band, or had to brake harder than its
            limits allowed), ``"unreachable"`` (the goal is beyond the arm's reach or
            inside an obstacle: the arm settles), ``"stagnation"`` (no progress to
            the goal; after ``settle_after_s`` the arm settles), ``"sides_turned"``
            (stagnation recovery turned the star world's circumvention sides),
            ``"goal_reached"``.
        timings: seconds per stage: ``"starworld"``, ``"modulation"``,
            ``"qp_build"``, ``"qp_solve"``, ``"total"``.
        min_distance: smallest capsule-to-set distance among the QP's rows, m
            (``inf`` when no pair is within the influence distance).
        clearance: smallest distance from a link capsule to a real (uninflated)
            obstacle, m, when it is below ``link_clearance_m + influence_distance_m``
            (else ``inf``).
        slack: largest slack of a distance row, m/s (0 when every row is met).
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
    clearance: float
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


@dataclass
class _Settling:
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


@dataclass(frozen=True)
class _Input:
    """A validated tick's input."""

    q: np.ndarray
    goal: np.ndarray
    obstacles: list[Obstacle]
    dt: float
    ee_velocity: np.ndarray | None
    qdot_prev: np.ndarray  # the previous command, or the measured velocity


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
            APF, :class:`swqp.ik_apf.ApfIk`, kept as the baseline that separates
            the reshaping from the execution layer; its command is clipped into
            the same rate-limited joint box, but it has no distance constraints).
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
        self._backend = make_backend(cfg.solver)
        self._params = ModulationParams.from_config(cfg)
        self._jerk = (
            None
            if cfg.jerk_max is None
            else np.broadcast_to(np.asarray(cfg.jerk_max, dtype=float), (robot.nv,)).copy()
        )
        center = getattr(robot, "workspace_center", None)
        self._reach_center = (
            np.asarray(center, dtype=float)
            if center is not None
            else np.asarray(robot.capsule_segments()[0][0], dtype=float)
        )
        self._reach_m = reach_radius(robot, self._reach_center) + _REACH_ALLOWANCE_M
        default_boundary = mode == "starworld" and cfg.workspace_radius_m and center is not None
        if boundary is None and default_boundary:
            boundary = WorkspaceBoundary(center, radius=cfg.workspace_radius_m)
        self._boundary = boundary
        self._updater = None
        self._movable = np.flatnonzero(robot.capsule_movable)
        self._self_pairs = robot_self_pairs(robot)
        self._points = np.empty((1 + 3 * self._movable.size, 3))  # _excluded_points
        self._keep = np.empty(self._points.shape[0], dtype=bool)
        self._hull_pack = HullPack()  # the link rows' packed hull proxies (pair_distances)
        self.last_error: BaseException | None = None
        if mode == "starworld":
            from swqp.starworld import StarWorldUpdater  # noqa: PLC0415
            from swqp.starworld import warm_up as starworld_warm_up  # noqa: PLC0415
            from swqp.starworld.directions import direction_set  # noqa: PLC0415

            self._updater = StarWorldUpdater(margin=cfg.margin_m)
            # the direction set of 3-D hulls and the builds' compiled kernels: now, not
            # in the first control tick
            direction_set(3, self._updater.params.direction_count)
            starworld_warm_up()
        kernels_warm_up()
        modulation_kernels_warm_up()
        self.reset()

    def reset(self) -> None:
        """Forget the motion: previous command (now zero), orientation target, star
        world, stagnation and settling."""
        nv = self.robot.nv
        self._qdot_prev = np.zeros(nv)
        self._accel_prev = np.zeros(nv)
        self._orientation_target: np.ndarray | None = None
        self._settling = _Settling()
        self._restart_motion()
        self._world = None
        self._last_problem: QpProblem | None = None
        self._inflation: dict[int, tuple[Obstacle, Obstacle]] = {}
        # ids, the objects, centres and radii of the inflated spheres (_excluded_points)
        self._sphere_table: tuple = ((), (), np.zeros((0, 3)), np.zeros(0))
        self._since_reshape = np.inf
        self._built_from: list[Obstacle] = []  # the inflated obstacles of the last build
        self._backend.reset()
        if self._updater is not None:
            self._updater.reset()
        if self._apf is not None:
            self._apf.reset()

    def _restart_motion(self) -> None:
        """A new motion (at reset, or when the goal moved): stagnation watch anew."""
        cfg = self.config
        self._stagnation = _Stagnation(cfg.stagnation_time_s, cfg.stagnation_progress_m)
        self._settling = _Settling(factor=self._settling.factor)
        self._motion_goal: np.ndarray | None = None
        self._turns = 0
        self._since_turn = np.inf
        self._links_on_members = False

    @property
    def last_problem(self) -> QpProblem | None:
        """The QP of the last :meth:`step`, for inspection (``None`` before the first)."""
        return self._last_problem

    @property
    def reach_m(self) -> float:
        """Distance from ``robot.workspace_center`` beyond which a goal is unreachable, m."""
        return self._reach_m

    # ------------------------------------------------------------------ input
    def _validate(
        self,
        q: object,
        goal: object,
        obstacles: object,
        dt: object,
        ee_velocity: object,
        qdot_measured: object,
    ) -> _Input:
        robot = self.robot
        qv = as_vector(q, "q", robot.nv)
        tol = 1e-3
        outside = (qv < robot.q_min - tol) | (qv > robot.q_max + tol)
        if outside.any():
            j = int(np.flatnonzero(outside)[0])
            raise InvalidInputError(
                f"q[{j}] = {qv[j]:.4f} rad is outside the joint limits "
                f"[{robot.q_min[j]:.4f}, {robot.q_max[j]:.4f}] of {robot.joint_names[j]}"
            )
        g = as_vector(goal, "goal", 3, bound=MAX_COORDINATE_M)
        step = as_positive(dt, "dt", bound=MAX_PERIOD_S)
        if isinstance(obstacles, (Obstacle, str, bytes)) or not isinstance(obstacles, Sequence):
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
        v = None
        if ee_velocity is not None:
            v = as_vector(ee_velocity, "ee_velocity", 3, bound=MAX_SPEED_MPS)
        prev = self._qdot_prev
        if qdot_measured is not None:
            prev = as_vector(qdot_measured, "qdot_measured", robot.nv, bound=MAX_JOINT_SPEED)
        return _Input(qv, g, list(obstacles), step, v, prev)

    # -------------------------------------------------------------------- step
    def step(
        self,
        q: np.ndarray,
        goal: np.ndarray,
        obstacles: Sequence[Obstacle],
        dt: float,
        ee_velocity: np.ndarray | None = None,
        qdot_measured: np.ndarray | None = None,
    ) -> Command:
        """One control tick.

        Args:
            q: (nv,) measured joint positions, rad, inside the joint limits (up to
                1e-3 rad past them is accepted; the joint may then not go further).
            goal: (3,) end-effector goal in the world frame, m.
            obstacles: current UNinflated obstacles (with their velocities).
            dt: control period, s, in (0, 1]: the command is held for ``dt``.
            ee_velocity: (3,) optional end-effector velocity target, m/s, used
                instead of the modulated one (the QP's hard constraints still
                apply): for stacks that plan the end-effector motion themselves.
            qdot_measured: (nv,) optional measured joint velocity, rad/s: the rate
                limit then starts from it instead of from the previous command.

        Returns:
            the :class:`Command` of this tick.

        Raises:
            InvalidInputError: for invalid input (it names the argument).
        """
        t_start = time.perf_counter()
        tick = self._validate(q, goal, obstacles, dt, ee_velocity, qdot_measured)
        try:
            return self._tick(tick, t_start)
        except Exception as exc:  # noqa: BLE001 - a bug must reach the robot as a brake
            self.last_error = exc
            return self._braking_command(tick, t_start)

    def _tick(self, tick: _Input, t_start: float) -> Command:
        cfg = self.config
        robot = self.robot
        q, goal, obstacles, dt = tick.q, tick.goal, tick.obstacles, tick.dt
        robot.forward(q)
        x = plain(robot.ee_position())
        rotation = robot.ee_rotation()
        if self._orientation_target is None:
            self._orientation_target = rotation
        flags: set[str] = set()
        factor = self._settle(goal, x, obstacles, dt, flags)

        inflated = self._inflate(obstacles)
        p0, p1 = robot.capsule_segments()
        segments = (plain(p0), plain(p1))
        world, sets, modulated, stale = self._reshape(x, rotation, segments, inflated, goal, dt)
        t_world = time.perf_counter()

        if tick.ee_velocity is None:
            v_des = modulate(x, goal, modulated, self._params, boundary=self._boundary).velocity
        else:
            v_des = tick.ee_velocity
        v_des = factor * v_des
        t_mod = time.perf_counter()

        box = joint_box(
            q, tick.qdot_prev, dt, robot.q_min, robot.q_max, robot.v_max, robot.a_max,
            cfg.joint_margin_rad, self._jerk, self._accel_prev,
        )  # fmt: skip
        if box.pinned.any() or box.recovering.any():
            flags.add(STATUS_JOINT_RECOVERY)
        clearance = self._clearance(segments, obstacles)
        if clearance < cfg.link_clearance_m - _BREACH_TOLERANCE_M:
            flags.add(FLAG_CLEARANCE_BREACH)
        if self._apf is not None:
            qdot = np.clip(factor * self._apf.solve(q, v_des, sets, dt), box.lower, box.upper)
            rows = DistanceRows.empty(robot.nv)
            slack = 0.0
            t_build = time.perf_counter()
        else:
            safety, link_sets, offsets = self._link_sets(
                world, modulated, inflated, obstacles, stale
            )
            pairs = link_pairs(
                segments, robot.capsule_radii, robot.capsule_movable, link_sets,
                safety + cfg.influence_distance_m, self._hull_pack, offsets,
            )  # fmt: skip
            rows = distance_rows(
                robot, segments, pairs, link_sets, safety, cfg.influence_distance_m,
                cfg.damper_gain, dt,
            )  # fmt: skip
            kin = Kinematics.of(q, robot.ee_jacobian(), rotation)
            repulsion = (
                cfg.stagnation_body_repulsion_weight
                if self._links_on_members
                else cfg.body_repulsion_weight
            )
            tasks = (
                EndEffectorVelocity(v_des, cfg.tracking_weight),
                OrientationHold(
                    self._orientation_target, cfg.orientation_weight, factor * cfg.orientation_gain
                ),
                NullSpacePosture(robot.q_nominal, cfg.posture_weight, factor * cfg.posture_gain),
                JointRecovery(box, cfg.joint_recovery_weight, cfg.joint_recovery_gain),
                Damping(cfg.damping_weight),
                BodyRepulsion(rows, factor * repulsion, safety, cfg.influence_distance_m),
            )
            self_rows = self_collision_rows(
                robot, segments, self._self_pairs, cfg.self_clearance_m,
                cfg.self_influence_distance_m, cfg.damper_gain / cfg.influence_distance_m, dt,
            )  # fmt: skip
            problem = QpProblem(
                total_objective(kin, tasks), box, rows.stacked(self_rows), cfg.slack_weight
            )
            self._last_problem = problem
            t_build = time.perf_counter()
            qdot, slack = self._solve(problem, dt, flags)
        t_solve = time.perf_counter()

        self._progress_flags(flags, goal, x, dt)
        self._accel_prev = (qdot - tick.qdot_prev) / dt
        self._qdot_prev = qdot
        ordered = tuple(sorted(flags, key=_RANK.__getitem__))
        timings = {
            "starworld": t_world - t_start,
            "modulation": t_mod - t_world,
            "qp_build": t_build - t_mod,
            "qp_solve": t_solve - t_build,
            "total": time.perf_counter() - t_start,
        }
        return Command(
            qdot=qdot,
            ee_velocity=v_des,
            world=world,
            obstacles=sets,
            status="+".join(ordered) if ordered else STATUS_OK,
            flags=ordered,
            timings=timings,
            min_distance=float(rows.distance.min()) if rows.count else math.inf,
            clearance=clearance,
            slack=slack,
            active_pairs=rows.count,
        )

    # ---------------------------------------------------------------- stages
    def _settle(
        self, goal: np.ndarray, x: np.ndarray, obstacles: list[Obstacle], dt: float, flags: set
    ) -> float:
        """The factor of every task's target this tick (:class:`_Settling`)."""
        cfg = self.config
        if self._motion_goal is None:
            self._motion_goal = goal.copy()
        elif np.linalg.norm(goal - self._motion_goal) > cfg.goal_tolerance_m:
            self._restart_motion()  # a new goal: a new motion
            self._motion_goal = goal.copy()
        settling = self._settling
        if settling.released(goal, obstacles, cfg.goal_tolerance_m):
            settling.latched_goal = None
            settling.stagnant_s = 0.0
        unreachable = self._unreachable(goal, obstacles)
        if unreachable:
            flags.add(STATUS_UNREACHABLE)
        settle = unreachable or settling.latched_goal is not None
        return settling.fade(settle, dt, cfg.settle_time_s)

    def _unreachable(self, goal: np.ndarray, obstacles: list[Obstacle]) -> bool:
        """Beyond the arm's reach, or inside an (uninflated) obstacle."""
        if np.linalg.norm(goal - self._reach_center) > self._reach_m:
            return True
        for obstacle in obstacles:
            d = goal - obstacle.center
            if float(d @ d) <= obstacle.bounding_radius**2:
                if float(obstacle.signed_distance(goal[None, :])[0]) < 0.0:
                    return True
        return False

    def _reshape(
        self,
        x: np.ndarray,
        rotation: np.ndarray,
        segments: tuple[np.ndarray, np.ndarray],
        inflated: list[Obstacle],
        goal: np.ndarray,
        dt: float,
    ) -> tuple[object | None, tuple, tuple, bool]:
        """(world, the sets avoided, the sets modulated, whether the proxies are stale)."""
        if self._updater is None:
            sets = tuple(inflated)
            return None, sets, sets, False
        cfg = self.config
        self._since_reshape += dt
        period = 0.0 if cfg.reshape_rate_hz is None else 1.0 / cfg.reshape_rate_hz
        if self._world is None or self._since_reshape >= period - 1e-12:
            excluded = self._excluded_points(x, segments, inflated)
            # the hand reaches back from the TCP against its approach axis
            tool = -cfg.tool_length_m * rotation[:, 2] if cfg.tool_length_m > 0.0 else None
            self._world = self._updater.update(inflated, robot=excluded, goal=goal, tool=tool)
            self._since_reshape = 0.0
            self._built_from = inflated
        world = self._world
        # between rebuilds (reshape_rate_hz) the proxies are the last build's: once the
        # obstacles are not the ones it was built from, the link rows go to the current
        # inflated obstacles, which the old proxies may no longer contain
        stale = not _same_objects(inflated, self._built_from)
        sets = tuple(world.proxies)
        # an exact proxy is its obstacle: hand that over (the modulation's closed forms)
        modulated = tuple(p.obstacle if p.obstacle is not None else p for p in sets)
        return world, sets, modulated, stale

    def _link_sets(
        self,
        world: object | None,
        modulated: tuple,
        inflated: list[Obstacle],
        obstacles: list[Obstacle],
        stale: bool,
    ) -> tuple[float, tuple, np.ndarray | None]:
        """(safety distance d_s, the sets of the link rows, their distance offsets)."""
        cfg = self.config
        safety = cfg.link_clearance_m - cfg.margin_m
        # proxies contain their inflated members, so either choice keeps the links
        # link_clearance_m from the real obstacles
        on_proxies = (
            world is not None
            and cfg.link_constraints == "proxies"
            and not self._links_on_members
            and not stale
        )
        link_sets = modulated if on_proxies else tuple(inflated)
        if on_proxies:
            # gap-aware proxies hold their members with the inflation reduced by up to
            # world.shrink: the links must stay that much farther out
            shrink = world.shrink  # type: ignore[attr-defined]
            safety += float(shrink.max()) if shrink.size else 0.0
        link_sets, offsets = self._exact_link_sets(link_sets, inflated, obstacles)
        return safety, link_sets, offsets

    def _clearance(
        self, segments: tuple[np.ndarray, np.ndarray], obstacles: list[Obstacle]
    ) -> float:
        """Smallest link-capsule distance to a real obstacle within reach, m (else inf)."""
        if not obstacles:
            return math.inf
        robot = self.robot
        cfg = self.config
        pairs = pair_distances(
            segments, robot.capsule_radii, robot.capsule_movable, obstacles,
            cfg.link_clearance_m + cfg.influence_distance_m,
        )  # fmt: skip
        return float(pairs.distance.min()) if len(pairs) else math.inf

    def _solve(self, problem: QpProblem, dt: float, flags: set) -> tuple[np.ndarray, float]:
        """The QP's answer, checked, as (qdot, largest slack); the brake if it fails."""
        solution = solve(problem, self._backend)
        box = problem.box
        if solution.ok:
            qdot = np.clip(solution.qdot, box.lower, box.upper)
            _, violation = problem.residuals(qdot, solution.slack)
            if np.isfinite(qdot).all() and violation <= self.config.constraint_tolerance:
                slack = float(solution.slack.max()) if solution.slack.size else 0.0
                if slack > self.config.constraint_tolerance:
                    flags.add(STATUS_SLACK)
                return qdot, slack
        flags.add(STATUS_FALLBACK)
        return _brake(self._qdot_prev, box), 0.0

    def _progress_flags(self, flags: set, goal: np.ndarray, x: np.ndarray, dt: float) -> None:
        """Goal reached, stagnation (with its recovery and, when it lasts, settling)."""
        cfg = self.config
        d = goal - x
        distance_to_goal = math.sqrt(float(d @ d))
        settling = self._settling
        self._since_turn += dt
        if distance_to_goal <= cfg.goal_tolerance_m:
            flags.add(STATUS_GOAL)
            settling.stagnant_s = 0.0
            return
        if not self._stagnation.update(distance_to_goal, dt):
            settling.stagnant_s = 0.0
            return
        flags.add(STATUS_STAGNATION)
        settling.stagnant_s += dt
        if settling.latched_goal is not None or STATUS_UNREACHABLE in flags:
            return
        if cfg.settle_after_s is not None and settling.stagnant_s >= cfg.settle_after_s:
            settling.latch(goal, self._inflation_sources())
            return
        if self._recover(d):
            flags.add(FLAG_SIDES_TURNED)

    def _inflation_sources(self) -> list[Obstacle]:
        """This tick's (uninflated) obstacles, in order."""
        return [pair[0] for pair in self._inflation.values()]

    def _recover(self, axis: np.ndarray) -> bool:
        """Deadlock recovery: go around the clusters on another side.

        At the first stagnation, then at most once per two stagnation windows (the
        way around the other side may lead away from the goal for a while). The
        first stagnation also moves the link rows from the proxies to the inflated
        obstacles for the rest of the motion: a link resting on a proxy may then
        slide into the gap the reshaping filled, still ``link_clearance_m`` from every
        real obstacle; and the body repulsion becomes
        ``stagnation_body_repulsion_weight``, which pushes pinned links off their
        rows in the end effector's null space. Returns True when sides were turned.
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

    def _braking_command(self, tick: _Input, t_start: float) -> Command:
        """The answer to an unexpected error: brake within the joint limits."""
        robot = self.robot
        try:
            box = joint_box(
                tick.q, tick.qdot_prev, tick.dt, robot.q_min, robot.q_max, robot.v_max,
                robot.a_max, self.config.joint_margin_rad,
            )  # fmt: skip
            qdot = _brake(tick.qdot_prev, box)
        except Exception:  # noqa: BLE001 - the limits alone, if even the box fails
            step = robot.a_max * tick.dt
            prev = tick.qdot_prev
            qdot = np.sign(prev) * np.maximum(np.abs(prev) - step, 0.0)
        if not np.isfinite(qdot).all():
            qdot = np.zeros(robot.nv)
        self._accel_prev = (qdot - tick.qdot_prev) / tick.dt
        self._qdot_prev = qdot
        flags = (FLAG_INTERNAL_ERROR, STATUS_FALLBACK)
        return Command(
            qdot=qdot,
            ee_velocity=np.zeros(3),
            world=None,
            obstacles=(),
            status="+".join(flags),
            flags=flags,
            timings={"total": time.perf_counter() - t_start},
            min_distance=math.inf,
            clearance=math.inf,
            slack=0.0,
            active_pairs=0,
        )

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


def _brake(qdot_prev: np.ndarray, box: JointBox) -> np.ndarray:
    """Toward rest as fast as the box (which holds the rate limit) allows."""
    return np.clip(np.zeros_like(qdot_prev), box.lower, box.upper)
