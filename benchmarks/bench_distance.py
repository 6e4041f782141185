"""Time swqp's link-to-obstacle distances against coal's on the same pairs.

A measurement, not a test: run ``python benchmarks/bench_distance.py``. For each shape
(sphere, box, cylinder, capsule, ellipsoid; rotated, of link-cell sizes) and 10 random
link capsules (radius 5 cm, 10-30 cm long, from far outside to touching), it times

* ``swqp``: one ``Obstacle.segment_distance(p0, p1)`` call for the 10 capsule axes (input
  checks, then the compiled shape table; the surface distance is that minus the
  capsule radius);
* ``swqp table``: the controller's call, ``ShapeTable.capsule_pairs`` of the 10
  capsules against the shape's table row (no input checks);
* ``coal``: ``coal.distance`` of each (capsule, shape) pair, in a Python loop, as a
  caller of coal would make it (the baseline);

and prints the median and p99 in µs per pair, the ratio of coal's median to swqp's,
and the largest difference of the two distances (coal's GJK/EPA tolerance).
"""

from __future__ import annotations

import argparse
import time

import coal
import numpy as np
from scipy.spatial.transform import Rotation

from swqp import Box, Capsule, Cylinder, Ellipsoid, Obstacle, Sphere
from swqp.reporting import markdown_output

CAPSULES = 10
RADIUS_M = 0.05


def _shapes() -> list[tuple[str, Obstacle, coal.CollisionGeometry]]:
    rot = Rotation.from_euler("xyz", [0.3, -0.5, 0.8]).as_matrix()
    c = np.array([0.5, 0.1, 0.4])
    return [
        ("sphere", Sphere(c, 0.15), coal.Sphere(0.15)),
        ("box", Box(c, [0.2, 0.1, 0.15], rot), coal.Box(0.4, 0.2, 0.3)),
        ("cylinder", Cylinder(c, 0.12, 0.2, rot), coal.Cylinder(0.12, 0.4)),
        ("capsule", Capsule(c, 0.08, 0.2, rot), coal.Capsule(0.08, 0.4)),
        ("ellipsoid", Ellipsoid(c, [0.25, 0.12, 0.18], rot), coal.Ellipsoid(0.25, 0.12, 0.18)),
    ]


def _transform(rotation: np.ndarray, translation: np.ndarray) -> coal.Transform3s:
    t = coal.Transform3s()
    t.setRotation(np.asarray(rotation, dtype=float))
    t.setTranslation(np.asarray(translation, dtype=float))
    return t


def _capsule_pose(p0: np.ndarray, p1: np.ndarray) -> tuple[coal.Capsule, coal.Transform3s]:
    """coal's capsule (axis z, centred) on the segment p0-p1."""
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    z = axis / length
    helper = np.eye(3)[int(np.argmin(np.abs(z)))]
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    rotation = np.column_stack([x, np.cross(z, x), z])
    return coal.Capsule(RADIUS_M, length), _transform(rotation, 0.5 * (p0 + p1))


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=300, help="timed calls per shape")
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args(argv)
    with markdown_output(args.markdown, "Capsule-to-shape distances: swqp against coal"):
        return _run(args)


def _run(args: argparse.Namespace) -> None:
    rng = np.random.default_rng(7)
    print(
        f"{'shape':<10} {'swqp med':>9} {'swqp p99':>9} {'table med':>9} {'coal med':>9} "
        f"{'coal p99':>9} {'coal/swqp':>9} {'coal/table':>10} {'max |diff| m':>12}"
    )
    request = coal.DistanceRequest()
    for name, obstacle, geom in _shapes():
        pose = _transform(obstacle.rotation if hasattr(obstacle, "rotation") else np.eye(3),
                          obstacle.center)  # fmt: skip
        swqp_t, table_t, coal_t, worst = [], [], [], 0.0
        table = obstacle._table
        radii = np.full(CAPSULES, RADIUS_M)
        for _ in range(args.calls):
            u = rng.normal(size=(CAPSULES, 3))
            u /= np.linalg.norm(u, axis=1, keepdims=True)
            p0 = obstacle.center + u * rng.uniform(0.2, 0.6, (CAPSULES, 1))
            d = rng.normal(size=(CAPSULES, 3))
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            p1 = p0 + d * rng.uniform(0.1, 0.3, (CAPSULES, 1))
            t0 = time.perf_counter()
            ours = obstacle.segment_distance(p0, p1).distance - RADIUS_M
            swqp_t.append((time.perf_counter() - t0) / CAPSULES)
            t0 = time.perf_counter()
            table.capsule_pairs(p0, p1, radii, np.inf)
            table_t.append((time.perf_counter() - t0) / CAPSULES)
            capsules = [_capsule_pose(a, b) for a, b in zip(p0, p1, strict=True)]
            t0 = time.perf_counter()
            theirs = []
            for cap, tf in capsules:
                result = coal.DistanceResult()
                theirs.append(coal.distance(cap, tf, geom, pose, request, result))
            coal_t.append((time.perf_counter() - t0) / CAPSULES)
            apart = (ours > 1e-3) & (np.array(theirs) > 1e-3)  # coal's distance is 0 inside
            worst = max(worst, float(np.abs(ours - theirs)[apart].max(initial=0.0)))
        s, c = np.array(swqp_t) * 1e6, np.array(coal_t) * 1e6
        tb = np.array(table_t) * 1e6
        print(
            f"{name:<10} {np.median(s):>9.2f} {np.percentile(s, 99):>9.2f} "
            f"{np.median(tb):>9.2f} {np.median(c):>9.2f} {np.percentile(c, 99):>9.2f} "
            f"{np.median(c) / np.median(s):>9.1f} {np.median(c) / np.median(tb):>10.1f} "
            f"{worst:>12.1e}"
        )
    print("µs per (capsule, shape) pair; coal/swqp, coal/table = ratios of the medians.")


if __name__ == "__main__":
    main()
