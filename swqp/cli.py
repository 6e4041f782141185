"""The ``swqp`` command: run a scenario, compare modes, run campaigns, benchmark.

Subcommands (``swqp <command> --help`` explains every option)::

    swqp run wall --mode starworld            # one trial, readable summary
    swqp run cluttered:7 --json c7.json       # a generated instance, metrics also as JSON
    swqp compare                              # the six scenarios x modes table
    swqp campaign --n 100 --workers 2         # randomized families x methods
    swqp bench step -- --quick                # benchmarks/bench_step.py
    swqp compile                              # compile the kernels now (once per machine)

Exit status: 0 when the command ran to its end (whatever the trials' outcomes);
1 on a swqp error (unknown scenario, family or method, a file that cannot be
read or written, no display for the passive viewer, ...), with a one-line
message on stderr; 2 on malformed or out-of-range arguments; 130 when interrupted.

Outputs are checked before anything runs. Their folder must exist: swqp creates
no folder but the one ``swqp run --out DIR`` names (inside an existing one) and
its own defaults in the working directory (``out/``, ``campaign/``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import runpy
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from swqp.errors import ScenarioError, SwqpError
from swqp.output_paths import output_file, output_folder, write_text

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
        help=f"methods mode+ik, space- or comma-separated (default: all of {methods})",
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

    sub.add_parser(
        "compile",
        help="compile (or load) the numba kernels now, ahead of the first controller",
        description="Compile the compiled inner loops of the control step for this machine "
        "and cache them next to the modules (once per machine and swqp version; later runs "
        "load them in about a second). A Controller does the same when it is made; run this "
        "after installing so that no first run waits for the compiler.",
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


# -------------------------------------------------------------------- commands
def _load(name: str, timeout_s: float | None, rate_hz: float | None) -> object:
    """A shipped scenario, a file, or ``family:seed``; with the overrides applied."""
    from swqp.scenario import load_scenario, scenario_path  # noqa: PLC0415

    match = _INSTANCE.match(name)
    if match and not Path(name).exists():
        family, seed = match["family"], int(match["seed"])
        if family not in _families():
            raise ScenarioError(
                f"unknown family {family!r} in {name!r}; valid families: {', '.join(_families())}"
            )
        from swqp.campaign.generators import generate  # noqa: PLC0415

        scenario = generate(family, seed)
    else:
        try:
            path = scenario_path(name)
        except ScenarioError as exc:
            if os.path.lexists(name):  # a file that cannot be used, not a misspelt name
                raise
            raise ScenarioError(
                f"{exc}; or a generated instance 'family:seed' ({', '.join(_families())})"
            ) from exc
        scenario = load_scenario(path)
    if timeout_s is not None:
        scenario = scenario.with_(timeout_s=timeout_s)
    if rate_hz is not None:
        scenario = scenario.with_(control_rate_hz=rate_hz)
    return scenario


def _cmd_run(args: argparse.Namespace) -> int:
    from swqp.metrics import format_summary  # noqa: PLC0415
    from swqp.simulation import simulate  # noqa: PLC0415

    scenario = _load(args.scenario, args.timeout, args.rate)
    stem = f"{scenario.name}_{args.mode}_{args.ik}"
    # every output is checked before the trial: a bad path is reported now, not after it
    video = None
    metrics_files = []
    if args.viewer == "video" or args.out is not None:
        folder = output_folder(args.out or DEFAULT_RUN_FOLDER, "output folder")
        if args.viewer == "video":
            video = output_file(folder / f"{stem}.mp4", "video")
        if args.out is not None:
            metrics_files.append(output_file(folder / f"{stem}.json", "metrics file"))
    if args.json is not None:
        metrics_files.append(output_file(args.json, "metrics file"))
    result = simulate(scenario, mode=args.mode, viewer=args.viewer, ik=args.ik, video_path=video)
    print(format_summary(result))
    text = json.dumps(result.to_dict(), indent=2) + "\n"
    for path in metrics_files:
        write_text(path, text, "metrics file")
    if video is not None:
        print(f"{'video':<16}{video}")
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    from swqp.campaign.compare import PAPER_ORDER, compare_scenarios  # noqa: PLC0415

    names = args.scenarios or list(PAPER_ORDER)
    json_path = output_file(args.json, "metrics file") if args.json is not None else None
    markdown = output_file(args.markdown, "Markdown report") if args.markdown else None
    from swqp.reporting import Tee, write_markdown  # noqa: PLC0415

    table = Tee()
    results = compare_scenarios(
        names, modes=args.modes, ik=args.ik, timeout_s=args.timeout, stream=table
    )
    if markdown is not None:
        from swqp.metrics import COMPARISON_NOTES  # noqa: PLC0415

        title = f"Scenarios x modes, execution layer {args.ik}"
        write_markdown(markdown, title, table.getvalue(), COMPARISON_NOTES)
    if json_path is not None:
        text = json.dumps([r.to_dict() for r in results], indent=2) + "\n"
        write_text(json_path, text, "metrics file")
    return 0


def _check_names(kind: str, given: list[str], valid: Sequence[str]) -> None:
    bad = [g for g in given if g not in valid]
    if bad:
        raise SwqpError(f"unknown {kind} {bad}; valid {kind}: {', '.join(valid)}")


def _cmd_campaign(args: argparse.Namespace) -> int:
    from swqp.campaign.runner import load_rows, run_campaign  # noqa: PLC0415
    from swqp.campaign.stats import (  # noqa: PLC0415
        format_rejections,
        format_table,
        rejection_counts,
        summarize,
    )

    families = _names(args.families) if args.families else list(_families())
    methods = _names(args.methods) if args.methods else list(_methods())
    _check_names("families", families, _families())
    _check_names("methods", methods, _methods())
    out = args.out if args.out is not None else DEFAULT_CAMPAIGN_FILE
    if args.markdown is not None:
        output_file(args.markdown, "Markdown report")
    if args.figure is not None:
        from swqp.plots import figure_file  # noqa: PLC0415  (matplotlib: only when asked)

        figure_file(args.figure)

    if args.report:
        if not out.exists():
            raise SwqpError(f"{out} does not exist; nothing to report")
        rows = load_rows(out)
        print(f"{len(rows)} episodes in {out}")
    else:
        if args.out is None:
            output_folder(DEFAULT_CAMPAIGN_FILE.parent, "campaign folder")
        output_file(out, "campaign file")
        csv_path = output_file(args.csv or out.with_suffix(".csv"), "CSV export")
        try:
            result = run_campaign(
                out,
                families=families,
                n=args.n,
                methods=methods,
                seed_start=args.seed_start,
                workers=args.workers,
                timeout_s=args.timeout,
                resume=args.resume,
                retry_errors=args.retry_errors,
                backend=args.backend,
                address=args.address,
                csv_path=csv_path,
                progress=not args.no_progress,
            )
        except KeyboardInterrupt:
            print(
                f"\ninterrupted: the finished episodes are in {out}; rerun the same "
                "command to resume",
                file=sys.stderr,
            )
            return 130
        rows = result.rows
        per_episode = result.elapsed_s / result.ran if result.ran else float("nan")
        print(
            f"{len(rows)} episodes ({result.ran} run now, {result.skipped} already in the "
            f"file) in {result.elapsed_s:.1f} s wall ({per_episode:.2f} s per new episode); "
            f"rows: {result.path}, csv: {result.csv_path}"
        )
    summary = summarize(rows)
    table = format_table(summary)
    print(table)
    if args.figure is not None:
        from swqp.plots import plot_campaign  # noqa: PLC0415

        bars = [
            {
                "family": g.family,
                "method": g.method,
                "successes": g.successes,
                "n": g.episodes,
                "lo": g.success_low,
                "hi": g.success_high,
            }
            for g in summary
            if g.episodes > 0
        ]
        print(f"figure: {plot_campaign(bars, args.figure)}")
    rejections = format_rejections(rejection_counts(rows))
    print("\ngenerator rejections (once per family and seed)")
    print(rejections)
    if args.markdown is not None:
        from swqp.campaign.stats import TABLE_NOTES  # noqa: PLC0415
        from swqp.reporting import write_markdown  # noqa: PLC0415

        title = f"Campaign: {len(rows)} episodes of {out.name}"
        body = f"{table}\n\ngenerator rejections (once per family and seed)\n{rejections}"
        write_markdown(args.markdown, title, body, TABLE_NOTES)
    errors = [r for r in rows if r.get("status") != "ok"]
    if errors:
        print(
            f"\n{len(errors)} episode(s) raised; first: {errors[0]['family']} seed "
            f"{errors[0]['seed']} {errors[0]['method']}: {errors[0]['error']}"
        )
    return 0


def _cmd_bench(args: argparse.Namespace) -> int:
    scripts = sorted(BENCHMARK_DIR.glob("bench_*.py")) if BENCHMARK_DIR.is_dir() else []
    names = [p.stem.removeprefix("bench_") for p in scripts]
    if not scripts:
        print(
            f"no benchmarks found: they are not installed with the package; they live in "
            f"the repository's benchmarks/ directory (looked in {BENCHMARK_DIR})",
            file=sys.stderr,
        )
        return 1
    if args.name is None:
        print(f"benchmarks in {BENCHMARK_DIR}:")
        for name, path in zip(names, scripts, strict=True):
            print(f"  {name:<12} {path.name}   (swqp bench {name} -- --help)")
        return 0
    if args.name not in names:
        print(f"unknown benchmark {args.name!r}; valid: {', '.join(names)}", file=sys.stderr)
        return 1
    path = scripts[names.index(args.name)]
    extra = args.args[1:] if args.args[:1] == ["--"] else args.args
    saved = sys.argv
    sys.argv = [str(path), *extra]
    try:
        runpy.run_path(str(path), run_name="__main__")
    except SystemExit as exc:
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    finally:
        sys.argv = saved
    return 0


def _cmd_compile(args: argparse.Namespace) -> int:
    from swqp._compile import warm_up  # noqa: PLC0415

    start = time.perf_counter()
    warm_up()
    print(f"swqp: kernels ready ({time.perf_counter() - start:.1f} s)")
    return 0


_COMMANDS = {
    "run": _cmd_run,
    "compare": _cmd_compare,
    "campaign": _cmd_campaign,
    "bench": _cmd_bench,
    "compile": _cmd_compile,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``swqp`` console script; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        return _COMMANDS[args.command](args)
    except (SwqpError, OSError) as exc:  # OSError: a file problem no check foresaw
        print(f"error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":
    sys.exit(main())
