"""Run one scenario (default: the paper's three-sphere ``wall``) and print its metrics.

Usage::

    python examples/wall.py                         # star-world mode, no viewer
    python examples/wall.py --mode raw              # the paper's unreshaped baseline
    python examples/wall.py --viewer passive        # MuJoCo viewer (needs a display)
    python examples/wall.py --scenario corridor --timeout 30 --json out.json

Defaults: ``--mode starworld`` (the system this package is about; ``raw`` is the
baseline), ``--viewer none`` (safe in scripts and on headless machines: the
passive viewer needs a display and runs in real time).

Exit status: 0 when the trial ran to its end, whatever its outcome (success or
not); 2 on bad arguments; 1 on any swqp error (unknown scenario, no display for
the passive viewer, ...), with the message on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import swqp
from swqp.scenario import list_scenarios, load_scenario
from swqp.simulation import simulate


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--mode",
        choices=("raw", "starworld"),
        default="starworld",
        help="controller mode: starworld (reshape, default) or raw (paper's baseline)",
    )
    parser.add_argument(
        "--viewer",
        choices=("none", "passive"),
        default="none",
        help="none (default, headless) or passive (MuJoCo viewer in real time; needs a display)",
    )
    parser.add_argument(
        "--scenario",
        default="wall",
        help=f"a name ({', '.join(list_scenarios())}) or a path to a .toml file",
    )
    parser.add_argument("--timeout", type=float, default=None, help="trial length, s")
    parser.add_argument("--rate", type=float, default=None, help="controller rate, Hz")
    parser.add_argument("--json", type=Path, default=None, help="write the metrics to this file")
    return parser.parse_args(argv)


def _ms(timing: swqp.metrics.StageTiming) -> str:
    return f"median {timing.median * 1e3:7.3f} ms   p99 {timing.p99 * 1e3:7.3f} ms"


def summary(result: swqp.SimResult) -> str:
    """A readable multi-line summary of a trial."""
    reached = "never" if result.time_to_goal is None else f"{result.time_to_goal:.2f} s"
    lines = [
        f"scenario        {result.scenario} ({result.mode})",
        f"success         {'yes' if result.success else 'no'} ({result.stop_reason}, "
        f"final error {result.final_error * 100:.1f} cm)",
        f"time to goal    {reached}   (simulated {result.sim_time:.2f} s, "
        f"real-time factor {result.real_time_factor:.1f})",
        f"path            {result.path_length:.3f} m, straight {result.straight_distance:.3f} m, "
        f"ratio {result.path_ratio:.2f}",
        f"min clearance   {result.min_clearance * 100:.1f} cm "
        "(link capsules vs uninflated obstacles)",
        f"joint limits    worst violation {result.joint_limit_violation:.2e} rad",
        f"statuses        {', '.join(f'{k}: {v}' for k, v in sorted(result.statuses.items()))}",
        "step timings",
    ]
    lines += [f"  {stage:<12}  {_ms(timing)}" for stage, timing in result.timings.items()]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    """Run the trial; return the process exit status."""
    args = parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.timeout is not None:
            scenario = scenario.with_(timeout_s=args.timeout)
        config = swqp.ControllerConfig(
            margin_m=scenario.margin_m,
            goal_tolerance_m=scenario.success_tol_m,
            control_rate_hz=args.rate or scenario.control_rate_hz or 100.0,
        )
        result = simulate(scenario, mode=args.mode, viewer=args.viewer, config=config)
    except swqp.SwqpError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(summary(result))
    if args.json is not None:
        args.json.write_text(json.dumps(result.to_dict(), indent=2) + "\n", encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
