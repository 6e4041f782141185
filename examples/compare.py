"""The paper's Table I, ours: all six scenarios in raw and star-world mode.

Usage::

    python examples/compare.py                    # all six, both modes
    python examples/compare.py --modes raw        # one mode
    python examples/compare.py --scenarios wall corridor --json out/compare.json

Columns: success, path length, straight distance, path ratio, time to goal
(simulated), mean and p99 star-world update time, median and p99 full control
step, min clearance of the link capsules to the uninflated obstacles, worst
joint-limit violation. The paper's numbers (single PyBullet runs) are in
DESIGN.md §5. Exit status 0 when every run completed, whatever the outcomes.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import swqp
from swqp.scenario import list_scenarios, load_scenario
from swqp.simulation import simulate

PAPER_ORDER = ("test", "overlap", "simple", "moderate", "corridor", "wall")


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=list(PAPER_ORDER), help="scenario names")
    parser.add_argument(
        "--modes", nargs="+", choices=("raw", "starworld"), default=["raw", "starworld"]
    )
    parser.add_argument("--ik", choices=("qp", "apf"), default="qp", help="execution layer")
    parser.add_argument("--json", type=Path, default=None, help="write all metrics here")
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    unknown = [s for s in args.scenarios if s not in list_scenarios()]
    if unknown:
        print(f"unknown scenario(s) {unknown}; valid: {list_scenarios()}", file=sys.stderr)
        return 1
    header = (
        f"{'scenario':<9} {'mode':<9} {'ok':<3} {'path m':>7} {'str. m':>7} {'ratio':>6} "
        f"{'t goal s':>8} {'SW mean/p99 ms':>15} {'step med/p99 ms':>16} "
        f"{'clear cm':>8} {'jl rad':>7}"
    )
    print(header)
    print("-" * len(header))
    rows = []
    for name in args.scenarios:
        scenario = load_scenario(name)
        for mode in args.modes:
            try:
                result = simulate(scenario, mode=mode, viewer="none", ik=args.ik)
            except swqp.SwqpError as exc:
                print(f"{name:<9} {mode:<9} error: {exc}", file=sys.stderr)
                return 1
            sw = result.timings.get("starworld")
            total = result.timings["total"]
            sw_text = f"{sw.mean * 1e3:6.2f}/{sw.p99 * 1e3:6.2f}" if mode == "starworld" else "---"
            t_goal = (
                f"{result.time_to_goal:8.2f}" if result.time_to_goal is not None else "     ---"
            )
            print(
                f"{name:<9} {mode:<9} {'yes' if result.success else 'no':<3} "
                f"{result.path_length:7.3f} {result.straight_distance:7.3f} "
                f"{result.path_ratio:6.2f} "
                f"{t_goal} {sw_text:>15} {total.median * 1e3:7.2f}/{total.p99 * 1e3:7.2f}  "
                f"{result.min_clearance * 100:8.1f} "
                f"{result.joint_limit_violation:7.0e}",
                flush=True,
            )
            rows.append(result.to_dict())
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(rows, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
