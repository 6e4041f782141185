"""Print how much volume the fitted capsules add, link by link, for arms of example-robot-data.

Usage::

    python examples/capsule_fits.py                  # UR5, Kinova, xArm 7, Panda
    python examples/capsule_fits.py ur5 --figure     # and out/ur5_capsules.png

"Shape" is the volume of the link's collision elements: exact for boxes, cylinders
and spheres, the convex hull's for a mesh (meshes need not be closed); "capsules" is
the sum of the capsules' volumes (an upper bound of their union's when a link has
several). The Panda's URDF writes its collision shapes as capsules: nothing added.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from swqp.robots.library import ARMS, example_arm


def link_table(robot: object) -> list[str]:
    """Markdown rows: link, elements, capsules, shape and capsule volume (cm^3), added."""
    rows = []
    links: dict[str, list] = {}
    for fit in robot.geometry_fits:  # type: ignore[attr-defined]
        links.setdefault(fit.link, []).append(fit)
    total_shape = total_caps = 0.0
    for link, fits in links.items():
        shape = sum(f.shape_volume for f in fits)
        caps = sum(f.capsule_volume for f in fits)
        kinds = "+".join(sorted({f.kind for f in fits}))
        total_shape += shape
        total_caps += caps
        rows.append(
            f"| {link} | {kinds} | {sum(f.capsules for f in fits)} | {shape * 1e6:.1f} "
            f"| {caps * 1e6:.1f} | {100 * (caps / shape - 1):+.0f} % |"
        )
    rows.append(
        f"| **all** | | {len(robot.capsules)} | {total_shape * 1e6:.1f} "  # type: ignore[attr-defined]
        f"| {total_caps * 1e6:.1f} | {100 * (total_caps / total_shape - 1):+.0f} % |"
    )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("arms", nargs="*", default=["ur5", "kinova", "xarm7", "panda"],
                        help=f"arms among {sorted(ARMS)}")  # fmt: skip
    parser.add_argument("--figure", action="store_true", help="write out/<arm>_capsules.png")
    args = parser.parse_args(argv)
    for name in args.arms:
        robot = example_arm(name)
        print(f"\n{name}\n")
        print("| link | shape | capsules | shape cm^3 | capsules cm^3 | added |")
        print("|---|---|---|---|---|---|")
        print("\n".join(link_table(robot)))
        if args.figure:
            from swqp.plots import plot_capsules  # noqa: PLC0415

            print(f"\nfigure: {plot_capsules(robot, Path('out') / f'{name}_capsules.png')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
