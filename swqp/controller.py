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
from swqp.geometry.table import ShapeTable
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
    solve,
    total_objective,
)
from swqp.qp.self_collision import robot_self_pairs, self_collision_rows
from swqp.robots.base import RobotModel, reach_radius
from swqp.sets import SetPack
from swqp.starworld.hull import Proxy
from swqp.starworld.kernel import SIMPLEX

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


@dataclass(frozen=True)
class _Scene:
    """The obstacles of a tick in the forms the stages use (kept while they are the same
    objects: a static scene hands the same obstacles every tick).

    Attributes:
        obstacles: the (uninflated) obstacles.
        raw: their shape table (margins 0): clearance, the goal's containment.
        grown: the same grown by the margin (exactly: rounded edges and corners).
        sets: one exact proxy per obstacle grown by the margin: raw mode's sets, and the
            link rows' sets when they are on the obstacles.
    """

    obstacles: tuple[Obstacle, ...]
    raw: ShapeTable
    grown: ShapeTable
    sets: tuple[Proxy, ...]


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
        # the sets of the modulation and of the link rows, packed (kept for the same sets)
        self._modulated: SetPack | None = None
        self._linked: SetPack | None = None
        self._self_pairs = robot_self_pairs(robot)
        self.last_error: BaseException | None = None
        if mode == "starworld":
            from swqp.starworld import StarWorldUpdater  # noqa: PLC0415

            self._updater = StarWorldUpdater(margin=cfg.margin_m)
        from swqp._compile import warm_up  # noqa: PLC0415

        warm_up()  # the compiled kernels: loaded (or compiled once) now, not in a tick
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
        self._scene: _Scene | None = None
        self._since_reshape = np.inf
        self._built_from: tuple[Obstacle, ...] = ()  # the obstacles of the last build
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
        last = self._scene
        known = {id(o) for o in last.obstacles} if last is not None else set()
        for i, obstacle in enumerate(obstacles):
            if id(obstacle) in known:  # last tick's, checked then (they are immutable)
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
        # C-ordered writable copies of other layouts: the compiled kernels are loaded for
        # these, and a read-only or strided array would compile them again in the tick
        v = None if v is None else plain(v)
        return _Input(plain(qv), plain(g), list(obstacles), step, v, plain(prev))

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
        """The pipeline of one tick (module docstring), stage by stage."""
        robot = self.robot
        q, goal, dt = tick.q, tick.goal, tick.dt
        robot.forward(q)
        x = plain(robot.ee_position())
        rotation = robot.ee_rotation()
        if self._orientation_target is None:
            self._orientation_target = rotation
        p0, p1 = robot.capsule_segments()
        segments = (plain(p0), plain(p1))
        flags: set[str] = set()
        scene = self._scene_of(tick.obstacles)
        factor = self._settle(goal, x, tick.obstacles, dt, flags)

        world, sets, stale = self._reshape(x, rotation, segments, scene, goal, dt)
        t_world = time.perf_counter()
        v_des = self._velocity_target(x, goal, sets, tick.ee_velocity, factor)
        t_mod = time.perf_counter()
        box = self._joint_box(tick, flags)
        if self._apf is not None:
            rows = DistanceRows.empty(robot.nv)
            clearance = self._clearance(segments, scene)
            t_build = time.perf_counter()
            qdot = np.clip(factor * self._apf.solve(q, v_des, sets, dt), box.lower, box.upper)
            slack = 0.0
        else:
            rows, safety, clearance = self._rows(world, sets, scene, stale, segments, dt)
            problem = self._problem(q, rotation, v_des, box, rows, safety, factor, segments, dt)
            t_build = time.perf_counter()
            qdot, slack = self._solve(problem, flags)
        t_solve = time.perf_counter()
        if clearance < self.config.link_clearance_m - _BREACH_TOLERANCE_M:
            flags.add(FLAG_CLEARANCE_BREACH)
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

    def _velocity_target(
        self,
        x: np.ndarray,
        goal: np.ndarray,
        sets: tuple,
        given: np.ndarray | None,
        factor: float,
    ) -> np.ndarray:
        """The end-effector velocity target: the modulated attractor (or the caller's),
        faded by the settling factor, m/s."""
        if given is None:
            self._modulated = SetPack.of(sets, self._modulated)
            given = modulate(x, goal, self._modulated, self._params, self._boundary).velocity
        return factor * given

    def _joint_box(self, tick: _Input, flags: set) -> JointBox:
        robot, cfg = self.robot, self.config
        box = joint_box(
            tick.q, tick.qdot_prev, tick.dt, robot.q_min, robot.q_max, robot.v_max,
            robot.a_max, cfg.joint_margin_rad, self._jerk, self._accel_prev,
        )  # fmt: skip
        if box.pinned.any() or box.recovering.any():
            flags.add(STATUS_JOINT_RECOVERY)
        return box

    def _rows(
        self,
        world: object | None,
        sets: tuple,
        scene: _Scene,
        stale: bool,
        segments: tuple[np.ndarray, np.ndarray],
        dt: float,
    ) -> tuple[DistanceRows, float, float]:
        """(the distance rows, their safety distance d_s, the links' clearance to the real
        obstacles): rows at every pair within reach, and at the ends of the axes."""
        robot, cfg = self.robot, self.config
        safety, link_sets = self._link_sets(world, sets, scene, stale)
        self._linked = pack = SetPack.of(link_sets, self._linked)
        pairs = link_pairs(
            segments, robot.capsule_radii, robot.capsule_movable, pack,
            safety + cfg.influence_distance_m,
        )  # fmt: skip
        rows = distance_rows(
            robot, segments, pairs, pack, safety, cfg.influence_distance_m, cfg.damper_gain, dt
        )
        if link_sets is scene.sets:  # the obstacles grown by the margin: the same reach
            near = pairs.distance
            clearance = float(near.min()) + cfg.margin_m if near.size else math.inf
        else:
            clearance = self._clearance(segments, scene)
        return rows, safety, clearance

    def _problem(
        self,
        q: np.ndarray,
        rotation: np.ndarray,
        v_des: np.ndarray,
        box: JointBox,
        rows: DistanceRows,
        safety: float,
        factor: float,
        segments: tuple[np.ndarray, np.ndarray],
        dt: float,
    ) -> QpProblem:
        """The tick's QP: the tasks' objective, the joint box, the obstacle rows and the
        self-collision rows (the tasks see only the obstacle rows)."""
        cfg, robot = self.config, self.robot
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
        kin = Kinematics.of(q, robot.ee_jacobian(), rotation)
        self_rows = self_collision_rows(
            robot, segments, self._self_pairs, cfg.self_clearance_m,
            cfg.self_influence_distance_m, cfg.damper_gain / cfg.influence_distance_m, dt,
        )  # fmt: skip
        problem = QpProblem(
            total_objective(kin, tasks), box, rows.stacked(self_rows), cfg.slack_weight
        )
        self._last_problem = problem
        return problem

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
        unreachable = self._unreachable(goal)
        if unreachable:
            flags.add(STATUS_UNREACHABLE)
        settle = unreachable or settling.latched_goal is not None
        return settling.fade(settle, dt, cfg.settle_time_s)

    def _unreachable(self, goal: np.ndarray) -> bool:
        """Beyond the arm's reach, or inside an (uninflated) obstacle."""
        if np.linalg.norm(goal - self._reach_center) > self._reach_m:
            return True
        raw = self._scene.raw  # type: ignore[union-attr]
        rows = np.arange(len(raw))
        return bool(raw.inside(rows, goal[None, :]).any())

    def _scene_of(self, obstacles: list[Obstacle]) -> _Scene:
        """The tick's :class:`_Scene`: last tick's if the obstacles are the same objects."""
        last = self._scene
        if (
            last is not None
            and len(last.obstacles) == len(obstacles)
            and all(a is b for a, b in zip(last.obstacles, obstacles, strict=True))
        ):
            return last
        margin = self.config.margin_m
        raw = ShapeTable(obstacles)
        sets = tuple(
            Proxy.exact(i, o, margin, 0.0, o.center + 1e-9 * SIMPLEX[o.dim][:, : o.dim])
            for i, o in enumerate(obstacles)
        )
        self._scene = _Scene(tuple(obstacles), raw, raw.with_margin(margin), sets)
        return self._scene

    def _reshape(
        self,
        x: np.ndarray,
        rotation: np.ndarray,
        segments: tuple[np.ndarray, np.ndarray],
        scene: _Scene,
        goal: np.ndarray,
        dt: float,
    ) -> tuple[object | None, tuple, bool]:
        """(world, the sets to avoid, whether the proxies are stale)."""
        if self._updater is None:
            return None, scene.sets, False
        cfg = self.config
        self._since_reshape += dt
        period = 0.0 if cfg.reshape_rate_hz is None else 1.0 / cfg.reshape_rate_hz
        if self._world is None or self._since_reshape >= period - 1e-12:
            excluded = self._excluded_points(x, segments, scene)
            # the hand reaches back from the TCP against its approach axis
            tool = -cfg.tool_length_m * rotation[:, 2] if cfg.tool_length_m > 0.0 else None
            self._world = self._updater.update(
                scene.obstacles, robot=excluded, goal=goal, tool=tool
            )
            self._since_reshape = 0.0
            self._built_from = scene.obstacles
        # between rebuilds (reshape_rate_hz) the proxies are the last build's: once the
        # obstacles are not the ones it was built from, the link rows go to the current
        # obstacles, which the old proxies may no longer contain
        stale = scene.obstacles is not self._built_from
        return self._world, tuple(self._world.proxies), stale

    def _link_sets(
        self, world: object | None, sets: tuple, scene: _Scene, stale: bool
    ) -> tuple[float, tuple]:
        """(safety distance d_s, the sets of the link rows)."""
        cfg = self.config
        safety = cfg.link_clearance_m - cfg.margin_m
        # proxies contain their grown members, so either choice keeps the links
        # link_clearance_m from the real obstacles
        on_proxies = (
            world is not None
            and cfg.link_constraints == "proxies"
            and not self._links_on_members
            and not stale
        )
        if not on_proxies:
            return safety, scene.sets
        # gap-aware proxies hold their members with the inflation reduced by up to
        # world.shrink: the links must stay that much farther out
        shrink = world.shrink  # type: ignore[attr-defined]
        return safety + (float(shrink.max()) if shrink.size else 0.0), sets

    def _clearance(self, segments: tuple[np.ndarray, np.ndarray], scene: _Scene) -> float:
        """Smallest link-capsule distance to a real obstacle within reach, m (else inf)."""
        if not scene.obstacles:
            return math.inf
        robot = self.robot
        cfg = self.config
        idx = self._movable
        p0, p1 = segments
        reach = cfg.link_clearance_m + cfg.influence_distance_m
        dist = scene.raw.capsule_pairs(p0[idx], p1[idx], robot.capsule_radii[idx], reach)[2]
        return float(dist.min()) if dist.size else math.inf

    def _solve(self, problem: QpProblem, flags: set) -> tuple[np.ndarray, float]:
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
            settling.latch(goal, list(self._scene.obstacles))  # type: ignore[union-attr]
            return
        if self._recover(d):
            flags.add(FLAG_SIDES_TURNED)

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

    def _excluded_points(
        self, x: np.ndarray, segments: tuple[np.ndarray, np.ndarray], scene: _Scene
    ) -> np.ndarray:
        """End-effector and link-axis points the star world must keep outside every proxy.

        Axis points already inside a grown obstacle are left out: the links may enter the
        inflation layer (the QP keeps them ``link_clearance_m`` from the real obstacle), and
        such a point cannot be excluded from a set that contains it.
        """
        p0, p1 = segments
        mov = self._movable
        points = np.concatenate([x[None, :], p0[mov], 0.5 * (p0[mov] + p1[mov]), p1[mov]])
        grown = scene.grown
        if len(grown):
            keep = ~grown.inside(np.arange(len(grown)), points).any(axis=0)
            keep[0] = True
            points = points[keep]
        return points


def _brake(qdot_prev: np.ndarray, box: JointBox) -> np.ndarray:
    """Toward rest as fast as the box (which holds the rate limit) allows."""
    return np.clip(np.zeros_like(qdot_prev), box.lower, box.upper)
