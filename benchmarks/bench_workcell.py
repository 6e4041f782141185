"""Time of one control tick in work cells: swqp's full step against mink's ``solve_ik``.

A measurement, not a test: run ``python benchmarks/bench_workcell.py`` (``--help`` for
the flags). Everything runs in one process; at every tick the methods are timed at the
same state in an order that rotates, so machine noise hits all of them alike. Ratios
are against mink + OSQP of the same run.

Scenes (:mod:`swqp.campaign.workcells`): a shelf, a table, a cage around a table, and a
cell (a table with a shelf beside it), each of boxes and cylinders with cans, boxes
and balls on them (8-31 obstacles; the cells have about 20). The Panda starts at a
random configuration clear of every obstacle by 3 cm (its tool 12 cm), and the goal is
8 cm above an object's top (a pre-grasp). Each scene is a closed-loop rollout driven
by swqp's star-world command (``q <- q + qdot dt`` at 100 Hz).

Methods:

* ``swqp starworld`` / ``swqp raw``: ``Controller(Panda(), mode=...).step(q, goal,
  obstacles, dt)``, the whole step (validation, inflation or star world, modulation,
  distance rows, QP).
* ``mink osqp`` / ``mink daqp``: ``configuration.update(q)``, the frame target from the
  attractor, ``mink.solve_ik`` with ``FrameTask`` (position) + ``PostureTask`` and the
  limits ``ConfigurationLimit``, ``VelocityLimit`` and ``CollisionAvoidanceLimit`` over
  every (arm capsule, obstacle) pair, at swqp's clearance and detection distances (see
  ``bench_step.py``, whose conventions this follows). The obstacles are MuJoCo boxes,
  cylinders and spheres of the same sizes and poses.

Printed per scene kind: obstacles per scene, then per method the median and p99 of the
tick in µs, their ratios to mink + OSQP, and the issue's target line.
"""

from __future__ import annotations

import argparse
import json
import time

import mink
import mujoco
import numpy as np
from bench_step import DT_S, MINK_SOLVER_OPTIONS, arm_geoms

import swqp
from swqp.campaign import workcells
from swqp.reporting import markdown_output
from swqp.robots.panda import COLLISION_GROUP, EE_SITE

KINDS = ("shelf", "table", "cage", "cell")
BASELINE = "mink osqp"
METHODS = ("swqp starworld", "swqp raw", "mink osqp", "mink daqp")
SEED = 20261221
#: the issue's targets for the star-world step in the ~20-obstacle cells, µs
TARGET_MEDIAN_US = 1000.0
TARGET_P99_US = 2000.0


def _clear_start(robot: swqp.Panda, obstacles: list, rng: np.random.Generator) -> np.ndarray | None:
    """A configuration 3 cm clear of every obstacle (the tool 12 cm), or None."""
    movable = robot.capsule_movable
    for _ in range(400):
        q = np.clip(
            robot.q_nominal + rng.uniform(-0.6, 0.6, robot.nv), robot.q_min + 0.05,
            robot.q_max - 0.05,
        )  # fmt: skip
        p0, p1, radii = robot.capsule_world(q)
        x = robot.ee_position()
        if all(
            (o.segment_distance(p0[movable], p1[movable]).distance - radii[movable]).min() > 0.03
            and o.signed_distance(x[None])[0] > 0.12
            for o in obstacles
        ):
            return q
    return None


def _pre_grasp(furniture: workcells.Furniture, rng: np.random.Generator) -> np.ndarray:
    """8 cm above the top of one of the objects."""
    obj = furniture.objects[int(rng.integers(len(furniture.objects)))]
    top = float(obj.support(np.array([[0.0, 0.0, 1.0]]))[0])
    return np.array([obj.center[0], obj.center[1], top + 0.08])


def mink_model(obstacles: list) -> mujoco.MjModel:
    """The Panda XML plus one mocap body with a box, cylinder or sphere per obstacle."""
    spec = mujoco.MjSpec.from_file(str(swqp.Panda().xml_path))
    for geom in spec.geoms:
        if geom.group == COLLISION_GROUP:
            geom.contype, geom.conaffinity = 1, 0
    for j, o in enumerate(obstacles):
        quat = np.zeros(4)
        rotation = getattr(o, "rotation", np.eye(3))  # a sphere has none
        mujoco.mju_mat2Quat(quat, np.asarray(rotation, dtype=float).ravel())
        body = spec.worldbody.add_body(name=f"obstacle{j}", mocap=True, pos=o.center, quat=quat)
        if isinstance(o, swqp.Box):
            kind, size = mujoco.mjtGeom.mjGEOM_BOX, list(o.half_extents)
        elif isinstance(o, swqp.Cylinder):
            kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [o.radius, o.half_height, 0.0]
        else:
            kind, size = mujoco.mjtGeom.mjGEOM_SPHERE, [o.radius, 0.0, 0.0]
        geom = body.add_geom(name=f"obstacle{j}", type=kind, size=size, group=4)
        geom.contype, geom.conaffinity = 0, 1
    return spec.compile()


class MinkStep:
    """One mink tick on a work cell (the problem of ``bench_step.MinkStep``)."""

    def __init__(self, obstacles: list, solver: str, robot: swqp.Panda) -> None:
        cfg = swqp.ControllerConfig()
        self.solver, self.options = solver, MINK_SOLVER_OPTIONS[solver]
        self.model = mink_model(obstacles)
        self.configuration = mink.Configuration(self.model)
        self.site = self.model.site(EE_SITE).id
        self.gain, self.v_max = cfg.attractor_gain, cfg.max_ee_speed_mps
        self.frame_task = mink.FrameTask(
            EE_SITE, "site", position_cost=1.0, orientation_cost=0.0, gain=1.0
        )
        posture = mink.PostureTask(
            self.model, cost=np.sqrt(cfg.posture_weight), gain=cfg.posture_gain * DT_S
        )
        posture.set_target(robot.q_nominal)
        self.tasks = [self.frame_task, posture]
        pairs = [(arm_geoms(self.model), [f"obstacle{j}" for j in range(len(obstacles))])]
        collision = mink.CollisionAvoidanceLimit(
            self.model,
            pairs,
            gain=cfg.damper_gain / cfg.influence_distance_m * DT_S**2,
            minimum_distance_from_collisions=cfg.link_clearance_m,
            collision_detection_distance=cfg.link_clearance_m + cfg.influence_distance_m,
        )
        self.limits = [
            mink.ConfigurationLimit(self.model, min_distance_from_limits=cfg.joint_margin_rad),
            mink.VelocityLimit(self.model, dict(zip(robot.joint_names, robot.v_max, strict=True))),
            collision,
        ]

    def __call__(self, q: np.ndarray, goal: np.ndarray) -> None:
        self.configuration.update(q)
        x = self.configuration.data.site_xpos[self.site]
        v = self.gain * (goal - x)
        speed = float(np.linalg.norm(v))
        if speed > self.v_max:
            v *= self.v_max / speed
        self.frame_task.set_target(
            mink.SE3.from_rotation_and_translation(mink.SO3.identity(), x + v * DT_S)
        )
        mink.solve_ik(
            self.configuration, self.tasks, DT_S, self.solver, limits=self.limits, **self.options
        )


def run_kind(kind: str, scenes: int, ticks: int, rng: np.random.Generator) -> dict:
    """Time every method over ``scenes`` rollouts of ``ticks`` in work cells of ``kind``."""
    robot = swqp.Panda()
    times: dict[str, list[float]] = {m: [] for m in METHODS}
    sizes, failures = [], {m: 0 for m in METHODS}
    made = 0
    while made < scenes:
        furniture = workcells.KINDS[kind](rng)
        obstacles = furniture.obstacles
        q = _clear_start(robot, obstacles, rng)
        if q is None:
            continue
        goal = _pre_grasp(furniture, rng)
        made += 1
        sizes.append(len(obstacles))
        ctrls = {
            "swqp starworld": swqp.Controller(swqp.Panda(), mode="starworld"),
            "swqp raw": swqp.Controller(swqp.Panda(), mode="raw"),
        }
        minks = {f"mink {s}": MinkStep(obstacles, s, robot) for s in ("osqp", "daqp")}
        for i in range(ticks):
            drive = None
            order = METHODS[i % 4 :] + METHODS[: i % 4]
            for name in order:
                t0 = time.perf_counter()
                if name in ctrls:
                    cmd = ctrls[name].step(q, goal, obstacles, DT_S)
                    failures[name] += "solver_failure" in cmd.flags
                    if name == "swqp starworld":
                        drive = cmd.qdot
                else:
                    try:
                        minks[name](q, goal)
                    except mink.NoSolutionFound:
                        failures[name] += 1
                times[name].append(time.perf_counter() - t0)
            q = np.clip(q + drive * DT_S, robot.q_min, robot.q_max)
    out: dict = {"obstacles": sizes, "methods": {}}
    base = np.array(times[BASELINE]) * 1e6
    for name in METHODS:
        t = np.array(times[name]) * 1e6
        out["methods"][name] = {
            "median_us": float(np.median(t)),
            "p99_us": float(np.percentile(t, 99)),
            "x_median": float(np.median(t) / np.median(base)),
            "x_p99": float(np.percentile(t, 99) / np.percentile(base, 99)),
            "failures": failures[name],
            "calls": int(t.size),
        }
    return out


def print_table(results: dict[str, dict]) -> None:
    head = f"{'kind':<6} {'obst':>8} {'method':<15} {'median us':>10} {'p99 us':>8} "
    head += f"{'x med':>6} {'x p99':>6} {'fail':>4}"
    print(head)
    print("-" * len(head))
    for kind, res in results.items():
        n = res["obstacles"]
        for name, s in res["methods"].items():
            print(
                f"{kind:<6} {f'{min(n)}-{max(n)}':>8} {name:<15} {s['median_us']:>10.0f} "
                f"{s['p99_us']:>8.0f} {s['x_median']:>6.2f} {s['x_p99']:>6.2f} {s['failures']:>4}"
            )
        print()
    print(f"x med / x p99: ratio to {BASELINE} over the same ticks.")
    for kind in ("cell", "cage"):
        if kind in results:
            s = results[kind]["methods"]["swqp starworld"]
            m = results[kind]["methods"][BASELINE]
            met = (
                s["median_us"] <= TARGET_MEDIAN_US
                and s["p99_us"] <= TARGET_P99_US
                and s["p99_us"] < m["p99_us"]
                and s["median_us"] < m["median_us"]
            )
            print(
                f"target (issue), swqp starworld in the {kind}s: median <= "
                f"{TARGET_MEDIAN_US:.0f} us, p99 <= {TARGET_P99_US:.0f} us and faster than "
                f"{BASELINE}: {s['median_us']:.0f}/{s['p99_us']:.0f} us vs "
                f"{m['median_us']:.0f}/{m['p99_us']:.0f} us -> {'met' if met else 'NOT met'}"
            )


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kinds", default=",".join(KINDS))
    parser.add_argument("--scenes", type=int, default=6, help="rollouts per kind")
    parser.add_argument("--ticks", type=int, default=150, help="ticks per rollout")
    parser.add_argument("--json", metavar="PATH", help="save the results as JSON")
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args(argv)
    with markdown_output(args.markdown, "Controller.step in work cells against mink"):
        return _run(args)


def _run(args: argparse.Namespace) -> dict:
    rng = np.random.default_rng(SEED)
    swqp.Controller(swqp.Panda(), mode="starworld")  # compile / load the kernels first
    results = {}
    for kind in args.kinds.split(","):
        t0 = time.perf_counter()
        results[kind] = run_kind(kind, args.scenes, args.ticks, rng)
        print(f"{kind}: measured in {time.perf_counter() - t0:.1f} s")
    print()
    print_table(results)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(results, f, indent=2)
    return results


if __name__ == "__main__":
    main()
