"""Median time of :func:`swqp.modulation.modulate` with 7 spheres in 3-D.

A measurement, not a test: run ``python benchmarks/bench_modulation.py``. The end
effector visits 2,000 random free points of a 0.8 m cube holding 7 inflated spheres,
so that 0 to several obstacles are within their cut-off, as along a real path.
``modulate`` takes a list of sets (packed into a :class:`swqp.sets.SetPack` on every
call, as a user's one-off call does) or a kept ``SetPack`` (as the controller passes
the star world's proxies): both are timed.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from swqp.geometry.sphere import Sphere
from swqp.modulation import ModulationParams, modulate
from swqp.reporting import markdown_output
from swqp.sets import SetPack
from swqp.workspace import WorkspaceBoundary


def _scene(rng: np.random.Generator) -> tuple[list[Sphere], np.ndarray, np.ndarray]:
    spheres = [Sphere(rng.uniform(0.2, 0.8, 3), rng.uniform(0.08, 0.16)) for _ in range(7)]
    points = []
    while len(points) < 2000:
        p = rng.uniform(0.0, 1.0, 3)
        if all(np.linalg.norm(p - s.center) > s.radius for s in spheres):
            points.append(p)
    return spheres, np.array(points), np.array([1.0, 1.0, 1.0])


def _median_us(fn, points: np.ndarray) -> float:
    times = np.empty(points.shape[0])
    for j, p in enumerate(points):
        t0 = time.perf_counter()
        fn(p)
        times[j] = time.perf_counter() - t0
    return float(np.median(times) * 1e6)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args(argv)
    with markdown_output(args.markdown, "modulate, 7 spheres"):
        _run()


def _run() -> None:
    rng = np.random.default_rng(0)
    spheres, points, goal = _scene(rng)
    boundary = WorkspaceBoundary([0.5, 0.5, 0.5], 0.9)
    far = [s.moved_to(s.center + 10.0) for s in spheres]
    for _ in range(200):  # warm-up
        modulate(points[0], goal, spheres)
    active = [
        int(
            (
                np.linalg.norm(p - np.array([s.center for s in spheres]), axis=1)
                / np.array([s.radius for s in spheres])
                < 5.0
            ).sum()
        )
        for p in points
    ]
    print(f"obstacles within cut-off per point: mean {np.mean(active):.2f}, max {max(active)}")
    for comb in ("directional", "matrix"):
        params = ModulationParams(combination=comb)
        us = _median_us(lambda p, params=params: modulate(p, goal, spheres, params), points)
        print(f"{comb:12s} 7 spheres:             median {us:6.1f} us")
        us = _median_us(
            lambda p, params=params: modulate(p, goal, spheres, params, boundary), points
        )
        print(f"{comb:12s} 7 spheres + boundary:  median {us:6.1f} us")
    pack = SetPack(spheres)
    us = _median_us(lambda p: modulate(p, goal, pack), points)
    print(f"{'directional':12s} 7 spheres, kept pack: median {us:6.1f} us")
    us = _median_us(lambda p: modulate(p, goal, far), points)
    print(f"{'all far':12s} 7 spheres (identity):  median {us:6.1f} us")
    baseline = np.ones(3)
    us = _median_us(lambda p: baseline - p, points)
    print(f"{'baseline':12s} one numpy subtraction: median {us:6.2f} us")


if __name__ == "__main__":
    main()
