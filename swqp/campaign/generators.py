"""Seeded, randomized scenario families: ``generate(family, seed) -> Scenario``.

A *family* is a distribution over :class:`~swqp.Scenario` instances; a seed picks
one. The same ``(family, seed)`` gives the same instance on every machine and in
every process (the random stream is seeded by ``crc32(family)`` and the seed, never
by Python's salted ``hash``), so every method of a campaign is run on the same
instances (paired comparisons).

Families and their ranges (every draw independent and uniform):

**Paper families** ``test``, ``overlap``, ``simple``, ``moderate``, ``corridor``,
``wall``: the shipped scenario of that name, perturbed by :class:`Perturbation`
(defaults below):

* each obstacle centre: every axis ± ``center_m`` = 0.03 m (obstacles move
  independently, so overlaps and gaps change);
* each size parameter (radius, semi-axis, half-extent, half-height,
  half-length): × [0.85, 1.15], independently per parameter;
* motions: sinusoid amplitude vector × [0.8, 1.2], frequency × [0.8, 1.2],
  phase ± 0.3 rad; linear velocity × [0.8, 1.2] with the bounds moved with the
  centre; waypoints moved with the centre, speed × [0.8, 1.2];
* start configuration: every joint ± 0.05 rad, then clipped 0.05 rad inside the
  joint limits;
* goal: every axis ± 0.03 m.

**cluttered**: 5-15 overlapping mixed shapes around the straight path
(:class:`ClutterRanges`, defaults below):

* start: one of the six paper scenarios' start configurations, every joint
  ± 0.1 rad (clipped as above); their end-effectors all lie at y < -0.18 m;
* goal: x in [0.35, 0.65], y in [0.15, 0.50], z in [0.20, 0.60] m -- on the other
  side of the base's x-z plane from the start, 0.33 m or more away;
* obstacles: a count in {5, ..., 15}; 2-4 cluster centres at a fraction
  [0.4, 0.7] of the straight path from the start's end-effector to the goal,
  offset by up to 0.05 m (uniform in a ball); every obstacle joins a random
  cluster, its centre up to 0.06 m from the cluster centre (uniform in a
  ball), so members overlap once inflated and often before;
* shapes: sphere, box, ellipsoid or cylinder with equal probability; sphere
  radius [0.03, 0.07] m, box half-extents [0.02, 0.07] m, ellipsoid semi-axes
  [0.03, 0.08] m, cylinder radius [0.02, 0.06] m and half-height
  [0.03, 0.10] m; uniformly random orientation (except spheres);
* motion: each obstacle moves with probability 0.3, sinusoidally, along a
  random direction, amplitude [0.03, 0.10] m, frequency [0.05, 0.15] Hz, phase
  [0, 2 pi) rad.

**Work-cell families** ``table``, ``shelf``, ``cage``, ``cell``:
pre-grasp goals among furniture (:mod:`swqp.campaign.workcell_families`, with its
own rejection rules and a 40 s timeout).

Every other family keeps the shipped scenarios' margin (0.10 m), tolerance (0.02 m)
and timeout (60 s). A draw is rejected and redrawn from the same stream only
for the rules of :mod:`swqp.campaign.validity` (start or goal in collision with
an inflated obstacle, goal out of reach); :func:`generate_instance` reports how
many draws were rejected and why.
"""

from __future__ import annotations

import math
import zlib
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from swqp.campaign import workcell_families
from swqp.campaign.validity import rejection_reason
from swqp.campaign.workcell_families import WORKCELL_FAMILIES
from swqp.errors import InvalidInputError, SwqpError
from swqp.geometry import Box, Capsule, Cylinder, Ellipsoid, Sphere
from swqp.geometry.base import Obstacle
from swqp.motion import LinearMotion, Motion, SinusoidalMotion, StaticMotion, WaypointMotion
from swqp.robots import Panda
from swqp.scenario import Scenario, load_scenario

#: the families built from the six paper scenarios, in the paper's order
PAPER_FAMILIES = ("test", "overlap", "simple", "moderate", "corridor", "wall")
#: every family :func:`generate` knows
FAMILIES = (*PAPER_FAMILIES, "cluttered", *WORKCELL_FAMILIES)
#: draws tried before :func:`generate` gives up on a seed
MAX_ATTEMPTS = 1000
#: start configurations are clipped this far inside the joint limits, rad
#: (the controller's default ``joint_margin_rad``)
JOINT_MARGIN_RAD = 0.05


class GenerationError(SwqpError):
    """No valid instance was found for a family and seed."""


@dataclass(frozen=True)
class Perturbation:
    """Ranges of the paper families' perturbations (see the module docstring).

    Attributes:
        center_m: each obstacle centre moves by U(-c, c) along every axis, m.
        size_scale: each size parameter is multiplied by U(lo, hi).
        motion_scale: amplitudes, velocities and speeds are multiplied by U(lo, hi).
        frequency_scale: sinusoid frequencies are multiplied by U(lo, hi).
        phase_rad: sinusoid phases move by U(-p, p), rad.
        start_q_rad: every start joint moves by U(-s, s), rad.
        goal_m: the goal moves by U(-g, g) along every axis, m.
    """

    center_m: float = 0.03
    size_scale: tuple[float, float] = (0.85, 1.15)
    motion_scale: tuple[float, float] = (0.8, 1.2)
    frequency_scale: tuple[float, float] = (0.8, 1.2)
    phase_rad: float = 0.3
    start_q_rad: float = 0.05
    goal_m: float = 0.03


@dataclass(frozen=True)
class ClutterRanges:
    """Ranges of the ``cluttered`` family (see the module docstring); lengths in m."""

    num_obstacles: tuple[int, int] = (5, 15)
    num_clusters: tuple[int, int] = (2, 4)
    cluster_path_fraction: tuple[float, float] = (0.4, 0.7)
    cluster_offset_m: float = 0.05
    member_offset_m: float = 0.06
    start_q_rad: float = 0.1
    goal_low_m: tuple[float, float, float] = (0.35, 0.15, 0.20)
    goal_high_m: tuple[float, float, float] = (0.65, 0.50, 0.60)
    sphere_radius_m: tuple[float, float] = (0.03, 0.07)
    box_half_extent_m: tuple[float, float] = (0.02, 0.07)
    ellipsoid_axis_m: tuple[float, float] = (0.03, 0.08)
    cylinder_radius_m: tuple[float, float] = (0.02, 0.06)
    cylinder_half_height_m: tuple[float, float] = (0.03, 0.10)
    moving_probability: float = 0.3
    amplitude_m: tuple[float, float] = (0.03, 0.10)
    frequency_hz: tuple[float, float] = (0.05, 0.15)


@dataclass(frozen=True)
class GeneratedInstance:
    """One accepted instance and what it took to find it.

    Attributes:
        family, seed: what was asked for.
        scenario: the accepted instance, named ``"{family}-{seed}"``.
        attempts: draws made, the accepted one included (>= 1).
        rejections: rejected draws per reason of :mod:`swqp.campaign.validity`.
    """

    family: str
    seed: int
    scenario: Scenario
    attempts: int
    rejections: dict[str, int] = field(default_factory=dict)

    @property
    def num_rejected(self) -> int:
        """Rejected draws, ``attempts - 1``."""
        return self.attempts - 1


def generate(family: str, seed: int, robot: Panda | None = None) -> Scenario:
    """The instance of ``family`` picked by ``seed``; deterministic.

    Args:
        family: one of :data:`FAMILIES`.
        seed: a non-negative integer.
        robot: the :class:`swqp.Panda` used for the start-collision check; a new
            one by default.

    Raises:
        InvalidInputError: unknown family or a negative seed.
        GenerationError: no valid draw within :data:`MAX_ATTEMPTS`.
    """
    return generate_instance(family, seed, robot).scenario


def generate_instance(family: str, seed: int, robot: Panda | None = None) -> GeneratedInstance:
    """Like :func:`generate`, with the number of draws and the rejection reasons."""
    draw = _sampler(family)
    seed = _check_seed(seed)
    robot = robot if robot is not None else Panda()
    rng = np.random.default_rng([zlib.crc32(family.encode("utf-8")), seed])
    rejections: Counter[str] = Counter()
    rule = workcell_families.rejection_reason if family in WORKCELL_FAMILIES else rejection_reason
    for attempt in range(1, MAX_ATTEMPTS + 1):
        scenario = draw(rng, robot).with_(name=f"{family}-{seed}")
        reason = rule(scenario, robot)
        if reason is None:
            notes = (
                f"generated by swqp.campaign.generate({family!r}, {seed}); "
                f"{attempt - 1} draw(s) rejected {dict(sorted(rejections.items()))}"
            )
            scenario = scenario.with_(notes=notes)
            return GeneratedInstance(family, seed, scenario, attempt, dict(rejections))
        rejections[reason] += 1
    raise GenerationError(
        f"no valid {family!r} instance for seed {seed} in {MAX_ATTEMPTS} draws "
        f"(rejections: {dict(rejections)}); widen the family's ranges"
    )


def _check_seed(seed: int) -> int:
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InvalidInputError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def _sampler(family: str) -> Callable[[np.random.Generator, Panda], Scenario]:
    if family == "cluttered":
        return lambda rng, robot: _draw_cluttered(rng, robot, ClutterRanges())
    if family in WORKCELL_FAMILIES:
        return lambda rng, robot: workcell_families.draw(family, rng, robot)
    if family in PAPER_FAMILIES:
        base = load_scenario(family)
        return lambda rng, robot: _draw_perturbed(base, rng, robot, Perturbation())
    raise InvalidInputError(f"unknown family {family!r}; valid families: {', '.join(FAMILIES)}")


# ------------------------------------------------------------- paper families
def _draw_perturbed(
    base: Scenario, rng: np.random.Generator, robot: Panda, p: Perturbation
) -> Scenario:
    obstacles = []
    for obstacle, motion in base.obstacles:
        offset = rng.uniform(-p.center_m, p.center_m, 3)
        shape = _scaled(obstacle, rng, p.size_scale).moved_to(obstacle.center + offset)
        obstacles.append((shape, _perturbed_motion(motion, offset, rng, p)))
    start_q = base.start_q + rng.uniform(-p.start_q_rad, p.start_q_rad, base.start_q.shape)
    goal = base.goal + rng.uniform(-p.goal_m, p.goal_m, 3)
    return base.with_(
        description=f"{base.description} (randomized)",
        start_q=_clip_to_limits(start_q, robot),
        goal=goal,
        obstacles=tuple(obstacles),
    )


def _scaled(obstacle: Obstacle, rng: np.random.Generator, scale: tuple[float, float]) -> Obstacle:
    """The same shape with every size parameter multiplied by an independent U(scale)."""

    def s(size: float | np.ndarray) -> float | np.ndarray:
        arr = np.asarray(size, dtype=float)
        if arr.ndim:
            return arr * rng.uniform(*scale, arr.shape)
        return float(arr) * float(rng.uniform(*scale))

    c = obstacle.center
    if isinstance(obstacle, Sphere):
        return Sphere(c, s(obstacle.radius))
    if isinstance(obstacle, Ellipsoid):
        return Ellipsoid(c, s(obstacle.axes), obstacle.rotation)
    if isinstance(obstacle, Box):
        return Box(c, s(obstacle.half_extents), obstacle.rotation)
    if isinstance(obstacle, Cylinder):
        return Cylinder(c, s(obstacle.radius), s(obstacle.half_height), obstacle.rotation)
    if isinstance(obstacle, Capsule):
        return Capsule(c, s(obstacle.radius), s(obstacle.half_length), obstacle.rotation)
    raise InvalidInputError(f"cannot perturb the size of a {type(obstacle).__name__}")


def _perturbed_motion(
    motion: Motion, offset: np.ndarray, rng: np.random.Generator, p: Perturbation
) -> Motion:
    """``motion`` moved by ``offset`` (m) with its speeds and frequencies perturbed."""
    if isinstance(motion, StaticMotion):
        return StaticMotion(motion.start + offset)
    if isinstance(motion, SinusoidalMotion):
        return SinusoidalMotion(
            motion.start + offset,
            motion.amplitude * rng.uniform(*p.motion_scale),
            motion.frequency_hz * rng.uniform(*p.frequency_scale),
            motion.phase_rad + rng.uniform(-p.phase_rad, p.phase_rad),
        )
    if isinstance(motion, LinearMotion):
        return LinearMotion(
            motion.start + offset,
            motion.velocity_mps * rng.uniform(*p.motion_scale),
            lower=motion.lower + offset,
            upper=motion.upper + offset,
            bounce=motion.bounce,
        )
    if isinstance(motion, WaypointMotion):
        return WaypointMotion(
            motion.points + offset,
            motion.speed_mps * rng.uniform(*p.motion_scale),
            loop=motion.loop,
        )
    raise InvalidInputError(f"cannot perturb a {type(motion).__name__}")


def _clip_to_limits(q: np.ndarray, robot: Panda) -> np.ndarray:
    return np.clip(q, robot.q_min + JOINT_MARGIN_RAD, robot.q_max - JOINT_MARGIN_RAD)


# ------------------------------------------------------------------ cluttered
def _draw_cluttered(rng: np.random.Generator, robot: Panda, r: ClutterRanges) -> Scenario:
    template = load_scenario(PAPER_FAMILIES[int(rng.integers(len(PAPER_FAMILIES)))])
    start_q = template.start_q + rng.uniform(-r.start_q_rad, r.start_q_rad, 7)
    start_q = _clip_to_limits(start_q, robot)
    robot.forward(start_q)
    x0 = robot.ee_position()
    goal = rng.uniform(r.goal_low_m, r.goal_high_m)

    num_clusters = int(rng.integers(r.num_clusters[0], r.num_clusters[1] + 1))
    fractions = rng.uniform(*r.cluster_path_fraction, num_clusters)
    clusters = x0 + fractions[:, None] * (goal - x0)
    clusters += _in_ball(rng, r.cluster_offset_m, num_clusters)

    count = int(rng.integers(r.num_obstacles[0], r.num_obstacles[1] + 1))
    obstacles = []
    for _ in range(count):
        center = clusters[int(rng.integers(num_clusters))] + _in_ball(rng, r.member_offset_m, 1)[0]
        shape = _random_shape(rng, center, r)
        obstacles.append((shape, _random_motion(rng, center, r)))
    return Scenario(
        name="cluttered",
        description=f"{count} overlapping mixed convex obstacles in {num_clusters} clusters "
        "across the straight path (randomized)",
        start_q=start_q,
        goal=goal,
        obstacles=tuple(obstacles),
        margin_m=template.margin_m,
        timeout_s=template.timeout_s,
        success_tol_m=template.success_tol_m,
        success_tol_rad=template.success_tol_rad,
    )


def _in_ball(rng: np.random.Generator, radius: float, count: int) -> np.ndarray:
    """(count, 3) points uniform in the ball of ``radius`` about the origin."""
    direction = rng.normal(size=(count, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return direction * (radius * rng.uniform(size=(count, 1)) ** (1.0 / 3.0))


def _random_shape(rng: np.random.Generator, center: np.ndarray, r: ClutterRanges) -> Obstacle:
    kind = ("sphere", "box", "ellipsoid", "cylinder")[int(rng.integers(4))]
    if kind == "sphere":
        return Sphere(center, rng.uniform(*r.sphere_radius_m))
    rotation = Rotation.random(random_state=rng).as_matrix()
    if kind == "box":
        return Box(center, rng.uniform(*r.box_half_extent_m, 3), rotation)
    if kind == "ellipsoid":
        return Ellipsoid(center, rng.uniform(*r.ellipsoid_axis_m, 3), rotation)
    radius = rng.uniform(*r.cylinder_radius_m)
    return Cylinder(center, radius, rng.uniform(*r.cylinder_half_height_m), rotation)


def _random_motion(rng: np.random.Generator, center: np.ndarray, r: ClutterRanges) -> Motion:
    if rng.uniform() >= r.moving_probability:
        return StaticMotion(center)
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    return SinusoidalMotion(
        center,
        direction * rng.uniform(*r.amplitude_m),
        rng.uniform(*r.frequency_hz),
        rng.uniform(0.0, 2.0 * math.pi),
    )
