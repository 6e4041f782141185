"""Time of one control tick: swqp's full step against mink's ``solve_ik`` (OSQP, DAQP).

A measurement, not a test: run ``python benchmarks/bench_step.py`` (``--help`` for
the flags). Everything runs in one process and the methods are interleaved per
tick (round-robin, the order rotating every tick), so machine noise hits all of
them alike; ratios are against swqp's raw-mode step of the same run.

Scenes. For each obstacle count, several scenes: the Panda at a random joint
configuration (inside its limits, links above the floor), a goal 0.2-0.4 m from
the tool centre point, and ``n`` static spheres (radius 3-10 cm) placed 3-35 cm
from a random link capsule, so that (capsule, sphere) pairs enter the distance
constraints. Each scene is a short rollout: swqp's raw controller drives
``q <- q + qdot dt`` at 100 Hz and every method is timed at the same states.
With ``--speed V`` the same scenes move: every sphere at V m/s in a random direction
of its own, handed as new obstacle objects every tick (the star world then rebuilds
every tick, with the memory of the last one); mink gets the moved centres.

Methods (every call timed as a control loop would make it):

* ``swqp raw``: ``Controller(Panda(), mode="raw").step(q, goal, obstacles, dt)``:
  inflation, modulation, distance rows, the QP (DAQP, the default back-end).
* ``swqp starworld``: the same with ``mode="starworld"`` (skipped if it raises).
* ``swqp sw+osqp`` (with ``--osqp-every-tick``): the same with
  ``ControllerConfig(solver="osqp")``: the persistent OSQP workspace instead of DAQP.
* ``mink osqp`` / ``mink daqp``: copy the obstacle poses into the configuration's
  ``MjData``, ``configuration.update(q)``, set the frame target from the nominal
  attractor velocity, ``mink.solve_ik(..., solver=...)``. The model is the Panda
  XML plus one mocap sphere per obstacle; tasks ``FrameTask("tcp")`` (position
  only) + ``PostureTask``; limits ``ConfigurationLimit``, ``VelocityLimit``,
  ``CollisionAvoidanceLimit`` over the same (arm capsule, sphere) pairs with the
  same minimum and detection distances as swqp's dampers.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata

import mink
import mujoco
import numpy as np

import swqp
from swqp.reporting import markdown_output
from swqp.robots.panda import COLLISION_GROUP, EE_SITE

#: control period, s (ControllerConfig.control_rate_hz = 100 Hz)
DT_S = 0.01
DEFAULT_COUNTS = (1, 2, 4, 7, 15, 30, 50)
#: rollout length per scene, ticks
TICKS_PER_SCENE = 25
WARMUP_TICKS = 30
SEED = 20240607
#: the issue's target for the full step
TARGET_P99_US = 1000.0
TARGET_COUNT = 7
BASELINE = "swqp raw"
#: swqp starworld with ControllerConfig(solver="osqp"): OSQP solves every tick
OSQP_EVERY_TICK = "swqp sw+osqp"

#: mink's back-ends through qpsolvers (OSQP at 1e-4, its usual tolerance for IK)
MINK_SOLVER_OPTIONS: dict[str, dict[str, float]] = {
    "osqp": {"eps_abs": 1e-4, "eps_rel": 1e-4},
    "daqp": {},
}


# ----------------------------------------------------------------------------- scenes


@dataclass(frozen=True)
class Scene:
    """A start configuration, a goal and static spheres near the arm."""

    q0: np.ndarray
    goal: np.ndarray
    obstacles: tuple[swqp.Sphere, ...]


def _segment_point_distance(p0: np.ndarray, p1: np.ndarray, x: np.ndarray) -> np.ndarray:
    """Distance from point ``x`` (3,) to each segment [p0, p1], (c, 3) each, m."""
    seg = p1 - p0
    length2 = np.einsum("ij,ij->i", seg, seg)
    t = np.einsum("ij,ij->i", x - p0, seg) / np.where(length2 > 0.0, length2, 1.0)
    t = np.clip(t, 0.0, 1.0)
    return np.linalg.norm(p0 + t[:, None] * seg - x, axis=1)


def make_scene(robot: swqp.Panda, count: int, rng: np.random.Generator) -> Scene:
    """A random valid scene with ``count`` spheres near the arm.

    Valid: every sphere is >= 3 cm from every capsule (swqp keeps 2 cm), and its
    inflated shell (margin 0.10 m) contains neither the tool centre point nor the
    goal.
    """
    margin = swqp.ControllerConfig().margin_m
    movable = np.flatnonzero(robot.capsule_movable)
    while True:
        q = rng.uniform(robot.q_min + 0.2, robot.q_max - 0.2)
        p0, p1, radii = robot.capsule_world(q)
        if min(p0[movable, 2].min(), p1[movable, 2].min()) < -0.01:  # above the floor
            continue
        tcp = robot.ee_position()
        direction = rng.normal(size=3)
        goal = tcp + rng.uniform(0.2, 0.4) * direction / np.linalg.norm(direction)
        spheres: list[swqp.Sphere] = []
        for _ in range(200 * count):
            if len(spheres) == count:
                break
            c = int(rng.choice(movable))
            axis_point = p0[c] + rng.uniform() * (p1[c] - p0[c])
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            r = rng.uniform(0.03, 0.10)
            center = axis_point + u * (radii[c] + r + rng.uniform(0.03, 0.35))
            if np.min(_segment_point_distance(p0, p1, center) - radii) - r < 0.03:
                continue
            if min(np.linalg.norm(tcp - center), np.linalg.norm(goal - center)) < r + margin:
                continue
            spheres.append(swqp.Sphere(center, r))
        if len(spheres) == count:
            return Scene(q, goal, tuple(spheres))


# ----------------------------------------------------------------------------- mink


def mink_model(count: int, mocap: bool = True, collision_bits: bool = True) -> mujoco.MjModel:
    """The Panda XML plus one sphere geom per obstacle.

    Args:
        mocap: put each sphere on its own mocap body (else: a geom of the world body).
        collision_bits: give arm capsules ``contype=1, conaffinity=0`` and spheres
            ``contype=0, conaffinity=1``; our XML has 0/0 on the arm, which makes
            mink's contype/conaffinity filter drop every pair (docs/design.md §9).
    """
    spec = mujoco.MjSpec.from_file(str(swqp.Panda().xml_path))
    if collision_bits:
        for geom in spec.geoms:
            if geom.group == COLLISION_GROUP:
                geom.contype, geom.conaffinity = 1, 0
    for j in range(count):
        far = [2.0 + j, 0.0, 0.0]  # parked until set_obstacles / the first tick
        if mocap:
            parent = spec.worldbody.add_body(name=f"obstacle{j}", mocap=True, pos=far)
            far = [0.0, 0.0, 0.0]
        else:
            parent = spec.worldbody
        geom = parent.add_geom(
            name=f"obstacle{j}",
            type=mujoco.mjtGeom.mjGEOM_SPHERE,
            size=[0.05, 0.0, 0.0],
            pos=far,
            group=4,
        )
        geom.contype, geom.conaffinity = (0, 1) if collision_bits else (0, 0)
    return spec.compile()


def arm_geoms(model: mujoco.MjModel) -> list[str]:
    return [
        model.geom(g).name
        for g in range(model.ngeom)
        if model.geom_group[g] == COLLISION_GROUP and model.geom(g).name
    ]


def mink_pairs_kept(count: int, **kwargs: bool) -> int:
    """Number of (arm capsule, sphere) pairs mink keeps after its pair filtering."""
    model = mink_model(count, **kwargs)
    pairs = [(arm_geoms(model), [f"obstacle{j}" for j in range(count)])]
    return len(mink.CollisionAvoidanceLimit(model, pairs).geom_id_pairs)


class MinkStep:
    """One mink tick on the same problem as swqp, for a fixed obstacle count."""

    def __init__(self, count: int, solver: str, robot: swqp.Panda) -> None:
        cfg = swqp.ControllerConfig()
        self.solver = solver
        self.options = MINK_SOLVER_OPTIONS[solver]
        self.model = mink_model(count)
        self.configuration = mink.Configuration(self.model)
        self.data = self.configuration.data
        self.site = self.model.site(EE_SITE).id
        self.sphere_geoms = np.array([self.model.geom(f"obstacle{j}").id for j in range(count)])
        self.params = (cfg.attractor_gain, cfg.max_ee_speed_mps)
        self.frame_task = mink.FrameTask(
            EE_SITE, "site", position_cost=1.0, orientation_cost=0.0, gain=1.0
        )
        # swqp: posture weight 1e-2 = cost^2, gain 1/s = gain per step / dt
        self.posture_task = mink.PostureTask(
            self.model, cost=np.sqrt(cfg.posture_weight), gain=cfg.posture_gain * DT_S
        )
        self.posture_task.set_target(robot.q_nominal)
        self.tasks = [self.frame_task, self.posture_task]
        # swqp's damper: ddot >= -(xi/d_i)(d - d_s), d_s = 2 cm from the real sphere,
        # pairs within d_s + d_i. mink's row reads ddot >= -(gain/dt^2)(d - d_min)
        # (its bound is 1/dt too loose, docs/design.md §5.3), so gain = (xi/d_i) dt^2 gives the
        # same constraint on the velocity.
        pairs = [(arm_geoms(self.model), [f"obstacle{j}" for j in range(count)])]
        self.collision = mink.CollisionAvoidanceLimit(
            self.model,
            pairs,
            gain=cfg.damper_gain / cfg.influence_distance_m * DT_S**2,
            minimum_distance_from_collisions=cfg.link_clearance_m,
            collision_detection_distance=cfg.link_clearance_m + cfg.influence_distance_m,
        )
        self.limits = [
            mink.ConfigurationLimit(self.model, min_distance_from_limits=cfg.joint_margin_rad),
            mink.VelocityLimit(self.model, dict(zip(robot.joint_names, robot.v_max, strict=True))),
            self.collision,
        ]
        self.qp_rows = 4 * robot.nv + len(self.collision.geom_id_pairs)

    def set_obstacles(self, obstacles: tuple[swqp.Sphere, ...]) -> None:
        """Sphere radii are model constants: set once per scene, outside the timing."""
        for gid, sphere in zip(self.sphere_geoms, obstacles, strict=True):
            self.model.geom_size[gid, 0] = sphere.radius
            self.model.geom_rbound[gid] = sphere.radius
        self.collision._init_broadphase(self.model)  # rbound changed

    def __call__(self, q: np.ndarray, goal: np.ndarray, centers: np.ndarray) -> np.ndarray:
        data = self.data
        data.mocap_pos[:] = centers  # Configuration owns its MjData (docs/design.md §9)
        self.configuration.update(q)
        x = data.site_xpos[self.site]
        gain, v_max = self.params
        v = gain * (goal - x)
        speed = float(np.linalg.norm(v))
        if speed > v_max:
            v *= v_max / speed
        self.frame_task.set_target(
            mink.SE3.from_rotation_and_translation(mink.SO3.identity(), x + v * DT_S)
        )
        return mink.solve_ik(
            self.configuration, self.tasks, DT_S, self.solver, limits=self.limits, **self.options
        )

    def active_rows(self) -> int:
        """Distance rows with a finite bound at the current state (outside the timing)."""
        h = self.collision.compute_qp_inequalities(self.configuration, DT_S).h
        return int(np.isfinite(h).sum())


# ----------------------------------------------------------------------------- runner


@dataclass
class Samples:
    """Timings (s) and active distance rows of one method at one obstacle count."""

    times: list[float] = field(default_factory=list)
    #: per call: True on the first tick of a scene (a controller fresh from reset)
    first: list[bool] = field(default_factory=list)
    rows: list[int] = field(default_factory=list)
    stages: dict[str, list[float]] = field(default_factory=dict)
    failures: int = 0
    qp_rows: int | None = None

    def summary(self) -> dict[str, object]:
        t = np.array(self.times) * 1e6
        first = np.array(self.first, dtype=bool)
        out: dict[str, object] = {
            "calls": int(t.size),
            "median_us": float(np.median(t)),
            "p99_us": float(np.percentile(t, 99)),
            # the same without the first tick of every scene (a new scene per rollout)
            "p99_later_us": float(np.percentile(t[~first], 99)),
            "first_median_us": float(np.median(t[first])),
            "mean_us": float(np.mean(t)),
            "active_rows_mean": float(np.mean(self.rows)),
            "active_rows_max": int(np.max(self.rows)),
            "failures": self.failures,
        }
        if self.qp_rows is not None:
            out["qp_inequality_rows"] = self.qp_rows
        if self.stages:
            out["stage_median_us"] = {k: float(np.median(v) * 1e6) for k, v in self.stages.items()}
        return out


def _starworld_controller(
    robot: swqp.Panda, scene: Scene, config: swqp.ControllerConfig | None = None
) -> swqp.Controller | None:
    try:
        ctrl = swqp.Controller(robot, mode="starworld", config=config)
        ctrl.step(scene.q0, scene.goal, list(scene.obstacles), DT_S)
        ctrl.reset()
        return ctrl
    except Exception as exc:  # noqa: BLE001 - report any failure and go on without it
        print(f"note: mode='starworld' skipped: {type(exc).__name__}: {exc}")
        return None


def run_count(
    count: int,
    calls: int,
    rng: np.random.Generator,
    osqp_every_tick: bool = False,
    speed: float = 0.0,
) -> dict[str, Samples]:
    """Time every method on ``ceil(calls / TICKS_PER_SCENE)`` rollouts of ``count`` spheres
    (with ``osqp_every_tick``, also the star-world step with OSQP on every tick).

    ``speed`` > 0: every sphere moves at that speed (m/s) in a random direction of its
    own, and every tick hands new sphere objects at the moved centres (as a perception
    stack would); the scenes themselves are those of ``speed`` 0.
    """
    robot = swqp.Panda()
    scenes_needed = -(-calls // TICKS_PER_SCENE) + 1  # + one warm-up scene
    scenes = [make_scene(robot, count, rng) for _ in range(scenes_needed)]

    raw = swqp.Controller(swqp.Panda(), mode="raw")
    star = _starworld_controller(swqp.Panda(), scenes[0])
    # the same step on the OSQP back-end
    star_osqp = (
        _starworld_controller(swqp.Panda(), scenes[0], swqp.ControllerConfig(solver="osqp"))
        if osqp_every_tick
        else None
    )
    minks = {f"mink {s}": MinkStep(count, s, robot) for s in ("osqp", "daqp")}

    samples: dict[str, Samples] = {BASELINE: Samples()}
    if star is not None:
        samples["swqp starworld"] = Samples()
    if star_osqp is not None:
        samples[OSQP_EVERY_TICK] = Samples()
    for name, m in minks.items():
        samples[name] = Samples(qp_rows=m.qp_rows)

    last_raw: list[swqp.Command] = []

    def swqp_call(ctrl: swqp.Controller, name: str) -> Callable[..., None]:
        def call(
            q: np.ndarray,
            scene: Scene,
            obstacles: list[swqp.Sphere],
            centers: np.ndarray,
            record: bool,
            first: bool,
        ) -> None:
            t0 = time.perf_counter()
            cmd = ctrl.step(q, scene.goal, obstacles, DT_S)
            elapsed = time.perf_counter() - t0
            if ctrl is raw:
                last_raw.append(cmd)
            if record:
                s = samples[name]
                s.times.append(elapsed)
                s.first.append(first)
                s.rows.append(cmd.active_pairs)
                s.failures += cmd.status == "solver_failure"
                for k, v in cmd.timings.items():
                    s.stages.setdefault(k, []).append(v)

        return call

    def mink_call(step: MinkStep, name: str) -> Callable[..., None]:
        def call(
            q: np.ndarray,
            scene: Scene,
            obstacles: list[swqp.Sphere],
            centers: np.ndarray,
            record: bool,
            first: bool,
        ) -> None:
            failed = False
            t0 = time.perf_counter()
            try:
                step(q, scene.goal, centers)
            except mink.NoSolutionFound:
                failed = True
            elapsed = time.perf_counter() - t0
            if record:
                s = samples[name]
                s.times.append(elapsed)
                s.first.append(first)
                s.rows.append(step.active_rows())
                s.failures += failed

        return call

    methods = [(BASELINE, swqp_call(raw, BASELINE))]
    if star is not None:
        methods.append(("swqp starworld", swqp_call(star, "swqp starworld")))
    if star_osqp is not None:
        methods.append((OSQP_EVERY_TICK, swqp_call(star_osqp, OSQP_EVERY_TICK)))
    methods += [(name, mink_call(m, name)) for name, m in minks.items()]

    # the motions come from their own stream: the scenes are the same at any speed
    motion = np.random.default_rng([SEED, count])
    tick = 0
    recorded = 0
    for k, scene in enumerate(scenes):
        directions = motion.normal(size=(count, 3))
        velocities = speed * directions / np.linalg.norm(directions, axis=1, keepdims=True)
        warm = k == 0
        ticks = WARMUP_TICKS if warm else TICKS_PER_SCENE
        for ctrl in (raw, star, star_osqp):
            if ctrl is not None:
                ctrl.reset()
        for m in minks.values():
            m.set_obstacles(scene.obstacles)
        start = np.array([s.center for s in scene.obstacles])
        obstacles, centers = list(scene.obstacles), start
        q = scene.q0.copy()
        for i in range(ticks):
            if not warm and recorded >= calls:
                break
            if speed > 0.0:  # outside the timing, as a perception stack's output
                centers = start + velocities * (i * DT_S)
                obstacles = [
                    swqp.Sphere(c, s.radius, v)
                    for c, s, v in zip(centers, scene.obstacles, velocities, strict=True)
                ]
            record = not warm
            last_raw.clear()
            shift = tick % len(methods)
            for _, call in methods[shift:] + methods[:shift]:
                call(q, scene, obstacles, centers, record, i == 0)
            # swqp's raw command drives the rollout; every method saw this same q
            q = np.clip(q + last_raw[0].qdot * DT_S, robot.q_min, robot.q_max)
            tick += 1
            recorded += record
    return samples


# ----------------------------------------------------------------------------- report


def simulation_speed() -> dict[str, float] | None:
    """Real-time factor of one raw-mode run of the ``wall`` scenario, or None."""
    simulate = getattr(swqp, "simulate", None)
    load = getattr(swqp, "load_scenario", None)
    source = "swqp.simulate"
    if simulate is None or load is None:
        try:
            from swqp.scenario import load_scenario as load  # noqa: PLC0415
            from swqp.simulation import simulate  # noqa: PLC0415

            source = "swqp.simulation.simulate (not yet exported as swqp.simulate)"
        except Exception as exc:  # noqa: BLE001
            print(f"simulation: skipped, swqp.simulate not available ({exc})")
            return None
    try:
        scenario = load("wall")
        t0 = time.perf_counter()
        result = simulate(scenario, mode="raw", viewer="none")
        wall = time.perf_counter() - t0
    except Exception as exc:  # noqa: BLE001
        print(f"simulation: skipped, {source} raised {type(exc).__name__}: {exc}")
        return None
    factor = result.sim_time / wall
    print(
        f"simulation ({source}, 'wall', raw): sim {result.sim_time:.2f} s in "
        f"{wall:.2f} s wall = real-time factor {factor:.1f}x, success {result.success}"
    )
    return {"sim_time_s": float(result.sim_time), "wall_time_s": wall, "real_time_factor": factor}


def print_table(results: dict[int, dict[str, dict]]) -> None:
    head = (
        f"{'obst':>4} {'method':<15} {'median us':>10} {'p99 us':>9} {'x med':>6} {'x p99':>6} "
        f"{'rows':>11} {'QP rows':>7} {'fail':>4} {'1st med':>8} {'p99 later':>9}"
    )
    print(head)
    print("-" * len(head))
    for count, per in results.items():
        base = per[BASELINE]
        for name, s in per.items():
            rows = f"{s['active_rows_mean']:.1f}/{s['active_rows_max']}"
            qp_rows = s.get("qp_inequality_rows", "")
            print(
                f"{count:>4} {name:<15} {s['median_us']:>10.0f} {s['p99_us']:>9.0f} "
                f"{s['median_us'] / base['median_us']:>6.2f} {s['p99_us'] / base['p99_us']:>6.2f} "
                f"{rows:>11} {qp_rows!s:>7} {s['failures']:>4} {s['first_median_us']:>8.0f}"
                f" {s['p99_later_us']:>9.0f}"
            )
        print()
    print("stage medians (us) of swqp's cmd.timings:")
    stage_names = ("starworld", "modulation", "qp_build", "qp_solve", "total")
    print(f"{'obst':>4} {'method':<15} " + " ".join(f"{n:>10}" for n in stage_names))
    for count, per in results.items():
        for name, s in per.items():
            if "stage_median_us" in s:
                st = s["stage_median_us"]
                print(f"{count:>4} {name:<15} " + " ".join(f"{st[n]:>10.0f}" for n in stage_names))


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--counts", default=",".join(map(str, DEFAULT_COUNTS)))
    parser.add_argument("--calls", type=int, default=400, help="timed calls per method and count")
    parser.add_argument("--quick", action="store_true", help="few calls: a smoke run for CI")
    parser.add_argument("--json", metavar="PATH", help="save the results as JSON")
    parser.add_argument("--no-sim", action="store_true", help="skip the simulation-speed line")
    parser.add_argument(
        "--speed",
        type=float,
        default=0.0,
        metavar="M_PER_S",
        help="move every sphere at this speed in its own random direction, with new "
        "obstacle objects every tick (default 0: static scenes)",
    )
    parser.add_argument(
        "--osqp-every-tick",
        action="store_true",
        help=f"also time {OSQP_EVERY_TICK!r}: the star-world step with OSQP on every tick",
    )
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args(argv)
    if not (np.isfinite(args.speed) and args.speed >= 0.0):
        parser.error(f"--speed must be finite and >= 0, got {args.speed}")
    with markdown_output(args.markdown, "Controller.step against mink"):
        return _run(args)


def _run(args: argparse.Namespace) -> dict:
    counts = [int(c) for c in args.counts.split(",") if c]
    calls = 20 if args.quick else args.calls

    warnings.filterwarnings("ignore", module="qpsolvers")
    print(
        f"swqp step vs mink.solve_ik; dt {DT_S * 1e3:.0f} ms; {calls} calls per method and "
        f"count after {WARMUP_TICKS} warm-up ticks; "
        + (f"spheres moving at {args.speed:g} m/s; " if args.speed > 0.0 else "static spheres; ")
        + f"{os.cpu_count()} cpus; "
        f"mink {metadata.version('mink')}, mujoco {mujoco.__version__}, "
        f"osqp {metadata.version('osqp')}, daqp {metadata.version('daqp')}"
    )
    kept = {
        "as_our_xml (arm contype=conaffinity=0)": mink_pairs_kept(1, collision_bits=False),
        "world-body sphere geoms": mink_pairs_kept(1, mocap=False),
        "mocap sphere bodies (used)": mink_pairs_kept(1),
    }
    n_movable = int(np.sum(swqp.Panda().capsule_movable))
    print(
        f"mink pairs kept per sphere (swqp: {n_movable} movable capsules): "
        + ", ".join(f"{k}: {v}" for k, v in kept.items())
    )

    rng = np.random.default_rng(SEED)
    results: dict[int, dict[str, dict]] = {}
    for count in counts:
        t0 = time.perf_counter()
        samples = run_count(count, calls, rng, args.osqp_every_tick, args.speed)
        results[count] = {name: s.summary() for name, s in samples.items()}
        print(f"  {count:>2} obstacles measured in {time.perf_counter() - t0:.1f} s", flush=True)
    print()
    print_table(results)
    print()
    print(
        "rows = active distance rows per call, mean/max (swqp: cmd.active_pairs; mink: "
        "finite bounds of CollisionAvoidanceLimit). QP rows = mink's inequality rows "
        "(2x7 position + 2x7 velocity + one per kept pair, inactive ones with h = inf); "
        "swqp's QP has a box on qdot plus only the active rows."
    )
    print(
        "x med / x p99 = ratio to swqp raw of the same count. swqp times are the full "
        "step (inflation + modulation + QP); mink's are update + target + solve_ik only."
    )
    if args.osqp_every_tick:
        print(
            f"{OSQP_EVERY_TICK} = swqp starworld with ControllerConfig(solver='osqp'): "
            "OSQP on every tick instead of DAQP."
        )
    print(
        "1st med = median of the first tick of every scene (a controller fresh from "
        f"reset, every {TICKS_PER_SCENE} ticks); p99 later = p99 without those ticks."
    )
    if TARGET_COUNT in results:
        mo = results[TARGET_COUNT].get("mink osqp")
        # the step is the star-world one (star world + modulation + QP)
        for name in ("swqp starworld", OSQP_EVERY_TICK, BASELINE):
            s = results[TARGET_COUNT].get(name)
            if s is None:
                continue
            ok = s["p99_us"] <= TARGET_P99_US and (mo is None or s["p99_us"] < mo["p99_us"])
            print(
                f"target (issue), {name}: p99 <= {TARGET_P99_US:.0f} us at {TARGET_COUNT} "
                f"obstacles and faster than mink + OSQP: p99 {s['p99_us']:.0f} us"
                + (f" vs mink osqp p99 {mo['p99_us']:.0f} us" if mo else "")
                + (" -> met" if ok else " -> NOT met")
            )
    else:
        print(
            f"target (issue): swqp full step p99 <= {TARGET_P99_US:.0f} us at "
            f"{TARGET_COUNT} obstacles and faster than mink + OSQP (count not measured)"
        )
    sim = None if args.no_sim else simulation_speed()

    out = {
        "meta": {
            "dt_s": DT_S,
            "calls": calls,
            "sphere_speed_mps": args.speed,
            "seed": SEED,
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "mink": metadata.version("mink"),
            "mujoco": mujoco.__version__,
            "osqp": metadata.version("osqp"),
            "daqp": metadata.version("daqp"),
            "mink_pairs_kept_per_sphere": kept,
        },
        "results": {str(k): v for k, v in results.items()},
        "simulation": sim,
    }
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
        print(f"saved {args.json}")
    return out


if __name__ == "__main__":
    main()
