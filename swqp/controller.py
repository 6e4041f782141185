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
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from swqp._validation import plain
from swqp.command import (
    BREACH_TOLERANCE_M,
    FLAG_CLEARANCE_BREACH,
    FLAG_SIDES_TURNED,
    STATUS_OK,
    Command,
    by_severity,
)
from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.ik_apf import ApfIk
from swqp.link_sets import (
    TickScene,
    excluded_points,
    field_scene,
    goal_sets,
    link_clearance,
    link_sets,
    scene_of,
)
from swqp.modulation import ModulationParams, clear_goal_radius, modulate
from swqp.qp import (
    DistanceRows,
    QpProblem,
    distance_rows,
    link_pairs,
    make_backend,
)
from swqp.qp.self_collision import robot_self_pairs
from swqp.qp.tasks import TurnWay, rotation_error
from swqp.robots.base import RobotModel, reach_ball
from swqp.safety_filter import braking_command, checked_solution, tick_box
from swqp.sets import SetPack
from swqp.stagnation import GoalProgress
from swqp.tick_input import TickInput, validate_tick
from swqp.tick_problem import TickTargets, target_rows, tick_problem
from swqp.workspace import WorkspaceBoundary

if TYPE_CHECKING:
    from swqp.geometry.table import ShapeTable
    from swqp.guide import Guide, Steering

MODES = ("raw", "starworld")
#: execution layers: our whole-body QP, or the paper's IK + null-space APF
IK_LAYERS = ("qp", "apf")


class Controller:
    """Reactive whole-body controller of a robot arm.

    Args:
        robot: a :class:`swqp.robots.RobotModel` (e.g. :class:`swqp.Panda`).
        mode: ``"starworld"`` (reshape, then modulate) or ``"raw"`` (modulate
            around each inflated obstacle, the paper's baseline).
        config: tunables; :class:`ControllerConfig` defaults if ``None``.
        boundary: reachable-workspace boundary for the DS; by default, in
            ``"starworld"`` mode, a ball about ``robot.workspace_center`` (the
            shoulder) of the arm's reach (:attr:`reach_m`) or of
            ``config.workspace_radius_m`` when that is set, so that the field does
            not push the end-effector where the arm cannot go.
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
        self._jerk = cfg.jerk_per_joint(robot.nv)
        center = getattr(robot, "workspace_center", None)
        self._reach_center, self._reach_m = reach_ball(robot)
        default_boundary = mode == "starworld" and cfg.workspace_boundary and center is not None
        if boundary is None and default_boundary:
            # the arm's reach: a goal outside it is the one flagged unreachable
            boundary = WorkspaceBoundary(center, radius=cfg.workspace_radius_m or self._reach_m)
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

            self._updater = StarWorldUpdater(margin=cfg.margin_m, goal_room_m=cfg.goal_room_m)
        self._guide = None
        if cfg.guide is not None:
            from swqp.guide import Guide  # noqa: PLC0415  (the optional extra swqp[guide])

            self._guide = Guide(robot, cfg)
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
        self._orientation_goal: np.ndarray | None = None
        self._turn = TurnWay()  # the way round to the pose goal's rotation
        self._progress = GoalProgress(self.config)
        self._world = None
        self._last_problem: QpProblem | None = None
        self._scene: TickScene | None = None
        self._field_cache: tuple | None = None
        self._target_pack = None
        self._goal_sets: tuple = (None, b"", ())
        self._since_reshape = np.inf
        self._built_from: tuple[Obstacle, ...] = ()  # the obstacles of the last build
        self._backend.reset()
        if self._updater is not None:
            self._updater.reset()
        if self._apf is not None:
            self._apf.reset()
        if self._guide is not None:
            self._guide.reset()

    @property
    def guide(self) -> Guide | None:
        """The global guide (``ControllerConfig.guide``), or ``None``: its counters,
        plan times and path (:class:`swqp.guide.Guide`)."""
        return self._guide

    @property
    def last_problem(self) -> QpProblem | None:
        """The QP of the last :meth:`step`, for inspection (``None`` before the first)."""
        return self._last_problem

    @property
    def boundary(self) -> WorkspaceBoundary | None:
        """The workspace boundary of the end effector's field (``None``: none)."""
        return self._boundary

    @property
    def reach_m(self) -> float:
        """Distance from ``robot.workspace_center`` beyond which a goal is unreachable, m."""
        return self._reach_m

    # -------------------------------------------------------------------- step
    def step(
        self,
        q: np.ndarray,
        goal: np.ndarray,
        obstacles: Sequence[Obstacle],
        dt: float,
        ee_velocity: np.ndarray | None = None,
        qdot_measured: np.ndarray | None = None,
        orientation: np.ndarray | None = None,
        target: Obstacle | str | None = None,
    ) -> Command:
        """One control tick.

        Args:
            q: (nv,) measured joint positions, rad, inside the joint limits (up to
                1e-3 rad past them is accepted; the joint may then not go further).
            goal: (3,) end-effector goal in the world frame, m; or a (4, 4) pose of the
                tool frame (position and rotation, as ``orientation``).
            obstacles: current UNinflated obstacles (with their velocities).
            dt: control period, s, in (0, 1]: the command is held for ``dt``.
            ee_velocity: (3,) optional end-effector velocity target, m/s, used
                instead of the modulated one (the QP's hard constraints still
                apply): for stacks that plan the end-effector motion themselves.
            qdot_measured: (nv,) optional measured joint velocity, rad/s: the rate
                limit then starts from it instead of from the previous command.
            orientation: the tool frame's goal rotation in the world frame, a (3, 3)
                matrix or a quaternion (w, x, y, z); ``None``: the orientation is free
                (held at the start's with ``ControllerConfig.orientation_weight``).
                The position stays the primary task: the orientation's error enters
                the objective with ``goal_orientation_weight`` and
                ``orientation_gain``, and the end effector's field shapes the path.
            target: the object being grasped: one of ``obstacles`` or its ``name``. The
                end effector's field and the star world leave it out, the robot's grasp
                capsules (``robot.grasp_capsules``: the Panda's hand and fingers) may
                come as close to it as touching its real shape (distance >= 0), and
                every other link keeps ``link_clearance_m`` from it.

        Returns:
            the :class:`Command` of this tick.

        Raises:
            InvalidInputError: for invalid input (it names the argument).
        """
        t_start = time.perf_counter()
        known = self._scene.obstacles if self._scene is not None else ()
        tick = validate_tick(
            self.robot, q, goal, obstacles, dt, ee_velocity, qdot_measured, self._qdot_prev,
            known, orientation, target,
        )  # fmt: skip
        try:
            return self._tick(tick, t_start)
        except Exception as exc:  # noqa: BLE001 - a bug must reach the robot as a brake
            self.last_error = exc
            return self._braking_command(tick, t_start)

    def _tick(self, tick: TickInput, t_start: float) -> Command:
        """The pipeline of one tick (module docstring), stage by stage."""
        robot = self.robot
        q, goal, dt = tick.q, tick.goal, tick.dt
        robot.forward(q)
        x = plain(robot.ee_position())
        rotation = robot.ee_rotation()
        if self._orientation_target is None:
            self._orientation_target = rotation
        self._orientation_goal = tick.orientation
        p0, p1 = robot.capsule_segments()
        segments = (plain(p0), plain(p1))
        flags: set[str] = set()
        scene = self._scene = scene_of(self._scene, tick.obstacles, self.config.margin_m)
        self._field_cache = field_scene(self._field_cache, scene, tick.target, self.config.margin_m)
        field = self._field_cache[2]  # without a grasp target
        factor = self._settle(goal, tick.obstacles, dt, flags)
        # the pose goal's rotation still to turn (rotation vector, rad), or None
        turn = None if tick.orientation is None else rotation_error(tick.orientation, rotation)
        steer = None
        if self._guide is not None:
            stalled = self._progress.settling.stagnant_s > 0.0
            steer = self._guide.steer(q, x, goal, tick.orientation, scene,
                                      tick.target, stalled, dt, flags)  # fmt: skip
        attractor = goal if steer is None else steer.attractor

        world, sets, stale = self._reshape(x, rotation, segments, field, attractor, dt)
        t_world = time.perf_counter()
        v_des = self._velocity_target(x, attractor, sets, field.raw, tick.ee_velocity, factor)
        t_mod = time.perf_counter()
        box = tick_box(robot, tick, self.config.joint_margin_rad, self._jerk, self._accel_prev,
                       flags)  # fmt: skip
        if self._apf is not None:
            rows = DistanceRows.empty(robot.nv)
            clearance = link_clearance(robot, self._movable, segments, field, self.config)
            t_build = time.perf_counter()
            qdot = np.clip(factor * self._apf.solve(q, v_des, sets, dt), box.lower, box.upper)
            slack = 0.0
        else:
            rows, safety, clearance = self._rows(world, sets, field, stale, segments, dt)
            if tick.target is not None:
                pack = SetPack.of((scene.sets[tick.target],), self._target_pack)
                self._target_pack = pack
                rows, clearance = target_rows(robot, self.config, pack, rows, clearance,
                                              segments, dt)  # fmt: skip
            problem = self._last_problem = tick_problem(
                robot, self.config, q, rotation, v_des, box, rows, safety, factor, segments,
                self._self_pairs, self._targets(steer, q, x, turn, goal), dt,
            )  # fmt: skip
            t_build = time.perf_counter()
            qdot, slack = checked_solution(
                problem, self._backend, self._qdot_prev, self.config.constraint_tolerance, flags
            )
        t_solve = time.perf_counter()
        if clearance < self.config.link_clearance_m - BREACH_TOLERANCE_M:
            flags.add(FLAG_CLEARANCE_BREACH)
        to_go = None if steer is None else steer.remaining_m
        angle = None if turn is None else float(np.linalg.norm(turn))
        self._progress.update(flags, goal, x, dt, scene.obstacles, self._updater, to_go, angle)
        if FLAG_SIDES_TURNED in flags:
            self._since_reshape = np.inf  # rebuild on the next tick

        self._accel_prev = (qdot - tick.qdot_prev) / dt
        self._qdot_prev = qdot
        ordered = by_severity(flags)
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
        raw: ShapeTable,
        given: np.ndarray | None,
        factor: float,
    ) -> np.ndarray:
        """The end-effector velocity target: the modulated attractor (or the caller's),
        faded by the settling factor, m/s. With the QP (whose rows keep the links'
        clearance) the field is the attractor's in the clear goal ball about the goal,
        free of the ``raw`` obstacles (:func:`~swqp.modulation.clear_goal_radius`) and
        inside the workspace boundary."""
        if given is None:
            cfg = self.config
            pack = self._modulated = SetPack.of(sets, self._modulated)
            cap = cfg.goal_clear_m if self._apf is None else 0.0
            d = goal - x
            if d @ d >= cap * cap:  # the ball cannot hold x: no need to know its radius
                cap = 0.0
            elif self._boundary is not None:  # and it stays inside the workspace
                cap = min(cap, max(float(self._boundary.distance(goal[None, :])[0]), 0.0))
            clear = clear_goal_radius(goal, raw, cfg.link_clearance_m, cap)
            given = modulate(x, goal, pack, self._params, self._boundary, clear).velocity
        return factor * given

    def _rows(
        self,
        world: object | None,
        sets: tuple,
        scene: TickScene,
        stale: bool,
        segments: tuple[np.ndarray, np.ndarray],
        dt: float,
    ) -> tuple[DistanceRows, float, float]:
        """(the distance rows, their safety distance d_s, the links' clearance to the real
        obstacles): rows at every pair within reach, and at the ends of the axes."""
        robot, cfg = self.robot, self.config
        safety, linked, on_obstacles = link_sets(
            world, sets, scene, stale, cfg, self._progress.links_on_members
        )
        self._linked = pack = SetPack.of(linked, self._linked, self._modulated)
        pairs = link_pairs(
            segments, robot.capsule_radii, robot.capsule_movable, pack,
            safety + cfg.influence_distance_m,
        )  # fmt: skip
        rows = distance_rows(
            robot, segments, pairs, pack, safety, cfg.influence_distance_m, cfg.damper_gain, dt
        )
        if on_obstacles:  # the obstacles grown by the margin: the same reach
            near = pairs.distance
            clearance = float(near.min()) + cfg.margin_m if near.size else math.inf
        else:
            clearance = link_clearance(robot, self._movable, segments, scene, cfg)
        return rows, safety, clearance

    def _targets(
        self,
        steer: Steering | None,
        q: np.ndarray,
        x: np.ndarray,
        turn: np.ndarray | None,
        goal: np.ndarray,
    ) -> TickTargets:
        """The posture and rotation targets: a guide's path (``steer``), else the pose
        goal's rotation (faded with the tool's distance from the goal:
        :meth:`ControllerConfig.goal_rotation_share`; the way round: :class:`TurnWay`),
        else the rotation held since the start."""
        cfg, robot = self.config, self.robot
        pinned = self._progress.links_on_members
        repulsion = cfg.stagnation_body_repulsion_weight if pinned else cfg.body_repulsion_weight
        if steer is not None:
            w = steer.posture_weight
            return TickTargets(steer.posture, w, steer.rotation, w, 0.0, repulsion)
        goal_rotation, posture = self._orientation_goal, (robot.q_nominal, cfg.posture_weight)
        if goal_rotation is None:
            hold = self._orientation_target
            return TickTargets(*posture, hold, cfg.orientation_weight, 0.0, repulsion)
        share = cfg.goal_rotation_share(float(np.linalg.norm(x - goal)))
        weight = share * cfg.goal_orientation_weight
        long_way = weight > 0.0 and self._turn.long_way(
            robot, q, turn, goal_rotation.tobytes(), cfg.joint_margin_rad
        )
        return TickTargets(*posture, goal_rotation, weight, share, repulsion, long_way)

    # ---------------------------------------------------------------- stages
    def _settle(self, goal: np.ndarray, obstacles: list[Obstacle], dt: float, flags: set) -> float:
        """The factor of every task's target this tick (:class:`swqp.stagnation.Settling`);
        a goal moved by more than the goal tolerance starts a new motion."""
        self._progress = self._progress.toward(goal)
        return self._progress.settle(goal, obstacles, self._unreachable(goal), dt, flags)

    def _unreachable(self, goal: np.ndarray) -> bool:
        """Beyond the arm's reach, or inside an (uninflated) obstacle."""
        if np.linalg.norm(goal - self._reach_center) > self._reach_m:
            return True
        raw = self._field_cache[2].raw  # type: ignore[index]  (without a grasp target)
        rows = np.arange(len(raw))
        return bool(raw.inside(rows, goal[None, :]).any())

    def _reshape(
        self,
        x: np.ndarray,
        rotation: np.ndarray,
        segments: tuple[np.ndarray, np.ndarray],
        scene: TickScene,
        goal: np.ndarray,
        dt: float,
    ) -> tuple[object | None, tuple, bool]:
        """(world, the sets to avoid, whether the proxies are stale)."""
        cfg = self.config
        if self._updater is None:
            self._goal_sets = goal_sets(self._goal_sets, scene, goal, cfg)
            return None, self._goal_sets[2], False
        self._since_reshape += dt
        period = 0.0 if cfg.reshape_rate_hz is None else 1.0 / cfg.reshape_rate_hz
        if self._world is None or self._since_reshape >= period - 1e-12:
            excluded = excluded_points(x, segments, scene, self._movable)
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

    def _braking_command(self, tick: TickInput, t_start: float) -> Command:
        """The answer to an unexpected error: brake within the joint limits."""
        cmd = braking_command(self.robot, tick, self.config.joint_margin_rad, t_start)
        self._accel_prev = (cmd.qdot - tick.qdot_prev) / tick.dt
        self._qdot_prev = cmd.qdot
        return cmd
