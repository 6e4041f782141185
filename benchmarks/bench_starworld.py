"""Time :meth:`swqp.StarWorld.build` on random overlapping scenes.

Scenes: 3-D spheres, 3-D boxes and 2-D ellipses, inflated by 0.1 m, packed so that
obstacles overlap (the centres spread as N^(1/n)), with 10 robot points and a goal
outside every obstacle. For each size the script prints the median and p99 of
``build`` and the ratio of the median to a baseline measured in the same process:
the raw per-obstacle pass a controller makes without reshaping (Γ and normal of
every inflated obstacle at the 11 excluded points).

Run::

    python benchmarks/bench_starworld.py [--repeats 30] [--sizes 1 2 4 7 15 30 50 100]
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from test_starworld_scenes import random_scene  # noqa: E402

from swqp.starworld import StarWorld  # noqa: E402

FAMILIES = (
    ("3-D spheres", 3, ["sphere"]),
    ("3-D boxes", 3, ["box"]),
    ("2-D ellipses", 2, ["ellipsoid"]),
)


def _raw_pass(obstacles, points: np.ndarray) -> None:
    for o in obstacles:
        o.gamma(points)
        o.normal(points)


def _time(fn, repeats: int) -> np.ndarray:
    out = np.empty(repeats)
    for k in range(repeats):
        t0 = time.perf_counter()
        fn(k)
        out[k] = time.perf_counter() - t0
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=30, help="scenes per size")
    parser.add_argument("--sizes", type=int, nargs="*", default=[1, 2, 4, 7, 15, 30, 50, 100])
    args = parser.parse_args()
    cols = f"{'N':>4s} {'median ms':>10s} {'p99 ms':>8s} {'raw ms':>8s} {'ratio':>7s}"
    print(f"{'scene':14s} {cols}  status")
    for name, dim, kinds in FAMILIES:
        for count in args.sizes:
            scenes = [
                random_scene(1000 * count + s, dim, count, kinds, robot_points=10)
                for s in range(args.repeats)
            ]
            StarWorld.build(*scenes[0][:1], robot=scenes[0][1], goal=scenes[0][2])  # warm caches
            worlds = []

            def build(k: int, scenes=scenes, worlds=worlds) -> None:
                obstacles, robot, goal = scenes[k]
                worlds.append(StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1))

            def raw(k: int, scenes=scenes) -> None:
                obstacles, robot, goal = scenes[k]
                _raw_pass(obstacles, np.vstack([robot, goal]))

            t_build = _time(build, args.repeats)
            t_raw = _time(raw, args.repeats)
            fallbacks = sum(
                w.status != "ok" and not w.status.startswith("gap-aware") for w in worlds
            )
            med, p99, base = np.median(t_build), np.percentile(t_build, 99), np.median(t_raw)
            print(
                f"{name:14s} {count:4d} {1e3 * med:10.2f} {1e3 * p99:8.2f} {1e3 * base:8.3f}"
                f" {med / base:7.1f}  {fallbacks}/{args.repeats} fallbacks"
            )


if __name__ == "__main__":
    main()
