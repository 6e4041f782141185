r"""NEO, a peer of swqp: a reactive QP with velocity dampers, manipulability and slack.

J. Haviland and P. Corke, "NEO: A Novel Expeditious Optimisation Algorithm for Reactive
Motion Control of Manipulators", IEEE Robotics and Automation Letters 6(2), 2021
(arXiv:2010.08686). Written from the paper on swqp's robot model; it has no star world and
no modulation: obstacles enter only as velocity dampers on their real shapes.

Per control tick, with the joints :math:`q`, the tool position :math:`x`, rotation
:math:`R` and its world-frame Jacobian :math:`J` (6 x n), and the goal :math:`x_g` (with a
rotation :math:`R_g` for a pose goal):

1. **P-servo** (the paper's resolved-rate motion control): the spatial velocity toward the
   goal, :math:`\nu = k\,[x_g - x;\ \log(R_g R^T)]`, each part scaled down (not turned) to
   its speed cap. A position goal has the linear rows only (m = 3), a pose goal all six
   (m = 6); :math:`J_t` is the matching rows of J.
2. **QP** (the paper's Eq. of NEO) in :math:`x = [\dot q;\ \delta] \in \mathbb{R}^{n+m}`,
   :math:`\delta` the slack of the end-effector velocity:

   .. math::

       \min_x\ \tfrac12 x^T Q x + c^T x \quad\text{s.t.}\quad
       [J_t\ \ I_m]\, x = \nu,\qquad A x \le b,\qquad x^- \le x \le x^+

   * :math:`Q = \mathrm{diag}(\lambda_q I_n, \lambda_\delta I_m)` with
     :math:`\lambda_\delta = 1/e`, e the pose error :math:`\|x_g - x\| + \|\log(R_g R^T)\|`
     (m + rad), so that slack costs more the nearer the goal; :math:`\lambda_q` grows from
     ``joint_velocity_weight`` to ``goal_joint_velocity_weight`` over the last
     ``weight_ramp_m`` of error, so that the arm comes to rest at the goal.
   * :math:`c = [-k_m J_m;\ 0]`, :math:`J_m` the manipulability Jacobian,
     :math:`\partial m/\partial q_i = m\,\mathrm{tr}((J J^T)^{-1} J H_i^T)` of Yoshikawa's
     :math:`m = \sqrt{\det J J^T}`, with :math:`H_i = \partial J/\partial q_i` the kinematic
     Hessian (:mod:`swqp.peers.manipulability`): the QP maximises manipulability.
   * **Velocity dampers** (Faverjon & Tournassoud, as in the paper), one per (link
     capsule, obstacle) pair at its closest points with distance :math:`d < d_i`:
     :math:`-n^T (J_p(w)\,\dot q - v_o) \le \xi\,(d - d_s)/(d_i - d_s)`, with n the unit
     normal from the obstacle toward the witness w, :math:`v_o` the obstacle's velocity,
     :math:`d_s` = ``link_clearance_m`` and :math:`d_i = d_s +` ``influence_distance_m``
     (:func:`swqp.qp.distance.pair_distances` and :func:`~swqp.qp.distance.distance_rows`
     on the uninflated obstacles).
   * **Joint dampers**: a joint with room :math:`\rho < \rho_i` to a limit gets
     :math:`\pm\dot q_j \le \eta\,(\rho - \rho_s)/(\rho_i - \rho_s)`, :math:`\rho_s` =
     ``joint_margin_rad``.
   * **Bounds**: :math:`\dot q` in swqp's rate-limited joint box (:func:`swqp.qp.joint_box`:
     the velocity limits of the paper, intersected with the rate limit and the braking
     distance that every swqp method obeys), :math:`|\delta| \le \delta_{max}`.

3. **Safety**: the answer's :math:`\dot q` is clipped into the same joint box and checked
   against every damper; an infeasible QP or a violated damper gives the braking command
   of :func:`swqp.safety_filter.brake`, flag ``"solver_failure"``. So a campaign compares
   control laws, not safety layers.

What swqp adds for the campaign's report, and nothing else: the speed caps of the
P-servo (the same linear cap as swqp's field), and the flags ``"stagnation"``,
``"unreachable"`` and ``"goal_reached"`` (:class:`swqp.stagnation.GoalProgress`; NEO
neither recovers nor settles). The paper has no self-collision rows, and neither has this.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, fields

import numpy as np

from swqp._validation import plain
from swqp.command import (
    FLAG_CLEARANCE_BREACH,
    FLAG_INTERNAL_ERROR,
    STATUS_FALLBACK,
    STATUS_JOINT_RECOVERY,
    STATUS_OK,
    STATUS_UNREACHABLE,
    Command,
    by_severity,
)
from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError
from swqp.geometry.base import Obstacle
from swqp.link_sets import TickScene, scene_of
from swqp.peers.manipulability import manipulability_jacobian
from swqp.qp import DistanceRows, JointBox, Pairs, distance_rows, joint_box, pair_distances
from swqp.qp.tasks import rotation_error
from swqp.robots.base import RobotModel, reach_radius
from swqp.safety_filter import brake, emergency_brake
from swqp.sets import SetPack
from swqp.stagnation import GoalProgress
from swqp.tick_input import TickInput, validate_tick

#: an infinite bound as DAQP takes it
_INF = 1e30
#: DAQP's constraint sense of an equality row (ACTIVE + IMMUTABLE)
_DAQP_EQUALITY = 5
#: a goal farther than the arm's reach by more than this is unreachable, m (as swqp's)
_REACH_ALLOWANCE_M = 0.02
#: a link is reported in breach when it is this much inside the link clearance, m
_BREACH_TOLERANCE_M = 1e-4


@dataclass(frozen=True)
class NeoParams:
    r"""The gains of NEO (module docstring). The distances come from the
    :class:`~swqp.ControllerConfig` the controller is given: :math:`d_s` =
    ``link_clearance_m``, :math:`d_i - d_s` = ``influence_distance_m``, :math:`\rho_s` =
    ``joint_margin_rad``, as for swqp's own rows.

    Attributes:
        servo_gain: k of the P-servo, 1/s (the paper leaves it to the user; swqp's
            ``attractor_gain``, so both methods ask for the same speed in free space).
        max_linear_speed_mps: cap on the servo's linear velocity, m/s (swqp's
            ``max_ee_speed_mps``).
        max_angular_speed_rps: cap on the servo's angular velocity, rad/s.
        joint_velocity_weight: :math:`\lambda_q` far from the goal (paper: 0.01).
        goal_joint_velocity_weight: :math:`\lambda_q` at the goal, reached linearly over
            the last ``weight_ramp_m`` of pose error; it damps the manipulability's
            null-space motion once the arm arrives.
        weight_ramp_m: pose error below which :math:`\lambda_q` grows, m (+ rad).
        min_error: floor of e in :math:`\lambda_\delta = 1/e`, m (+ rad): keeps Q finite.
        manipulability_gain: :math:`k_m`, weight of :math:`-J_m` in c (paper: 1).
        damper_gain_mps: :math:`\xi` of the velocity dampers, m/s (paper: 1).
        joint_damper_gain: :math:`\eta` of the joint dampers, rad/s (paper: 1).
        joint_influence_rad: :math:`\rho_i`, room to a limit below which its joint damper
            acts, rad (paper: 0.9).
        max_slack: :math:`\delta_{max}`, bound of each slack, m/s or rad/s (paper: 10).
    """

    servo_gain: float = 2.0
    max_linear_speed_mps: float = 0.25
    max_angular_speed_rps: float = 1.0
    joint_velocity_weight: float = 0.01
    goal_joint_velocity_weight: float = 1.0
    weight_ramp_m: float = 0.1
    min_error: float = 1e-3
    manipulability_gain: float = 1.0
    damper_gain_mps: float = 1.0
    joint_damper_gain: float = 1.0
    joint_influence_rad: float = 0.9
    max_slack: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInputError(f"NeoParams.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise InvalidInputError(f"NeoParams.{f.name} must be finite and >= 0, got {value}")
            if value == 0.0 and f.name != "manipulability_gain":
                raise InvalidInputError(f"NeoParams.{f.name} must be > 0, got {value}")

    def joint_weight(self, error: float) -> float:
        r""":math:`\lambda_q` at pose error ``error``: ``joint_velocity_weight`` beyond
        ``weight_ramp_m``, growing linearly to ``goal_joint_velocity_weight`` at 0."""
        near = max(0.0, 1.0 - error / self.weight_ramp_m)
        far, goal = self.joint_velocity_weight, self.goal_joint_velocity_weight
        return far + (goal - far) * near


@dataclass(frozen=True)
class NeoProblem:
    r"""One tick's QP in the paper's form, inspectable before it is solved.

    ``min 1/2 x^T Q x + c^T x  s.t.  A_eq x = b_eq,  A_in x <= b_in,  lower <= x <= upper``
    with :math:`x = [\dot q;\ \delta]`, N = nv + m.

    Attributes:
        Q: (N, N) diagonal, positive. c: (N,).
        A_eq: (m, N) :math:`[J_t\ I]`; b_eq: (m,) the servo velocity :math:`\nu`.
        A_in: (k, N) the velocity dampers, then the joint dampers; b_in: (k,).
        lower, upper: (N,) the joint box, then :math:`\mp\delta_{max}`.
        nv: number of joint velocities n.
        distance: (k_o,) distance of each velocity damper's pair, m (its first k_o rows).
    """

    Q: np.ndarray
    c: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    A_in: np.ndarray
    b_in: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    nv: int
    distance: np.ndarray

    def residuals(self, x: np.ndarray) -> tuple[float, float, float]:
        """Worst violation by ``x`` (N,) of the equality, the rows and the bounds (>= 0)."""
        eq = float(np.abs(self.A_eq @ x - self.b_eq).max(initial=0.0))
        rows = float((self.A_in @ x - self.b_in).max(initial=0.0))
        bounds = float(max((self.lower - x).max(), (x - self.upper).max(), 0.0))
        return eq, max(rows, 0.0), bounds


@dataclass(frozen=True)
class NeoStep:
    r"""What one tick of :class:`NeoController` computed, for inspection and tests.

    Attributes:
        problem: the tick's :class:`NeoProblem`.
        status: ``"optimal"``, ``"infeasible"`` or ``"failed: ..."`` (from DAQP), or
            ``"rejected"`` (optimal, but a damper was violated after the clip).
        solution: (N,) the QP's optimum, or ``None``.
        slack: (m,) :math:`\delta` of the optimum (zeros without one).
        error: pose error e, m (+ rad).
        manipulability: Yoshikawa's m at q.
    """

    problem: NeoProblem
    status: str
    solution: np.ndarray | None
    slack: np.ndarray
    error: float
    manipulability: float


# ------------------------------------------------------------------ pieces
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


def joint_dampers(
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    stop_rad: float,
    influence_rad: float,
    gain: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Joint-position dampers ``A qdot <= b``: for room :math:`\rho < \rho_i` to a limit,
    :math:`\pm\dot q_j \le \eta (\rho - \rho_s)/(\rho_i - \rho_s)` (+ toward the upper
    limit, - toward the lower).

    Returns:
        (A (k, n), b (k,)), one row per joint and limit within ``influence_rad``.
    """
    n = q.shape[0]
    rows, rhs = [], []
    for sign, room in ((1.0, q_max - q), (-1.0, q - q_min)):
        for j in np.flatnonzero(room < influence_rad):
            row = np.zeros(n)
            row[j] = sign
            rows.append(row)
            rhs.append(gain * (room[j] - stop_rad) / (influence_rad - stop_rad))
    if not rows:
        return np.zeros((0, n)), np.zeros(0)
    return np.array(rows), np.array(rhs)


def neo_problem(
    task_jacobian: np.ndarray,
    nu: np.ndarray,
    error: float,
    manipulability_grad: np.ndarray,
    box: JointBox,
    dampers: DistanceRows,
    joint_rows: tuple[np.ndarray, np.ndarray],
    params: NeoParams,
) -> NeoProblem:
    r"""The tick's QP (module docstring, step 2).

    Args:
        task_jacobian: (m, n) :math:`J_t`, the rows of J that ν commands.
        nu: (m,) the servo velocity.
        error: pose error e, m (+ rad).
        manipulability_grad: (n,) :math:`J_m`.
        box: the joint box, bounds of :math:`\dot q`.
        dampers: the velocity dampers as swqp rows ``D qdot >= r``.
        joint_rows: the joint dampers ``(A, b)``, ``A qdot <= b``.
        params: the gains.
    """
    m, n = task_jacobian.shape
    size = n + m
    weights = np.concatenate(
        [
            np.full(n, params.joint_weight(error)),
            np.full(m, 1.0 / max(error, params.min_error)),
        ]
    )
    c = np.zeros(size)
    c[:n] = -params.manipulability_gain * manipulability_grad
    a_eq = np.hstack([task_jacobian, np.eye(m)])
    joint_a, joint_b = joint_rows
    # swqp's rows D qdot >= r are the paper's -D qdot <= -r
    a_in = np.zeros((dampers.count + joint_b.shape[0], size))
    a_in[: dampers.count, :n] = -dampers.matrix
    a_in[dampers.count :, :n] = joint_a
    b_in = np.concatenate([-dampers.rhs, joint_b])
    slack = np.full(m, params.max_slack)
    lower = np.concatenate([box.lower, -slack])
    upper = np.concatenate([box.upper, slack])
    return NeoProblem(np.diag(weights), c, a_eq, nu.copy(), a_in, b_in, lower, upper, n,
                      dampers.distance)  # fmt: skip


def solve_neo(problem: NeoProblem) -> tuple[np.ndarray | None, str]:
    """Solve a :class:`NeoProblem` with DAQP (exact dual active set, equality rows as
    such): ``(x, "optimal")``, ``(None, "infeasible")`` or ``(None, "failed: ...")``."""
    import daqp  # noqa: PLC0415 - a dependency; imported where it is used

    size = problem.c.shape[0]
    m = problem.b_eq.shape[0]
    k = problem.b_in.shape[0]
    matrix = np.vstack([problem.A_eq, problem.A_in])
    upper = np.concatenate([problem.upper, problem.b_eq, problem.b_in])
    lower = np.concatenate([problem.lower, problem.b_eq, np.full(k, -_INF)])
    sense = np.zeros(size + m + k, dtype=np.int32)
    sense[size : size + m] = _DAQP_EQUALITY
    x, _, exitflag, _ = daqp.solve(problem.Q, problem.c, matrix, upper, lower, sense)
    if exitflag > 0:  # 1 optimal, 2 optimal with soft constraints
        return np.asarray(x, dtype=float), "optimal"
    if exitflag == -1:
        return None, "infeasible"
    return None, f"failed: DAQP exit flag {exitflag}"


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
        self._jerk = (
            None
            if self.config.jerk_max is None
            else np.broadcast_to(np.asarray(self.config.jerk_max, float), (robot.nv,)).copy()
        )
        center = getattr(robot, "workspace_center", None)
        self._reach_center = (
            np.asarray(center, dtype=float)
            if center is not None
            else np.asarray(robot.capsule_segments()[0][0], dtype=float)
        )
        self._reach_m = reach_radius(robot, self._reach_center) + _REACH_ALLOWANCE_M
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
        """Servo, box, dampers, QP, check: the module docstring's steps in order."""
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
        box = self._joint_box(tick, flags)
        dampers, clearance = self._dampers(scene, segments, tick.target, dt)
        joint_rows = joint_dampers(
            q, robot.q_min, robot.q_max, cfg.joint_margin_rad, params.joint_influence_rad,
            params.joint_damper_gain,
        )  # fmt: skip
        manipulability, grad = manipulability_jacobian(jacobian)
        problem = neo_problem(jacobian[: nu.shape[0]], nu, error, grad, box, dampers,
                              joint_rows, params)  # fmt: skip
        t_build = time.perf_counter()
        solution, status = solve_neo(problem)
        qdot, status = self._checked(problem, solution, status, box, tick.qdot_prev, flags)
        t_solve = time.perf_counter()

        if clearance < cfg.link_clearance_m - _BREACH_TOLERANCE_M:
            flags.add(FLAG_CLEARANCE_BREACH)
        self._progress.update(flags, goal, x, dt, scene.obstacles, None)
        n = robot.nv
        slack = np.zeros(nu.shape[0]) if solution is None else solution[n:].copy()
        self.last_step = NeoStep(problem, status, solution, slack, error, manipulability)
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
            slack=0.0,  # the dampers are hard: no distance row takes slack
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

    def _joint_box(self, tick: TickInput, flags: set) -> JointBox:
        robot, cfg = self.robot, self.config
        box = joint_box(
            tick.q, tick.qdot_prev, tick.dt, robot.q_min, robot.q_max, robot.v_max,
            robot.a_max, cfg.joint_margin_rad, self._jerk, self._accel_prev,
        )  # fmt: skip
        if box.pinned.any() or box.recovering.any():
            flags.add(STATUS_JOINT_RECOVERY)
        return box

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
        status: str,
        box: JointBox,
        qdot_prev: np.ndarray,
        flags: set,
    ) -> tuple[np.ndarray, str]:
        """The optimum's qdot clipped into the joint box if it then meets every damper,
        else the brake (flag ``"solver_failure"``)."""
        if solution is not None:
            qdot = np.clip(solution[: problem.nv], box.lower, box.upper)
            violation = (problem.A_in[:, : problem.nv] @ qdot - problem.b_in).max(initial=0.0)
            if np.isfinite(qdot).all() and violation <= self.config.constraint_tolerance:
                return qdot, status
            status = "rejected"
        flags.add(STATUS_FALLBACK)
        return brake(qdot_prev, box), status

    def _braking_command(self, tick: TickInput, t_start: float) -> Command:
        """The answer to an unexpected error: brake within the joint limits."""
        qdot = emergency_brake(
            self.robot, tick.q, tick.qdot_prev, tick.dt, self.config.joint_margin_rad
        )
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
