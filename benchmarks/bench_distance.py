"""Time :meth:`swqp.Obstacle.segment_distance` per shape against the golden-section path.

For each shape (ellipsoid, box, cylinder in 3-D; ellipse and rectangle in 2-D) and
1, 4 and 12 segments per call, the script times the shape's own ``segment_distance``
(derivative root search for Ellipsoid and Cylinder, closed form for Box) and, as the
baseline in the same process, the generic golden-section search it replaced, called
explicitly as ``Obstacle._segment_distance``. The segments are random, of link-capsule
length (0.1-0.3 m), from far outside to penetrating, like the controller's queries of
inflated obstacles. It prints the median and p99 in µs per call, the ratio of the
baseline median to the new median, and the largest amount by which the new distance
exceeds the golden one (rounding, ~1e-15 m: the new search is exact to 1e-12 m, the
golden one to ~1e-8 of the segment length).

Run::

    python benchmarks/bench_distance.py [--calls 300] [--counts 1 4 12]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.spatial.transform import Rotation

from swqp import Box, Cylinder, Ellipsoid, Obstacle


def _shapes() -> list[tuple[str, Obstacle]]:
    rot = Rotation.from_euler("xyz", [0.3, -0.5, 0.8]).as_matrix()
    c, s = np.cos(0.4), np.sin(0.4)
    rot2 = np.array([[c, -s], [s, c]])
    return [
        ("ellipsoid 3-D", Ellipsoid([0.5, 0.1, 0.4], [0.25, 0.12, 0.18], rot)),
        ("box 3-D", Box([0.5, 0.1, 0.4], [0.2, 0.1, 0.15], rot)),
        ("cylinder 3-D", Cylinder([0.5, 0.1, 0.4], 0.12, 0.2, rot)),
        ("ellipse 2-D", Ellipsoid([0.5, 0.1], [0.25, 0.12], rot2)),
        ("rectangle 2-D", Box([0.5, 0.1], [0.2, 0.1], rot2)),
    ]


def _segments(
    shape: Obstacle, count: int, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    n = shape.dim
    p0 = shape.center + rng.uniform(-1.5, 1.5, (count, n)) * shape.bounding_radius
    d = rng.normal(size=(count, n))
    d *= rng.uniform(0.1, 0.3, (count, 1)) / np.linalg.norm(d, axis=1, keepdims=True)
    return p0, p0 + d


def _time(fn, queries: list[tuple[np.ndarray, np.ndarray]]) -> np.ndarray:
    out = np.empty(len(queries))
    for k, (p0, p1) in enumerate(queries):
        t0 = time.perf_counter()
        fn(p0, p1)
        out[k] = time.perf_counter() - t0
    return out * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=300, help="queries per shape and count")
    parser.add_argument("--counts", type=int, nargs="+", default=[1, 4, 12])
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    print(
        f"{'shape':14s} {'m':>3s}  {'new med':>8s} {'new p99':>8s}  {'gold med':>8s}"
        f" {'gold p99':>8s}  {'ratio':>6s}  {'max(new-gold) m':>15s}"
    )
    for name, shape in _shapes():
        for m in args.counts:
            queries = [_segments(shape, m, rng) for _ in range(args.calls)]
            # validated arrays, as segment_distance passes them on
            new = _time(shape._segment_distance, queries)
            gold = _time(lambda a, b, s=shape: Obstacle._segment_distance(s, a, b), queries)
            excess = max(
                float(
                    np.max(
                        shape._segment_distance(a, b).distance
                        - Obstacle._segment_distance(shape, a, b).distance
                    )
                )
                for a, b in queries
            )
            med, base = np.median(new), np.median(gold)
            print(
                f"{name:14s} {m:3d}  {med:8.1f} {np.percentile(new, 99):8.1f}  {base:8.1f}"
                f" {np.percentile(gold, 99):8.1f}  {base / med:6.1f}  {excess:15.1e}"
            )


if __name__ == "__main__":
    main()
