"""NEO's control tick (:mod:`swqp.peers.neo`): servo, joint box, dampers, QP, check."""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swqp._validation import plain
from swqp.command import (
    BREACH_TOLERANCE_M,
    FLAG_CLEARANCE_BREACH,
    STATUS_FALLBACK,
    STATUS_OK,
    STATUS_SLACK,
    STATUS_UNREACHABLE,
    Command,
    by_severity,
)
from swqp.config import ControllerConfig
from swqp.geometry.base import Obstacle
from swqp.link_sets import TickScene, scene_of
from swqp.peers.manipulability import manipulability_jacobian
from swqp.peers.neo.params import NeoParams
from swqp.peers.neo.qp import NeoProblem, joint_dampers, neo_problem, solve_neo
from swqp.qp import DistanceRows, JointBox, Pairs, distance_rows, pair_distances
from swqp.qp.tasks import rotation_error
from swqp.robots.base import RobotModel, reach_ball
from swqp.safety_filter import brake, braking_command, tick_box
from swqp.sets import SetPack
from swqp.stagnation import GoalProgress
from swqp.tick_input import TickInput, validate_tick


@dataclass(frozen=True)
class NeoStep:
    r"""What one tick of :class:`NeoController` computed, for inspection and tests.

    Attributes:
        problem: the tick's :class:`NeoProblem`.
        status: ``"optimal"``, ``"held"`` / ``"relaxed"`` (rows relaxed within their caps /
            beyond them), ``"infeasible"`` or ``"failed: ..."``, or ``"rejected"`` (solved,
            but a row was violated after the clip).
        solution: (N,) the QP's optimum, or ``None``.
        slack: (m,) :math:`\delta` of the optimum (zeros without one).
        row_slack: (k,) the slack of each row of ``A_in`` (zeros unless relaxed).
        error: pose error e, m (+ rad).
        manipulability: Yoshikawa's m at q.
    """

    problem: NeoProblem
    status: str
    solution: np.ndarray | None
    slack: np.ndarray
    row_slack: np.ndarray
    error: float
    manipulability: float


def servo_velocity(
    x: np.ndarray,
    rotation: np.ndarray,
    goal: np.ndarray,
    goal_rotation: np.ndarray | None,
    params: NeoParams,
) -> tuple[np.ndarray, float]:
    """The P-servo's spatial velocity toward the goal and the pose error e.

    Returns:
        (ν, e): ν (3,) m/s for a position goal, (6,) linear then angular for a pose goal;
        e = |x_g - x| (+ |log(R_g R^T)| for a pose goal), m (+ rad).
    """
    linear = goal - x
    error = float(np.linalg.norm(linear))
    parts = [_capped(params.servo_gain * linear, params.max_linear_speed_mps)]
    if goal_rotation is not None:
        turn = rotation_error(goal_rotation, rotation)
        error += float(np.linalg.norm(turn))
        parts.append(_capped(params.servo_gain * turn, params.max_angular_speed_rps))
    return np.concatenate(parts), error


def _capped(v: np.ndarray, cap: float) -> np.ndarray:
    """``v`` scaled down (not turned) to norm <= ``cap``."""
    norm = float(np.linalg.norm(v))
    return v * (cap / norm) if norm > cap else v


def _subset(pairs: Pairs, keep: np.ndarray) -> Pairs:
    return Pairs(pairs.capsule[keep], pairs.obstacle[keep], pairs.distance[keep],
                 pairs.t[keep], pairs.normal[keep])  # fmt: skip


# -------------------------------------------------------------- controller
class NeoController:
    """NEO as a drop-in for :class:`swqp.Controller` (same :meth:`step`, same
    :class:`~swqp.Command`), so that :func:`swqp.simulate` and the campaign run it unchanged.

    Args:
        robot: a :class:`swqp.robots.RobotModel` (revolute serial chain).
        config: swqp's tunables; NEO reads the control rate, ``link_clearance_m`` (d_s),
            ``influence_distance_m`` (d_i - d_s), ``joint_margin_rad`` (ρ_s and the joint
            box), ``jerk_max``, ``goal_tolerance_m``, the stagnation window and
            ``constraint_tolerance``. :class:`ControllerConfig` defaults if ``None``.
        params: NEO's gains; :class:`NeoParams` defaults if ``None``.
    """

    #: the campaign's name of this controller
    mode = "neo"

    def __init__(
        self,
        robot: RobotModel,
        config: ControllerConfig | None = None,
        params: NeoParams | None = None,
    ) -> None:
        self.robot = robot
        self.config = config or ControllerConfig()
        self.params = params or NeoParams()
        self._jerk = self.config.jerk_per_joint(robot.nv)
        self._reach_center, self._reach_m = reach_ball(robot)
        self.last_error: BaseException | None = None
        from swqp._compile import warm_up  # noqa: PLC0415

        warm_up()  # the compiled distance and box kernels: loaded now, not in a tick
        self.reset()

    def reset(self) -> None:
        """Forget the motion: previous command (now zero), stagnation watch, last step."""
        nv = self.robot.nv
        self._qdot_prev = np.zeros(nv)
        self._accel_prev = np.zeros(nv)
        self._progress = GoalProgress(self.config)
        self._scene: TickScene | None = None
        self._pack: SetPack | None = None
        self.last_step: NeoStep | None = None

    @property
    def last_problem(self) -> NeoProblem | None:
        """The QP of the last :meth:`step` (``None`` before the first)."""
        return None if self.last_step is None else self.last_step.problem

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
        """One control tick; the arguments are :meth:`swqp.Controller.step`'s.

        ``ee_velocity`` replaces the servo's linear velocity; with a grasp ``target`` the
        robot's grasp capsules get d_s = 0 against it (they may touch its real shape),
        every other pair keeps d_s = ``link_clearance_m``.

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
        """Servo, box, dampers, QP, check: the steps of :mod:`swqp.peers.neo` in order."""
        robot, cfg, params = self.robot, self.config, self.params
        q, goal, dt = tick.q, tick.goal, tick.dt
        flags: set[str] = set()
        robot.forward(q)
        x = plain(robot.ee_position())
        jacobian = np.asarray(robot.ee_jacobian(), dtype=float)
        p0, p1 = robot.capsule_segments()
        segments = (plain(p0), plain(p1))
        scene = self._scene = scene_of(self._scene, tick.obstacles, 0.0)  # the real shapes
        self._progress = self._progress.toward(goal)
        if self._unreachable(goal, scene):
            flags.add(STATUS_UNREACHABLE)

        nu, error = servo_velocity(x, robot.ee_rotation(), goal, tick.orientation, params)
        if tick.ee_velocity is not None:
            nu[:3] = tick.ee_velocity
        box = tick_box(robot, tick, cfg.joint_margin_rad, self._jerk, self._accel_prev, flags)
        dampers, clearance = self._dampers(scene, segments, tick.target, dt)
        joint_rows = joint_dampers(
            q, robot.q_min, robot.q_max, cfg.joint_margin_rad, params.joint_influence_rad,
            params.joint_damper_gain,
        )  # fmt: skip
        manipulability, grad = manipulability_jacobian(jacobian)
        problem = neo_problem(jacobian[: nu.shape[0]], nu, error, grad, box, dampers,
                              joint_rows, params, cfg.slack_weight)  # fmt: skip
        t_build = time.perf_counter()
        solution, row_slack, status = solve_neo(problem)
        qdot, status = self._checked(problem, solution, row_slack, status, box,
                                     tick.qdot_prev, flags)  # fmt: skip
        t_solve = time.perf_counter()

        if clearance < cfg.link_clearance_m - BREACH_TOLERANCE_M:
            flags.add(FLAG_CLEARANCE_BREACH)
        turn = (
            None
            if tick.orientation is None
            else float(np.linalg.norm(rotation_error(tick.orientation, robot.ee_rotation())))
        )
        self._progress.update(flags, goal, x, dt, scene.obstacles, None, None, turn)
        n = robot.nv
        slack = np.zeros(nu.shape[0]) if solution is None else solution[n:].copy()
        self.last_step = NeoStep(problem, status, solution, slack, row_slack, error,
                                 manipulability)  # fmt: skip
        self._accel_prev = (qdot - tick.qdot_prev) / dt
        self._qdot_prev = qdot
        ordered = by_severity(flags)
        return Command(
            qdot=qdot,
            ee_velocity=nu[:3].copy(),
            world=None,
            obstacles=scene.sets,
            status="+".join(ordered) if ordered else STATUS_OK,
            flags=ordered,
            timings={
                "qp_build": t_build - t_start,
                "qp_solve": t_solve - t_build,
                "total": time.perf_counter() - t_start,
            },
            min_distance=float(dampers.distance.min()) if dampers.count else math.inf,
            clearance=clearance,
            slack=float(row_slack[: dampers.count].max(initial=0.0)),
            active_pairs=dampers.count,
        )

    # ---------------------------------------------------------------- stages
    def _unreachable(self, goal: np.ndarray, scene: TickScene) -> bool:
        """Beyond the arm's reach, or inside an obstacle (for the report's failure class;
        NEO does not act on it)."""
        if np.linalg.norm(goal - self._reach_center) > self._reach_m:
            return True
        rows = np.arange(len(scene.raw))
        return bool(rows.size and scene.raw.inside(rows, goal[None, :]).any())

    def _dampers(
        self,
        scene: TickScene,
        segments: tuple[np.ndarray, np.ndarray],
        target: int | None,
        dt: float,
    ) -> tuple[DistanceRows, float]:
        """(the velocity dampers of every pair within d_i at its closest points, the links'
        clearance to the real obstacles: the smallest such distance, else inf)."""
        robot, cfg = self.robot, self.config
        safety = cfg.link_clearance_m
        influence = safety + cfg.influence_distance_m
        pack = self._pack = SetPack.of(scene.sets, self._pack)
        pairs = pair_distances(
            segments, robot.capsule_radii, robot.capsule_movable, pack, influence
        )
        if not len(pairs):
            return DistanceRows.empty(robot.nv), math.inf

        def rows(chosen: Pairs, d_s: float) -> DistanceRows:
            return distance_rows(robot, segments, chosen, pack, d_s, influence - safety,
                                 self.params.damper_gain_mps, dt)  # fmt: skip

        holding = np.zeros(len(pairs), dtype=bool)
        if target is not None:
            grasp = np.asarray(robot.grasp_capsules, dtype=bool)
            holding = (pairs.obstacle == target) & grasp[pairs.capsule]
        kept = _subset(pairs, ~holding)
        clearance = float(kept.distance.min()) if len(kept) else math.inf
        if not holding.any():
            return rows(pairs, safety), clearance
        return rows(kept, safety).stacked(rows(_subset(pairs, holding), 0.0)), clearance

    def _checked(
        self,
        problem: NeoProblem,
        solution: np.ndarray | None,
        row_slack: np.ndarray,
        status: str,
        box: JointBox,
        qdot_prev: np.ndarray,
        flags: set,
    ) -> tuple[np.ndarray, str]:
        """The optimum's qdot clipped into the joint box if it then meets every row (with
        its slack), else the brake (flag ``"solver_failure"``)."""
        tolerance = self.config.constraint_tolerance
        if solution is not None:
            qdot = np.clip(solution[: problem.nv], box.lower, box.upper)
            lhs = problem.A_in[:, : problem.nv] @ qdot - row_slack
            violation = (lhs - problem.b_in).max(initial=0.0)
            if np.isfinite(qdot).all() and violation <= tolerance:
                if row_slack.max(initial=0.0) > tolerance:
                    flags.add(STATUS_SLACK)
                return qdot, status
            status = "rejected"
        flags.add(STATUS_FALLBACK)
        return brake(qdot_prev, box), status

    def _braking_command(self, tick: TickInput, t_start: float) -> Command:
        """The answer to an unexpected error: brake within the joint limits."""
        cmd = braking_command(self.robot, tick, self.config.joint_margin_rad, t_start)
        self._accel_prev = (cmd.qdot - tick.qdot_prev) / tick.dt
        self._qdot_prev = cmd.qdot
        return cmd
