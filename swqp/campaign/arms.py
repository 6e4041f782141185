"""Closed-loop trials of any arm among random spheres and boxes, checked on its meshes.

:func:`arm_scenario` draws a seeded reaching task for a
:class:`~swqp.robots.urdf.UrdfRobot` (:class:`ArmTaskRanges`, every draw independent
and uniform):

* start: ``q_nominal`` ± ``start_q_rad`` per joint, clipped 0.05 rad inside the limits;
* goal: the end effector at ``q_nominal`` ± ``goal_q_rad`` per joint (so an arm
  configuration reaches it), at least ``min_goal_height_m`` above the floor,
  ``min_goal_radius_m`` from the base's vertical axis and ``min_goal_distance_m`` from
  the start's end effector; that configuration's capsules must be apart from each
  other (self clearance);
* obstacles: ``num_obstacles`` spheres (radius ``sphere_radius_m``) or boxes
  (half-extents ``box_half_extent_m``, random orientation), equally likely, each
  centred at a fraction ``path_fraction`` of the straight path from the start's end
  effector to the goal, offset uniformly in a ball of ``path_offset_m``; static. An
  obstacle whose inflated shape holds the goal or touches a start capsule (the rules
  of :mod:`swqp.campaign.validity`) is drawn again, up to :data:`OBSTACLE_ATTEMPTS`
  times, then left out; a task that keeps fewer than :data:`MIN_OBSTACLES` is drawn
  again from the start.

:func:`run_arm_trial` simulates a task (:func:`swqp.simulate`) and measures every
recorded tick on the URDF's real collision meshes with coal
(:class:`swqp.mesh_clearance.MeshClearance`): the smallest mesh-to-obstacle and
link-to-link distances, a collision being a distance <= 0. :func:`run_arm_campaign`
runs seeds x modes on a process pool and :func:`format_arm_table` prints the table.
"""

from __future__ import annotations

import concurrent.futures as cf
import math
import zlib
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.transform import Rotation

from swqp.campaign.generators import GenerationError
from swqp.campaign.stats import JOINT_LIMIT_TOL_RAD, wilson_interval
from swqp.config import SELF_CLEARANCE_M
from swqp.geometry import Box, Sphere
from swqp.metrics import capsule_clearance
from swqp.robots.collision_pairs import capsule_pair_distances
from swqp.scenario import Scenario

if TYPE_CHECKING:
    from swqp.geometry.base import Obstacle
    from swqp.robots.urdf import UrdfRobot

#: draws tried before :func:`arm_scenario` gives up on a seed
MAX_ATTEMPTS = 500
#: draws of one obstacle before it is left out (it kept covering the start or the goal)
OBSTACLE_ATTEMPTS = 50
#: a draw that keeps fewer obstacles is drawn again
MIN_OBSTACLES = 2
#: start configurations are clipped this far inside the joint limits, rad
JOINT_MARGIN_RAD = 0.05
#: controller modes of a campaign, in table order
MODES = ("starworld", "raw")


@dataclass(frozen=True)
class ArmTaskRanges:
    """Ranges of :func:`arm_scenario` (module docstring); lengths in m, angles in rad."""

    start_q_rad: float = 0.3
    goal_q_rad: float = 1.0
    min_goal_height_m: float = 0.1
    min_goal_radius_m: float = 0.25
    min_goal_distance_m: float = 0.25
    num_obstacles: tuple[int, int] = (3, 8)
    sphere_radius_m: tuple[float, float] = (0.03, 0.07)
    box_half_extent_m: tuple[float, float] = (0.02, 0.07)
    path_fraction: tuple[float, float] = (0.25, 0.75)
    path_offset_m: float = 0.12
    margin_m: float = 0.10
    timeout_s: float = 30.0
    success_tol_m: float = 0.02


def _rng(arm: str, seed: int) -> np.random.Generator:
    return np.random.default_rng([zlib.crc32(f"arm-{arm}".encode()), int(seed)])


def _in_ball(rng: np.random.Generator, radius: float) -> np.ndarray:
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    return direction * radius * rng.uniform() ** (1.0 / 3.0)


def _obstacle(rng: np.random.Generator, on_path: np.ndarray, r: ArmTaskRanges) -> Obstacle:
    """A sphere or a box (equally likely) about ``on_path``, offset in a ball."""
    center = on_path + _in_ball(rng, r.path_offset_m)
    if rng.uniform() < 0.5:
        return Sphere(center, rng.uniform(*r.sphere_radius_m))
    rotation = Rotation.random(random_state=rng).as_matrix()
    return Box(center, rng.uniform(*r.box_half_extent_m, 3), rotation)


def _draw(
    rng: np.random.Generator, robot: UrdfRobot, r: ArmTaskRanges, name: str
) -> Scenario | None:
    """One draw, or None when the goal breaks a rule of its own (module docstring)."""
    low = robot.q_min + JOINT_MARGIN_RAD
    high = robot.q_max - JOINT_MARGIN_RAD
    nominal = robot.q_nominal
    nv = nominal.shape[0]
    start_q = np.clip(nominal + rng.uniform(-r.start_q_rad, r.start_q_rad, nv), low, high)
    goal_q = np.clip(nominal + rng.uniform(-r.goal_q_rad, r.goal_q_rad, nv), low, high)
    robot.forward(start_q)
    x0 = robot.ee_position()
    robot.forward(goal_q)
    goal = robot.ee_position()
    pairs = robot.self_collision_pairs
    if pairs.shape[0]:
        gaps = capsule_pair_distances(robot.capsule_segments(), robot.capsule_radii, pairs)
        if gaps.min() < SELF_CLEARANCE_M:
            return None
    if goal[2] < r.min_goal_height_m or np.linalg.norm(goal[:2]) < r.min_goal_radius_m:
        return None
    if np.linalg.norm(goal - x0) < r.min_goal_distance_m:
        return None
    robot.forward(start_q)
    start = robot.capsule_segments()
    count = int(rng.integers(r.num_obstacles[0], r.num_obstacles[1] + 1))
    obstacles = []
    for _ in range(count):
        for _ in range(OBSTACLE_ATTEMPTS):
            obstacle = _obstacle(rng, x0 + rng.uniform(*r.path_fraction) * (goal - x0), r)
            grown = obstacle.inflated(r.margin_m)
            if float(grown.signed_distance(goal[None, :])[0]) <= 0.0:
                continue  # the goal inside it
            if capsule_clearance(*start, robot.capsule_radii, [grown]) <= 0.0:
                continue  # the start's links inside it
            obstacles.append(obstacle)
            break
    if len(obstacles) < MIN_OBSTACLES:
        return None
    return Scenario(
        name=name,
        description=f"{len(obstacles)} spheres and boxes across the path of {robot.name}",
        start_q=start_q,
        goal=goal,
        obstacles=tuple(obstacles),
        margin_m=r.margin_m,
        timeout_s=r.timeout_s,
        success_tol_m=r.success_tol_m,
    )


def arm_scenario(robot: UrdfRobot, seed: int, ranges: ArmTaskRanges | None = None) -> Scenario:
    """The task of ``robot`` (a :class:`~swqp.robots.urdf.UrdfRobot`) picked by ``seed``,
    named ``"<robot.name>-<seed>"``; deterministic (module docstring).

    Raises:
        GenerationError: no valid draw in :data:`MAX_ATTEMPTS`.
    """
    r = ranges or ArmTaskRanges()
    name = f"{robot.name}-{seed}"
    rng = _rng(robot.name, seed)
    for _ in range(MAX_ATTEMPTS):
        scenario = _draw(rng, robot, r, name)
        if scenario is not None:
            return scenario
    raise GenerationError(f"no valid task for {name} in {MAX_ATTEMPTS} draws")


@dataclass(frozen=True)
class ArmTrial:
    """One simulated task and its measures.

    Attributes:
        arm, seed, mode: what was run.
        success: the end effector within tolerance of the goal at the end.
        time_to_goal: first time within tolerance, s (None: never).
        final_error: m.
        capsule_clearance: smallest link-capsule distance to an obstacle, m.
        mesh_clearance: smallest link-mesh distance to an obstacle (coal), m.
        mesh_self_distance: smallest distance between the meshes of two measured
            links (coal), m.
        mesh_collision, self_collision: a tick with the distance above <= 0.
        joint_limit_violation: worst excursion past the limits, rad.
        slack_ticks: ticks whose distance rows needed slack.
        ticks: control ticks; wall_time_s: the trial's wall-clock time, s.
    """

    arm: str
    seed: int
    mode: str
    success: bool
    time_to_goal: float | None
    final_error: float
    capsule_clearance: float
    mesh_clearance: float
    mesh_self_distance: float
    mesh_collision: bool
    self_collision: bool
    joint_limit_violation: float
    slack_ticks: int
    ticks: int
    wall_time_s: float


def run_arm_trial(
    robot: UrdfRobot,
    scenario: Scenario,
    mode: str,
    seed: int = -1,
    tool_length_m: float = 0.0,
    **simulate_options: object,
) -> ArmTrial:
    """Simulate ``scenario`` with ``robot`` in ``mode`` and measure it on the meshes.

    The controller has the defaults of ``scenario.controller_config()`` with the
    arm's ``tool_length_m`` (m); ``simulate_options`` go to :func:`swqp.simulate`
    (``viewer``, ``video_path``, ``video_options``).
    """
    from swqp.mesh_clearance import MeshClearance  # noqa: PLC0415
    from swqp.simulation import simulate  # noqa: PLC0415

    config = scenario.controller_config(tool_length_m=tool_length_m)
    result = simulate(
        scenario, mode=mode, robot=robot, record=True, config=config, **simulate_options
    )
    meter = MeshClearance(robot)
    fixed = None if scenario.is_dynamic else scenario.obstacles_at(0.0)
    mesh, self_distance = math.inf, math.inf
    assert result.q is not None and result.t is not None
    for t, q in zip(result.t.tolist(), result.q, strict=True):
        distances = meter(q, fixed if fixed is not None else scenario.obstacles_at(t))
        mesh = min(mesh, distances.obstacle)
        self_distance = min(self_distance, distances.self)
    slack = sum(n for status, n in result.statuses.items() if "distance_slack" in status)
    return ArmTrial(
        arm=robot.name,
        seed=seed,
        mode=mode,
        success=result.success,
        time_to_goal=result.time_to_goal,
        final_error=result.final_error,
        capsule_clearance=result.min_clearance,
        mesh_clearance=mesh,
        mesh_self_distance=self_distance,
        mesh_collision=mesh <= 0.0,
        self_collision=self_distance <= 0.0,
        joint_limit_violation=result.joint_limit_violation,
        slack_ticks=slack,
        ticks=result.num_ticks,
        wall_time_s=result.wall_time,
    )


def _run_one(arm: str, seed: int, mode: str, ranges: ArmTaskRanges) -> ArmTrial:
    from swqp.robots.library import example_arm  # noqa: PLC0415

    return _run_with(example_arm(arm), arm, seed, mode, ranges)


def _run_with(robot: UrdfRobot, arm: str, seed: int, mode: str, ranges: ArmTaskRanges) -> ArmTrial:
    from swqp.robots.library import ARMS  # noqa: PLC0415

    scenario = arm_scenario(robot, seed, ranges)
    return run_arm_trial(robot, scenario, mode, seed, ARMS[arm].tool_length_m)


def run_arm_campaign(
    arm: str,
    seeds: Sequence[int],
    modes: Sequence[str] = MODES,
    ranges: ArmTaskRanges | None = None,
    workers: int = 1,
) -> list[ArmTrial]:
    """Every (seed, mode) of ``arm`` (a name of :data:`swqp.robots.library.ARMS`),
    on ``workers`` processes (1: in this process, with one robot), in seed-then-mode
    order."""
    r = ranges or ArmTaskRanges()
    jobs = [(arm, int(seed), mode, r) for seed in seeds for mode in modes]
    if workers <= 1:
        from swqp.robots.library import example_arm  # noqa: PLC0415

        robot = example_arm(arm)
        return [_run_with(robot, *job) for job in jobs]
    with cf.ProcessPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(_run_one, *zip(*jobs, strict=True)))


@dataclass(frozen=True)
class ArmSummary:
    """The trials of one arm and mode (:func:`summarize_arm_trials`)."""

    arm: str
    mode: str
    trials: int
    successes: int
    success_low: float
    success_high: float
    mesh_collisions: int
    self_collisions: int
    min_mesh_clearance: float
    min_mesh_self_distance: float
    min_capsule_clearance: float
    max_joint_limit_violation: float
    joint_limit_violations: int
    median_time_to_goal: float
    slack_trials: int


def summarize_arm_trials(trials: Sequence[ArmTrial]) -> list[ArmSummary]:
    """One :class:`ArmSummary` per (arm, mode), in order of appearance."""
    groups: dict[tuple[str, str], list[ArmTrial]] = {}
    for trial in trials:
        groups.setdefault((trial.arm, trial.mode), []).append(trial)
    out = []
    for (arm, mode), group in groups.items():
        wins = sum(t.success for t in group)
        low, high = wilson_interval(wins, len(group))
        times = [t.time_to_goal for t in group if t.success and t.time_to_goal is not None]
        out.append(
            ArmSummary(
                arm=arm,
                mode=mode,
                trials=len(group),
                successes=wins,
                success_low=low,
                success_high=high,
                mesh_collisions=sum(t.mesh_collision for t in group),
                self_collisions=sum(t.self_collision for t in group),
                min_mesh_clearance=min(t.mesh_clearance for t in group),
                min_mesh_self_distance=min(t.mesh_self_distance for t in group),
                min_capsule_clearance=min(t.capsule_clearance for t in group),
                max_joint_limit_violation=max(t.joint_limit_violation for t in group),
                joint_limit_violations=sum(
                    t.joint_limit_violation > JOINT_LIMIT_TOL_RAD for t in group
                ),
                median_time_to_goal=float(np.median(times)) if times else math.nan,
                slack_trials=sum(t.slack_ticks > 0 for t in group),
            )
        )
    return out


def format_mesh_distance(distance_m: float) -> str:
    """A mesh distance in cm; "> 5 cm" beyond the exact range of the mesh check (the
    value is then the broad phase's lower bound, :mod:`swqp.mesh_clearance`)."""
    from swqp.mesh_clearance import EXACT_WITHIN_M  # noqa: PLC0415

    if distance_m >= EXACT_WITHIN_M:
        return f"> {100 * EXACT_WITHIN_M:.0f} cm"
    return f"{100 * distance_m:.2f} cm"


#: what the columns of :func:`format_arm_table` mean (for a written report)
ARM_TABLE_NOTES = (
    "Tasks of swqp.campaign.arms: 3-8 static spheres and boxes across the end effector's "
    "straight path, a goal the arm reaches at a random posture; 30 s, margin 0.10 m; "
    "controller defaults with the arm's tool length. Mesh distances are measured every "
    "tick with coal on the URDF's collision meshes (swqp.mesh_clearance), not on the "
    "capsules; capsule clearance is what the controller's rows hold."
)


def format_arm_table(summaries: Sequence[ArmSummary]) -> str:
    """A Markdown table of :func:`summarize_arm_trials`; distances in cm."""
    lines = [
        "| arm | mode | success | 95 % CI | mesh collisions (obstacle / self) "
        "| min mesh clearance | min mesh self-distance | min capsule clearance "
        "| joint-limit violations (max) | median time to goal | trials with slack |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s in summaries:
        rate = 100 * s.successes / s.trials
        lines.append(
            f"| {s.arm} | {s.mode} | {s.successes}/{s.trials} ({rate:.0f} %) "
            f"| {100 * s.success_low:.0f}-{100 * s.success_high:.0f} % "
            f"| {s.mesh_collisions} / {s.self_collisions} "
            f"| {format_mesh_distance(s.min_mesh_clearance)} "
            f"| {format_mesh_distance(s.min_mesh_self_distance)} "
            f"| {100 * s.min_capsule_clearance:.2f} cm "
            f"| {s.joint_limit_violations} ({s.max_joint_limit_violation:.1e} rad) "
            f"| {s.median_time_to_goal:.1f} s | {s.slack_trials} |"
        )
    return "\n".join(lines)


def trial_rows(trials: Sequence[ArmTrial]) -> list[dict]:
    """The trials as plain dicts (JSON lines)."""
    return [asdict(t) for t in trials]
