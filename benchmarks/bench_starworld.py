"""Time :meth:`swqp.StarWorld.build` on random overlapping scenes.

Scenes: 3-D spheres, 3-D boxes and 2-D ellipses, inflated by 0.1 m, packed so that
obstacles overlap (the centres spread as N^(1/n)), with 10 robot points and a goal
outside every obstacle. For each size the script prints the median and p99 of
``build`` and the ratio of the median to a baseline measured in the same process:
the raw per-obstacle pass a controller makes without reshaping (Γ and normal of
every inflated obstacle at the 11 excluded points).

With ``--scenarios`` it also times the controller's case: the
:class:`~swqp.StarWorldUpdater` calls of closed-loop star-world simulations of the
named scenarios (inflated obstacles, ~35 robot points on the link axes, goal), replayed
once through a fresh updater (proxy reuse across ticks) and once as independent
``StarWorld.build`` calls (no reuse), with the ratio of the two means.

Times are wall-clock (``time.perf_counter``); ``--cpu`` uses the process CPU time
(``time.process_time``), steadier on a loaded machine.

Run::

    python benchmarks/bench_starworld.py [--repeats 30] [--sizes 1 2 4 7 15 30 50 100]
        [--scenarios wall corridor moderate] [--sim-seconds 20] [--cpu]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_starworld_scenes import random_scene  # noqa: E402

import swqp  # noqa: E402
from swqp.reporting import markdown_output
from swqp.starworld import StarWorld, StarWorldUpdater  # noqa: E402

FAMILIES = (
    ("3-D spheres", 3, ["sphere"]),
    ("3-D boxes", 3, ["box"]),
    ("2-D ellipses", 2, ["ellipsoid"]),
)


def _raw_pass(obstacles, points: np.ndarray) -> None:
    for o in obstacles:
        o.gamma(points)
        o.normal(points)


_CLOCK = [time.perf_counter]


def _time(fn, repeats: int) -> np.ndarray:
    clock = _CLOCK[0]
    out = np.empty(repeats)
    for k in range(repeats):
        t0 = clock()
        fn(k)
        out[k] = clock() - t0
    return out


def _record_ticks(name: str, seconds: float) -> list[tuple[list, np.ndarray, np.ndarray, object]]:
    """The updater inputs of a closed-loop star-world simulation of scenario ``name``.

    Per tick: the inflated obstacles (the same objects from tick to tick in a static
    scene, as the controller hands them), robot points, goal and tool vector.
    """
    from swqp.controller import Controller  # noqa: PLC0415

    scenario = swqp.load_scenario(name).with_(timeout_s=seconds)
    robot = swqp.Panda()
    ctrl = Controller(robot, mode="starworld")
    ticks: list[tuple[list, np.ndarray, np.ndarray, object]] = []
    updater = ctrl._updater
    inner = updater.update

    def recording(obstacles, robot=None, goal=None, tool=None):  # noqa: ANN001, ANN202
        ticks.append((list(obstacles), np.array(robot), np.array(goal), tool))
        return inner(obstacles, robot=robot, goal=goal, tool=tool)

    updater.update = recording
    ctrl.reset = lambda: None  # keep the recording updater (simulate calls reset first)
    swqp.simulate(scenario, controller=ctrl, record=False)
    return ticks


def _scenario_ticks(names: list[str], seconds: float) -> None:
    print(
        f"\n{'scenario':10s} {'ticks':>5s} {'pts':>4s}  {'updater mean/med/p99/max ms':>29s}"
        f"  {'build mean/med/p99/max ms':>27s}  ratio"
    )
    for name in names:
        ticks = _record_ticks(name, seconds)
        updater = StarWorldUpdater(margin=0.1)

        def update(k: int, ticks=ticks, updater=updater) -> None:
            obstacles, robot, goal, tool = ticks[k]
            updater.update(obstacles, robot=robot, goal=goal, tool=tool)

        t_up = _time(update, len(ticks))

        def build(k: int, ticks=ticks, memory={}) -> None:  # noqa: B006  (state across ticks)
            obstacles, robot, goal, tool = ticks[k]
            world = StarWorld.build(
                obstacles, robot=robot, goal=goal, margin=0.1, memory=memory, tool=tool
            )
            memory.clear()
            memory.update(world.memory)

        t_b = _time(build, len(ticks))
        pts = np.mean([t[1].shape[0] for t in ticks])

        def stats(t: np.ndarray) -> str:
            q = [t.mean(), np.median(t), np.percentile(t, 99), t.max()]
            return "/".join(f"{1e3 * v:.2f}" for v in q)

        print(
            f"{name:10s} {len(ticks):5d} {pts:4.0f}  {stats(t_up):>29s}  {stats(t_b):>27s}"
            f"  {t_b.mean() / t_up.mean():5.1f}  (cache hits {updater.cache.hits},"
            f" misses {updater.cache.misses}, failed searches kept"
            f" {updater.cache.failure_hits}, worlds reused {updater.world_reuses})"
        )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="scenes per size")
    parser.add_argument("--sizes", type=int, nargs="*", default=[1, 2, 4, 7, 15, 30, 50, 100])
    parser.add_argument("--scenarios", nargs="*", default=[], help="e.g. wall corridor moderate")
    parser.add_argument("--sim-seconds", type=float, default=20.0, help="simulated s per scenario")
    parser.add_argument("--cpu", action="store_true", help="time with time.process_time")
    parser.add_argument(
        "--min-of",
        type=int,
        default=1,
        help="build every scene this many times and keep its fastest time (filters "
        "scheduler noise; the default 1 times every scene once)",
    )
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args()
    with markdown_output(args.markdown, "StarWorld.build"):
        return _run(args)


def _run(args: argparse.Namespace) -> None:
    if args.cpu:
        _CLOCK[0] = time.process_time
    cols = f"{'N':>4s} {'median ms':>10s} {'p99 ms':>8s} {'raw ms':>8s} {'ratio':>7s}"
    print(f"{'scene':14s} {cols}  status")
    for name, dim, kinds in FAMILIES:
        for count in args.sizes:
            scenes = [
                random_scene(1000 * count + s, dim, count, kinds, robot_points=10)
                for s in range(args.repeats)
            ]
            StarWorld.build(*scenes[0][:1], robot=scenes[0][1], goal=scenes[0][2])  # warm caches
            statuses = []  # not the worlds: a growing heap would time the garbage collector

            def build(k: int, scenes=scenes, statuses=statuses) -> None:
                obstacles, robot, goal = scenes[k]
                world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
                statuses.append(world.status)

            def raw(k: int, scenes=scenes) -> None:
                obstacles, robot, goal = scenes[k]
                _raw_pass(obstacles, np.vstack([robot, goal]))

            t_build = np.min([_time(build, args.repeats) for _ in range(args.min_of)], axis=0)
            t_raw = np.min([_time(raw, args.repeats) for _ in range(args.min_of)], axis=0)
            fallbacks = sum(
                status != "ok" and not status.startswith("gap-aware")
                for status in statuses[: args.repeats]  # the first pass (later ones repeat it)
            )
            med, p99, base = np.median(t_build), np.percentile(t_build, 99), np.median(t_raw)
            print(
                f"{name:14s} {count:4d} {1e3 * med:10.2f} {1e3 * p99:8.2f} {1e3 * base:8.3f}"
                f" {med / base:7.1f}  {fallbacks}/{args.repeats} fallbacks"
            )
    if args.scenarios:
        _scenario_ticks(args.scenarios, args.sim_seconds)


if __name__ == "__main__":
    main()
