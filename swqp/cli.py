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
import os
import runpy
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from swqp.cli_parser import (  # noqa: F401  (positive_float: the examples' parsers)
    _INSTANCE,
    BENCHMARK_DIR,
    DEFAULT_CAMPAIGN_FILE,
    DEFAULT_RUN_FOLDER,
    _families,
    _methods,
    _names,
    build_parser,
    positive_float,
)
from swqp.errors import ScenarioError, SwqpError
from swqp.output_paths import output_file, output_folder, write_text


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
        format_failures,
        format_guide,
        format_orientations,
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
    sections = [
        ("failures (local_minimum: stagnation reported; timeout: still moving)",
         format_failures(rows)),
        ("pose goals (success: position and orientation within the scenario's tolerances)",
         format_orientations(rows)),
        ("global guide (plan time: IK, planning and smoothing)", format_guide(rows)),
        ("generator rejections (once per family and seed)",
         format_rejections(rejection_counts(rows))),
    ]  # fmt: skip
    sections = [(heading, text) for heading, text in sections
                if text not in ("no pose goals", "no guided episodes")]  # fmt: skip
    body = "\n\n".join([table, *(f"{heading}\n{text}" for heading, text in sections)])
    print(body[len(table) :])
    if args.markdown is not None:
        from swqp.campaign.stats import TABLE_NOTES  # noqa: PLC0415
        from swqp.reporting import write_markdown  # noqa: PLC0415

        title = f"Campaign: {len(rows)} episodes of {out.name}"
        versions = sorted({str(r.get("swqp_version", "unknown")) for r in rows})
        notes = f"Episodes run by swqp {', '.join(versions)}. {TABLE_NOTES}"
        write_markdown(args.markdown, title, body, notes)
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
    warm_up(args.jobs or min(2, os.cpu_count() or 1))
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
