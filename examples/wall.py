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
not); 2 on bad or out-of-range arguments; 1 on any swqp error (unknown or
unreadable scenario, a --json path that cannot be written, a rate above the
physics rate, no display for the passive viewer, ...), with the message on stderr.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import swqp
from swqp.cli import positive_float
from swqp.metrics import format_summary
from swqp.output_paths import output_file, write_text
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
    parser.add_argument("--timeout", type=positive_float, default=None, help="trial length, s")
    parser.add_argument(
        "--rate", type=positive_float, default=None, help="controller rate, Hz (at most 1000)"
    )
    parser.add_argument(
        "--json",
        type=Path,
        default=None,
        help="write the metrics to this file (its folder must exist)",
    )
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the trial; return the process exit status."""
    args = parse_args(argv)
    try:
        scenario = load_scenario(args.scenario)
        if args.timeout is not None:
            scenario = scenario.with_(timeout_s=args.timeout)
        rate_hz = args.rate if args.rate is not None else scenario.control_rate_hz or 100.0
        config = scenario.controller_config(control_rate_hz=rate_hz)
        # checked before the trial, so that a bad path is not found after it
        json_path = output_file(args.json, "metrics file") if args.json is not None else None
        result = simulate(scenario, mode=args.mode, viewer=args.viewer, config=config)
        print(format_summary(result))
        if json_path is not None:
            write_text(json_path, json.dumps(result.to_dict(), indent=2) + "\n", "metrics file")
    except swqp.SwqpError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
