"""The ``swqp`` command's arguments: the parser of every subcommand and its checks.

:func:`build_parser` is used by :mod:`swqp.cli`; ``positive_float`` and the other
checks also serve the examples' own parsers.
"""

from __future__ import annotations

import argparse
import math
import re
from collections.abc import Sequence
from pathlib import Path

#: where ``swqp bench`` looks for ``bench_*.py`` (the repository's benchmarks/)
BENCHMARK_DIR = Path(__file__).resolve().parents[1] / "benchmarks"
#: ``family:seed`` names a generated instance in ``swqp run``
_INSTANCE = re.compile(r"^(?P<family>[A-Za-z_][\w-]*):(?P<seed>\d+)$")
#: the video folder of ``swqp run --viewer video`` without ``--out``
DEFAULT_RUN_FOLDER = Path("out")
#: the episode file of ``swqp campaign`` without ``--out``
DEFAULT_CAMPAIGN_FILE = Path("campaign") / "results.jsonl"


def _families() -> tuple[str, ...]:
    from swqp.campaign.generators import FAMILIES  # noqa: PLC0415  (lazy: fast --help)

    return FAMILIES


def _methods() -> tuple[str, ...]:
    from swqp.campaign.episodes import METHODS  # noqa: PLC0415

    return METHODS


def _names(values: Sequence[str]) -> list[str]:
    """``["a,b", "c"]`` -> ``["a", "b", "c"]``: lists may be comma- or space-separated."""
    return [v for value in values for v in value.split(",") if v]


# ------------------------------------------------------------ argument types
def positive_float(text: str) -> float:
    """argparse type of rates and durations: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(value) or value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _integer(text: str, minimum: int) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < minimum:
        raise argparse.ArgumentTypeError(f"must be >= {minimum}, got {value}")
    return value


def positive_int(text: str) -> int:
    """argparse type of counts that cannot be zero (workers): an integer >= 1."""
    return _integer(text, 1)


def non_negative_int(text: str) -> int:
    """argparse type of seeds and seed counts: an integer >= 0."""
    return _integer(text, 0)


# ---------------------------------------------------------------------- parser
def build_parser() -> argparse.ArgumentParser:
    """The argument parser of every subcommand."""
    from swqp.scenario import list_scenarios  # noqa: PLC0415

    parser = argparse.ArgumentParser(
        prog="swqp",
        description="Reactive collision-free motion of a Franka Panda among overlapping and "
        "moving obstacles (star world + modulation + QP), simulated in MuJoCo.",
        epilog="Run 'swqp <command> --help' for the options of a command.",
    )
    sub = parser.add_subparsers(dest="command", metavar="<command>", required=True)
    scenarios = ", ".join(list_scenarios())
    families = ", ".join(_families())
    methods = ", ".join(_methods())

    run = sub.add_parser(
        "run",
        help="simulate one scenario and print its metrics",
        description="Simulate one scenario in closed loop and print a summary of its metrics.",
    )
    run.add_argument(
        "scenario",
        help=f"a shipped scenario ({scenarios}), a path to a .toml file, or a generated "
        f"instance 'family:seed' (families: {families}), e.g. cluttered:7",
    )
    run.add_argument(
        "--mode",
        choices=("raw", "starworld"),
        default="starworld",
        help="controller mode: starworld (reshape the obstacles, default) or raw "
        "(modulate around each inflated obstacle, the paper's baseline)",
    )
    run.add_argument(
        "--ik",
        choices=("qp", "apf"),
        default="qp",
        help="execution layer: qp (whole-body QP with hard constraints, default) or apf "
        "(the paper's IK + null-space APF)",
    )
    run.add_argument(
        "--viewer",
        choices=("none", "passive", "video"),
        default="none",
        help="none (headless, default), passive (MuJoCo viewer in real time; needs a "
        "display) or video (an MP4 under --out, rendered offscreen, its path printed; "
        "needs swqp[video])",
    )
    run.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="DIR",
        help="folder for the video (--viewer video; default ./out) and a metrics file "
        "<scenario>_<mode>_<ik>.json (only when given); created if missing, inside an "
        "existing folder",
    )
    run.add_argument(
        "--timeout",
        type=positive_float,
        default=None,
        metavar="S",
        help="trial length, s (default: the scenario's, 60 s for the shipped ones)",
    )
    run.add_argument(
        "--rate",
        type=positive_float,
        default=None,
        metavar="HZ",
        help="controller rate, Hz, at most the physics rate of 1000 Hz (default: the "
        "scenario's, else 100 Hz)",
    )
    run.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the metrics as JSON to this file (its folder must exist)",
    )

    compare = sub.add_parser(
        "compare",
        help="the scenarios x modes table (the paper's Table I)",
        description="Simulate each scenario in each mode once and print one table row per "
        "run: success, path length, straight distance, path ratio, time to goal, star-world "
        "update time (mean/p99), control step time (median/p99), min clearance, worst "
        "joint-limit violation.",
    )
    compare.add_argument(
        "--scenarios",
        nargs="+",
        default=None,
        metavar="NAME",
        help="scenario names or .toml paths (default: the six paper scenarios in the "
        f"paper's order; shipped: {scenarios})",
    )
    compare.add_argument(
        "--modes",
        nargs="+",
        choices=("raw", "starworld"),
        default=["raw", "starworld"],
        help="controller modes (default: both)",
    )
    compare.add_argument(
        "--ik", choices=("qp", "apf"), default="qp", help="execution layer (default qp)"
    )
    compare.add_argument(
        "--timeout",
        type=positive_float,
        default=None,
        metavar="S",
        help="trial length override, s (default: each scenario's)",
    )
    compare.add_argument(
        "--json",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write all metrics here (its folder must exist)",
    )
    compare.add_argument(
        "--markdown",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the table as Markdown with the date, machine, command and commit "
        "(its folder must exist), e.g. docs/results/scenarios.md",
    )

    camp = sub.add_parser(
        "campaign",
        help="randomized families x seeds x methods, in parallel, resumable",
        description="Run N seeds of each randomized scenario family with each method (the "
        "same seeds for every method), in parallel, appending one JSON line per episode to "
        "--out as it finishes (a crash loses nothing already written; rerunning with the "
        "same --out resumes), then export a CSV and print per family and method: success "
        "rate with its Wilson 95% interval, collision rate, joint-limit violations, median "
        "and p90 path ratio, median time to goal, median/p99 control step time.",
    )
    camp.add_argument(
        "--n", type=non_negative_int, default=10, help="seeds per family (default 10)"
    )
    camp.add_argument(
        "--seed-start",
        type=non_negative_int,
        default=0,
        metavar="S",
        help="first seed; seeds are S, ..., S + N - 1 (default 0)",
    )
    camp.add_argument(
        "--families",
        nargs="+",
        default=None,
        metavar="FAMILY",
        help=f"families, space- or comma-separated (default: all of {families})",
    )
    camp.add_argument(
        "--methods",
        nargs="+",
        default=None,
        metavar="METHOD",
        help=f"methods mode+ik or a peer, space- or comma-separated (default: all of {methods})",
    )
    camp.add_argument(
        "--out",
        type=Path,
        default=None,
        metavar="FILE",
        help=f"JSON-lines file of episodes, its folder must exist (default "
        f"{DEFAULT_CAMPAIGN_FILE}, its folder created in the working directory)",
    )
    camp.add_argument(
        "--csv",
        type=Path,
        default=None,
        metavar="FILE",
        help="CSV export (default: --out with suffix .csv), rewritten at the end",
    )
    camp.add_argument(
        "--workers",
        type=positive_int,
        default=None,
        help="worker processes (default: every core); 1 runs in this process",
    )
    camp.add_argument(
        "--timeout",
        type=positive_float,
        default=None,
        metavar="S",
        help="trial length override, s (default: each family's, 60 s); a file is only "
        "resumed with the timeout it was written with",
    )
    camp.add_argument(
        "--resume",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="skip the episodes already in --out (default); --no-resume moves an existing "
        "file to FILE.bak and starts afresh",
    )
    camp.add_argument(
        "--retry-errors",
        action="store_true",
        help="when resuming, run again the episodes that were recorded as errors",
    )
    camp.add_argument(
        "--backend",
        choices=("local", "ray"),
        default="local",
        help="local process pool (default) or a Ray cluster (needs swqp[cluster])",
    )
    camp.add_argument(
        "--address",
        default=None,
        help="Ray cluster address (e.g. auto, ray://head:10001); default: start a local Ray",
    )
    camp.add_argument(
        "--report",
        action="store_true",
        help="run nothing: print the summary of every episode already in --out",
    )
    camp.add_argument("--no-progress", action="store_true", help="no progress line on stderr")
    camp.add_argument(
        "--figure",
        type=Path,
        default=None,
        help="also write the success rates with Wilson 95%% intervals per family and "
        "method to this image (needs matplotlib: swqp[plot])",
    )
    camp.add_argument(
        "--markdown",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the table as Markdown with the date, machine, command and commit "
        "(its folder must exist), e.g. docs/results/campaign.md",
    )

    comp = sub.add_parser(
        "compile",
        help="compile (or load) the numba kernels now, ahead of the first controller",
        description="Compile the compiled inner loops of the control step for this machine "
        "and cache them next to the modules (once per machine and swqp version; later runs "
        "load them in about a second). A Controller does the same when it is made; run this "
        "after installing so that no first run waits for the compiler.",
    )
    comp.add_argument(
        "--jobs",
        type=positive_int,
        default=None,
        help="processes that compile (default: 2, or 1 on a 1-core machine): with 2, the star "
        "world's kernels compile in a second process",
    )

    bench = sub.add_parser(
        "bench",
        help="run a benchmark script from the repository's benchmarks/",
        description=f"Run benchmarks/bench_<name>.py ({BENCHMARK_DIR}) in this process. "
        "Arguments after the name are passed to the script (use '--' before options, "
        "e.g. 'swqp bench step -- --quick'). Without a name, list the benchmarks.",
    )
    bench.add_argument(
        "name", nargs="?", default=None, help="benchmark name, e.g. step or starworld"
    )
    bench.add_argument("args", nargs=argparse.REMAINDER, help="arguments for the benchmark script")
    return parser
