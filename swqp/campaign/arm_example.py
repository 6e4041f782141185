"""The command line of the arm examples (``examples/ur5.py``, ``examples/kinova.py``, ...).

One task (``--seed``), both controller modes, each simulated and checked on the
arm's real collision meshes (:func:`swqp.campaign.arms.run_arm_trial`); or, with
``--seeds N``, the closed-loop table of seeds 0..N-1 (:func:`run_arm_campaign`).

Exit status: 0 when the trials ran (whatever their outcome), 2 on bad arguments,
1 on an swqp error (message on stderr).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from swqp.campaign.arms import (
    ARM_TABLE_NOTES,
    MODES,
    ArmTrial,
    arm_scenario,
    format_arm_table,
    format_mesh_distance,
    run_arm_campaign,
    run_arm_trial,
    summarize_arm_trials,
    trial_rows,
)
from swqp.errors import SwqpError
from swqp.output_paths import output_file, write_text
from swqp.reporting import write_markdown


def parse_args(arm: str, argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options of the example of ``arm``."""
    parser = argparse.ArgumentParser(
        prog=f"examples/{arm}.py",
        description=f"The {arm} of example-robot-data among random spheres and boxes.",
    )
    parser.add_argument("--viewer", choices=("none", "video", "passive"), default="none",
                        help="none (default), video (MP4s, capsules shown) or passive")  # fmt: skip
    parser.add_argument("--seed", type=int, default=0, help="the task of one run (default 0)")
    parser.add_argument("--seeds", type=int, default=None,
                        help="run seeds 0..N-1 in both modes and print the table")  # fmt: skip
    parser.add_argument("--modes", nargs="+", choices=MODES, default=list(MODES))
    parser.add_argument("--workers", type=int, default=1, help="processes for --seeds")
    parser.add_argument("--out", type=Path, default=Path("out"), help="folder of videos, figures")
    parser.add_argument("--figure", action="store_true",
                        help="also write the figure of the capsules (swqp[plot])")  # fmt: skip
    parser.add_argument("--json", type=Path, default=None,
                        help="write the trials (JSON lines; its folder must exist)")  # fmt: skip
    parser.add_argument("--markdown", type=Path, default=None,
                        help="with --seeds: also write the table as a Markdown report")  # fmt: skip
    return parser.parse_args(argv)


def _describe(t: ArmTrial) -> str:
    reached = "never" if t.time_to_goal is None else f"{t.time_to_goal:.2f} s"
    return (
        f"{t.arm} seed {t.seed} ({t.mode}): {'success' if t.success else 'failure'}, "
        f"goal at {reached}, final error {100 * t.final_error:.1f} cm\n"
        f"  min clearance: meshes {format_mesh_distance(t.mesh_clearance)} (coal), "
        f"capsules {100 * t.capsule_clearance:.2f} cm; mesh self-distance "
        f"{format_mesh_distance(t.mesh_self_distance)}\n"
        f"  collisions: obstacle {t.mesh_collision}, self {t.self_collision}; "
        f"joint-limit violation {t.joint_limit_violation:.1e} rad; slack ticks {t.slack_ticks}"
    )


def main(arm: str, argv: list[str] | None = None) -> int:
    """Run the example of ``arm`` (a name of :data:`swqp.robots.library.ARMS`)."""
    args = parse_args(arm, argv)
    try:
        from swqp.robots.library import ARMS, example_arm  # noqa: PLC0415

        json_path = output_file(args.json, "trials file") if args.json is not None else None
        if args.markdown is not None:
            output_file(args.markdown, "Markdown report")
        if args.seeds is not None:
            trials = run_arm_campaign(arm, range(args.seeds), args.modes, workers=args.workers)
            table = format_arm_table(summarize_arm_trials(trials))
            print(table)
            if args.markdown is not None:
                title = f"{arm}: seeds 0-{args.seeds - 1} of the arm tasks"
                write_markdown(args.markdown, title, table, ARM_TABLE_NOTES, fenced=False)
        else:
            robot = example_arm(arm)
            if args.figure:
                from swqp.plots import plot_capsules  # noqa: PLC0415

                print(f"capsules: {plot_capsules(robot, args.out / f'{arm}_capsules.png')}")
            scenario = arm_scenario(robot, args.seed)
            trials = []
            for mode in args.modes:
                options: dict[str, object] = {"viewer": args.viewer}
                if args.viewer == "video":
                    from swqp.video import VideoOptions  # noqa: PLC0415

                    options["video_path"] = args.out / f"{scenario.name}_{mode}.mp4"
                    options["video_options"] = VideoOptions(show_capsules=True)
                trial = run_arm_trial(
                    robot, scenario, mode, args.seed, ARMS[arm].tool_length_m, **options
                )
                trials.append(trial)
                print(_describe(trial))
        if json_path is not None:
            text = "".join(json.dumps(row) + "\n" for row in trial_rows(trials))
            write_text(json_path, text, "trials file")
    except SwqpError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    return 0
