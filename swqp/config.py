"""All tunables of the controller in one documented value.

Defaults work for every scenario shipped with swqp; nothing is tuned per scenario.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from swqp._validation import as_real, as_vector
from swqp.errors import InvalidInputError

#: Franka Panda joint acceleration limits used by default, rad/s^2 (docs/design.md §7.1)
PANDA_A_MAX = np.array([15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0])
#: Franka Panda joint jerk limits, rad/s^3 (libfranka's; pass as ``jerk_max`` for a
#: real arm, docs/reliability.md)
PANDA_JERK_MAX = np.array([7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0])
#: default distance kept between the capsules of two links of the arm, m
#: (``ControllerConfig.self_clearance_m``; robot models leave out the pairs of
#: capsules closer than this at their nominal posture)
SELF_CLEARANCE_M = 0.01


@dataclass(frozen=True)
class ControllerConfig:
    """Parameters of :class:`swqp.Controller`.

    Attributes:
        margin_m: safety inflation of every obstacle before reshaping and
            modulation, m (paper: 0.10).
        control_rate_hz: rate at which :meth:`Controller.step` is called in
            simulation, Hz.
        reshape_rate_hz: rate of star-world rebuilds, Hz; ``None`` = every step.
            Between rebuilds the modulation uses the last build's proxies; on a
            tick whose obstacles are not the objects of that build (they moved, or
            a perception stack handed new ones), the link rows are on the current
            inflated obstacles, as with ``link_constraints="obstacles"``: the old
            proxies need not contain where the obstacles are now.
        tool_length_m: how far the tool (hand and wrist) reaches back from the
            end effector against its approach axis (the z axis of the end-effector
            frame, as in the URDF's ``panda_hand_tcp``), m; about 0.2 m for the
            Panda hand. In ``"starworld"`` mode it biases the circumvention side
            of a cluster so that the end effector passes on the side the tool
            points to (:meth:`swqp.StarWorld.build`, argument ``tool``); 0 disables it.
        max_ee_speed_mps: cap on the modulated end-effector speed, m/s.
        attractor_gain: gain k of the nominal DS v = k (x_g - x), 1/s, before
            the speed cap.
        workspace_radius_m: radius of the reachable-workspace ball about the
            robot's shoulder (``robot.workspace_center``) that enters the DS as an
            enclosing boundary in ``"starworld"`` mode, m; ``None`` (default): the
            arm's reach from its kinematics (:attr:`swqp.Controller.reach_m`, the
            largest distance of the tool point from the shoulder over the joint
            ranges, plus 2 cm), so that every goal the arm reaches is inside it.
        workspace_boundary: whether that boundary enters the DS at all (``False``:
            the field has no enclosing boundary).
        goal_tolerance_m: the controller's goal tolerance, m: within this distance
            of the goal a tick reports ``"goal_reached"`` and stagnation is not
            watched for, and the goal must move by more than this to start a new
            motion. It does not stop the arm: the attractor keeps closing the
            distance inside it. (A trial's success is the scenario's,
            :attr:`swqp.Scenario.success_tol_m`.)
        goal_tolerance_rad: for a pose goal, ``"goal_reached"`` also needs the tool's
            rotation within this angle of the goal's, rad (inside ``goal_tolerance_m``
            with the rotation still off a tick reports neither that nor stagnation).
        goal_room_m: goal-aware inflation, m: an obstacle whose inflation would come
            closer than this to the goal (a pre-grasp above an object, a goal between
            two shelf boards) is grown less, so that the goal lies this far outside
            it, for the end effector's field and the star world
            (:attr:`swqp.StarWorld.goal_reduced`); the link rows keep
            ``link_clearance_m`` from the real shape. ``None``: every obstacle grows
            by the margin, and a goal inside an inflation cannot be reached.
        goal_clear_m: the largest clear goal ball, m (docs/design.md §4.5): with the QP,
            the end effector's field becomes the plain attractor inside the ball about
            the goal that holds no real obstacle (its radius the distance from the goal
            to the nearest obstacle less ``link_clearance_m``, a moving one counted
            closer by the way it travels in 1 s; at most this, and inside the workspace
            boundary), so that a goal next to an obstacle is reached at the attractor's
            rate, not at the crawl the modulation keeps there; 0 disables it.
        link_clearance_m: hard minimum distance between any link capsule and
            any *uninflated* obstacle, m. Enforced as
            ``dist(capsule, inflated obstacle or proxy) >= link_clearance_m - margin_m``,
            where the distance to an inflated box, cylinder or ellipsoid is
            ``dist(capsule, obstacle) - margin_m``: the exact distance to the obstacle
            grown by the margin's ball (their ``inflated`` shapes are larger
            supersets, with corners and rims).
        link_constraints: what the link capsules are constrained against in
            ``"starworld"`` mode: ``"proxies"`` (default: the star-world proxies,
            which contain their inflated members, so the links also keep out of
            the gaps the reshaping filled, like the end effector's field; each
            row moves with the velocity of the member nearest to its witness
            point) or ``"obstacles"`` (every inflated obstacle with its own
            velocity: exact, less conservative). Raw mode always uses the
            inflated obstacles.
        influence_distance_m: a (capsule, obstacle) pair enters the QP once it
            is closer than this beyond the safety distance, m.
        self_clearance_m: hard minimum distance between the capsules of two links
            of the arm, d_s of the self-collision rows, m (the pairs are the
            robot's ``self_collision_pairs``, :mod:`swqp.robots.collision_pairs`).
        self_influence_distance_m: a pair of link capsules enters the QP once it is
            closer than this beyond ``self_clearance_m``, m. Its rows have the
            obstacle rows' damper rate ``damper_gain / influence_distance_m`` (1/s),
            over this shorter reach: on the paper's six scenarios the Panda then has
            no self row in any tick (at 0.15 m it had some in a quarter to a half of
            the ticks, up to 0.5 ms longer), while a pair entering at up to
            0.33 m/s is braked without slack (at 0.05 m, a UR5 wrist folding into
            its upper arm needed slack).
        damper_gain: velocity damper gain xi, m/s (docs/design.md §5.3): a link
            within ``influence_distance_m`` d_i of a set keeps
            ddot >= -xi (d - d_s) / d_i, d_s its safety distance.
        body_repulsion_weight: weight of the soft term rewarding links for
            moving away from obstacles they approach (secondary to tracking;
            0 disables it), per m/s of distance rate.
        sidestep_gain: sidestep around an approaching moving obstacle, as a fraction
            of its approach speed (docs/design.md §5.3): the end effector's field
            (``ModulationParams.sidestep``) and every link within the influence
            distance of it are asked to move across its line of travel, away from
            it, at this times the speed it comes closer; 0 disables both.
        sidestep_weight: weight of the links' sidestep in the objective, (s/m)^2,
            reached at the safety distance (from 0 at the influence distance).
        joint_margin_rad: joint limits are kept this far inside, rad: a joint
            brakes (at ``robot.a_max``) so as to stop this far from its limit, and a
            joint that starts inside this band may not move deeper.
        joint_recovery_weight: weight of the soft pull of a joint inside its
            margin band back to the band's edge (:class:`swqp.qp.tasks.JointRecovery`).
        joint_recovery_gain: fraction of that depth closed per second, 1/s.
        jerk_max: optional jerk limit per joint, rad/s^3 (a number for every joint,
            or one per joint); ``None``: none. With it, the acceleration from one
            tick to the next changes by at most ``jerk_max * dt``, and the braking
            distance of the joint limits allows for turning the acceleration around.
        tracking_weight: weight of the EE linear velocity tracking, (s/m)^2.
        orientation_weight: weight of holding the EE orientation at the start's when
            ``step`` is given no orientation (0 = free).
        goal_orientation_weight: weight of the orientation goal of a pose goal
            (``step(..., orientation=...)`` or a 4x4 ``goal``), secondary to the
            position (``tracking_weight``), in full within ``goal_orientation_near_m``
            of the goal position (tool centre point to goal).
        goal_orientation_near_m: within this distance of the goal position, m, a pose
            goal's rotation is tracked in full; farther, its weight fades (a smoothstep)
            and the posture task takes its share of the null space
            (:meth:`goal_rotation_share`).
        goal_orientation_far_m: beyond this distance, m, the rotation is free and the
            arm keeps near its nominal posture, as for a position goal (a wrist turned to
            the goal's rotation from the start runs into its joint limits on long
            approaches); ``None``: the rotation in full everywhere.
        orientation_gain: gain of the orientation hold, 1/s.
        posture_weight: weight of the posture task toward ``q_nominal``.
        posture_gain: gain of the posture task, 1/s.
        damping_weight: Tikhonov damping of qdot.
        slack_weight: penalty on the slack of distance constraints that cannot
            be met (only used when qdot = 0 is itself infeasible).
        solver: ``"daqp"`` (default: DAQP's dual active-set method, exact),
            ``"osqp"`` (a persistent OSQP workspace) or any other qpsolvers back-end
            name (``"proxqp"``, ``"clarabel"``, ...): :mod:`swqp.qp.solvers`.
        constraint_tolerance: tolerance of the post-solve check of every
            constraint, rad/s and m/s; a solution violating more is rejected.
        stagnation_time_s: the status reports stagnation when the distance to
            the goal has not dropped by ``stagnation_progress_m`` in this time, s.
        stagnation_progress_m: see ``stagnation_time_s``, m.
        stagnation_recovery: in ``"starworld"`` mode, when stagnation is detected,
            turn the circumvention side of every cluster (reverse it, then quarter
            turns about the robot-goal axis if stagnation persists, at most once per
            two ``stagnation_time_s``); the status still reports ``"stagnation"`` and
            the command's flags hold ``"sides_turned"`` on the tick of a turn. The
            first stagnation also moves the link rows from the proxies to the
            inflated obstacles until :meth:`Controller.reset` (a link resting on a
            proxy may then use the gap the reshaping filled), and raises the body
            repulsion to ``stagnation_body_repulsion_weight``.
        stagnation_body_repulsion_weight: the body repulsion's weight after the
            first stagnation of a motion with ``stagnation_recovery`` (star-world
            mode), until :meth:`Controller.reset`: links pinned at their rows
            while the end effector still asks for speed are pushed off them in
            the end effector's null space (at 0.2 instead of 0.05, ``cluttered``
            seeds 27, 28 and 54 of the campaign leave their stagnation).
        settle_after_s: once stagnation has been reported without a break for
            this long, s, the arm settles: the status says ``"stagnation"`` and
            the command comes to rest (below). It moves again when the goal moves
            by more than ``goal_tolerance_m`` or an obstacle moves by more than
            1 cm (or one is added or removed). ``None``: never.
        settle_time_s: how long the arm takes to settle, s: the end-effector
            target and every task's target fade to zero over this time (the joint
            speeds then decay within the acceleration limits), when the goal is
            unreachable (status ``"unreachable"``: beyond the arm's reach, or
            inside an obstacle) or after ``settle_after_s`` of stagnation.
        guide: ``"ompl"``: a global guide (:mod:`swqp.guide`, the extra
            ``swqp[guide]``) plans a joint path through the static obstacles in a
            worker process on a new goal, a changed static scene and stagnation, and
            the tick follows it while avoiding every obstacle; ``None``: reactive only.
        guide_clearance_m: the guide's paths keep every link this far from the
            static obstacles, m (nearer only close to a start or goal that is nearer).
        guide_time_s: the planner's time budget per plan, s.
        guide_lookahead_rad: the attractor and the posture target are the path's
            waypoint this far (joint-space arc length) ahead of the arm, rad.
        guide_posture_weight: weight of the posture task and of the tool rotation
            while a path is followed (instead of ``posture_weight`` and the
            orientation weights).
    """

    margin_m: float = 0.10
    control_rate_hz: float = 100.0
    reshape_rate_hz: float | None = None
    tool_length_m: float = 0.2
    max_ee_speed_mps: float = 0.25
    attractor_gain: float = 2.0
    workspace_radius_m: float | None = None
    workspace_boundary: bool = True
    goal_tolerance_m: float = 0.02
    goal_tolerance_rad: float = 0.1
    goal_room_m: float | None = 0.02
    goal_clear_m: float = 0.05
    link_clearance_m: float = 0.02
    link_constraints: str = "proxies"
    influence_distance_m: float = 0.15
    self_clearance_m: float = SELF_CLEARANCE_M
    self_influence_distance_m: float = 0.10
    damper_gain: float = 0.5
    body_repulsion_weight: float = 0.05
    sidestep_gain: float = 1.0
    sidestep_weight: float = 5.0
    joint_margin_rad: float = 0.05
    joint_recovery_weight: float = 1.0
    joint_recovery_gain: float = 2.0
    jerk_max: float | tuple[float, ...] | None = None
    tracking_weight: float = 1.0
    orientation_weight: float = 0.0
    goal_orientation_weight: float = 1.0
    goal_orientation_near_m: float = 0.1
    goal_orientation_far_m: float | None = 0.3
    orientation_gain: float = 2.0
    posture_weight: float = 0.1
    posture_gain: float = 1.0
    damping_weight: float = 1e-3
    slack_weight: float = 1e2
    solver: str = "daqp"
    constraint_tolerance: float = 2e-4
    stagnation_time_s: float = 3.0
    stagnation_progress_m: float = 0.01
    stagnation_recovery: bool = True
    stagnation_body_repulsion_weight: float = 0.2
    settle_after_s: float | None = 10.0
    settle_time_s: float = 1.0
    guide: str | None = None
    guide_clearance_m: float = 0.03
    guide_time_s: float = 1.0
    guide_lookahead_rad: float = 0.3
    guide_posture_weight: float = 1.0

    def __post_init__(self) -> None:
        positive = {
            "control_rate_hz": self.control_rate_hz,
            "max_ee_speed_mps": self.max_ee_speed_mps,
            "attractor_gain": self.attractor_gain,
            "goal_tolerance_m": self.goal_tolerance_m,
            "goal_tolerance_rad": self.goal_tolerance_rad,
            "influence_distance_m": self.influence_distance_m,
            "self_influence_distance_m": self.self_influence_distance_m,
            "damper_gain": self.damper_gain,
            "tracking_weight": self.tracking_weight,
            "stagnation_time_s": self.stagnation_time_s,
            "settle_time_s": self.settle_time_s,
            "constraint_tolerance": self.constraint_tolerance,
            "slack_weight": self.slack_weight,
            "guide_time_s": self.guide_time_s,
            "guide_lookahead_rad": self.guide_lookahead_rad,
        }
        for name, value in positive.items():
            if as_real(value, f"ControllerConfig.{name}") <= 0:
                raise InvalidInputError(f"ControllerConfig.{name} must be > 0, got {value!r}")
        non_negative = {
            "margin_m": self.margin_m,
            "goal_clear_m": self.goal_clear_m,
            "tool_length_m": self.tool_length_m,
            "joint_margin_rad": self.joint_margin_rad,
            "orientation_weight": self.orientation_weight,
            "goal_orientation_weight": self.goal_orientation_weight,
            "goal_orientation_near_m": self.goal_orientation_near_m,
            "posture_weight": self.posture_weight,
            "damping_weight": self.damping_weight,
            "body_repulsion_weight": self.body_repulsion_weight,
            "sidestep_gain": self.sidestep_gain,
            "sidestep_weight": self.sidestep_weight,
            "stagnation_body_repulsion_weight": self.stagnation_body_repulsion_weight,
            "joint_recovery_weight": self.joint_recovery_weight,
            "joint_recovery_gain": self.joint_recovery_gain,
            "link_clearance_m": self.link_clearance_m,
            "self_clearance_m": self.self_clearance_m,
            "stagnation_progress_m": self.stagnation_progress_m,
            "guide_clearance_m": self.guide_clearance_m,
            "guide_posture_weight": self.guide_posture_weight,
        }
        for name, value in non_negative.items():
            if as_real(value, f"ControllerConfig.{name}") < 0:
                raise InvalidInputError(f"ControllerConfig.{name} must be >= 0, got {value!r}")
        if self.jerk_max is not None:
            jerk = np.atleast_1d(as_vector(np.ravel(self.jerk_max), "ControllerConfig.jerk_max"))
            if not (jerk > 0).all():
                raise InvalidInputError(
                    f"ControllerConfig.jerk_max must be None or > 0, got {self.jerk_max!r}"
                )
        optional = {"settle_after_s": self.settle_after_s, "reshape_rate_hz": self.reshape_rate_hz,
                    "workspace_radius_m": self.workspace_radius_m}  # fmt: skip
        far, near = self.goal_orientation_far_m, self.goal_orientation_near_m
        if far is not None and not as_real(far, "goal_orientation_far_m") > near:
            raise InvalidInputError(
                "ControllerConfig.goal_orientation_far_m must be None or > goal_orientation_near_m"
            )
        if self.goal_room_m is not None and as_real(self.goal_room_m, "goal_room_m") < 0:
            raise InvalidInputError("ControllerConfig.goal_room_m must be >= 0 or None")
        for name, value in optional.items():
            if value is not None and as_real(value, f"ControllerConfig.{name}") <= 0:
                raise InvalidInputError(f"ControllerConfig.{name} must be > 0 or None")
        if not isinstance(self.solver, str):
            raise InvalidInputError(f"ControllerConfig.solver must be a name, got {self.solver!r}")
        for name in ("stagnation_recovery", "workspace_boundary"):
            if not isinstance(getattr(self, name), bool):
                raise InvalidInputError(f"ControllerConfig.{name} must be True or False")
        if self.guide is not None and self.guide != "ompl":
            raise InvalidInputError(
                f"ControllerConfig.guide must be 'ompl' or None, got {self.guide!r}"
            )
        if self.link_constraints not in ("obstacles", "proxies"):
            raise InvalidInputError(
                "ControllerConfig.link_constraints must be 'obstacles' or 'proxies', "
                f"got {self.link_constraints!r}"
            )

    def goal_rotation_share(self, distance: float) -> float:
        """The share in [0, 1] of a pose goal's rotation weight with the tool centre point
        ``distance`` (m) from the goal position: 1 within ``goal_orientation_near_m``, a
        smoothstep down to 0 at ``goal_orientation_far_m``."""
        far, near = self.goal_orientation_far_m, self.goal_orientation_near_m
        if far is None or distance <= near:
            return 1.0
        s = min((far - distance) / (far - near), 1.0) if distance < far else 0.0
        return s * s * (3.0 - 2.0 * s)

    def jerk_per_joint(self, nv: int) -> np.ndarray | None:
        """(nv,) ``jerk_max`` for each joint, rad/s^3, or ``None`` without a jerk limit."""
        if self.jerk_max is None:
            return None
        return np.broadcast_to(np.asarray(self.jerk_max, dtype=float), (nv,)).copy()

    def with_(self, **changes: object) -> ControllerConfig:
        """A copy with some fields changed."""
        return replace(self, **changes)  # type: ignore[arg-type]
