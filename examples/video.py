"""Record one scenario as an MP4 and a summary figure (default: ``wall`` in star-world mode).

Usage::

    python examples/video.py                          # out/wall.mp4 and out/wall.png
    python examples/video.py --scenario test --mode raw --timeout 10 --out out/test_raw
    python examples/video.py --fps 15 --width 320 --height 240   # quicker to render

Needs the extras ``video`` and ``plot`` (``pip install "swqp[video,plot]"``). Renders
offscreen: no display is needed (``MUJOCO_GL`` defaults to ``egl`` without one).

Exit status: 0 when the trial ran to its end, whatever its outcome; 2 on bad or
out-of-range arguments; 1 on any swqp error (missing extra, no OpenGL, unknown
or unreadable scenario, an output that cannot be written), with the message on
stderr. The folder of ``--out STEM`` must exist; only the default ``out/`` is
created, in the working directory.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import swqp
from swqp.cli import positive_float
from swqp.output_paths import output_file, output_folder
from swqp.plots import figure_file, plot_run
from swqp.scenario import list_scenarios, load_scenario
from swqp.simulation import simulate
from swqp.video import VideoOptions


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    """Command-line options."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument(
        "--scenario",
        default="wall",
        help=f"a name ({', '.join(list_scenarios())}) or a path to a .toml file",
    )
    parser.add_argument("--mode", choices=("raw", "starworld"), default="starworld")
    parser.add_argument("--timeout", type=positive_float, default=15.0, help="trial length, s")
    parser.add_argument(
        "--out",
        type=Path,
        default=None,
        help="output stem: writes STEM.mp4 and STEM.png (default out/<scenario>)",
    )
    parser.add_argument(
        "--fps", type=positive_float, default=30.0, help="frames per simulated second"
    )
    parser.add_argument("--width", type=int, default=640)
    parser.add_argument("--height", type=int, default=480)
    return parser.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Run the trial, write the video and the figure; return the process exit status."""
    args = parse_args(argv)
    try:
        scenario = load_scenario(args.scenario).with_(timeout_s=args.timeout)
        options = VideoOptions(width=args.width, height=args.height, fps=args.fps)
        if args.out is None:
            stem = output_folder(Path("out"), "output folder") / scenario.name
        else:
            stem = args.out
        # checked before the trial, so that a bad path is not found after it
        video = output_file(stem.with_suffix(".mp4"), "video")
        figure_path = figure_file(stem.with_suffix(".png"))
        result = simulate(
            scenario, mode=args.mode, viewer="video", video_path=video, video_options=options
        )
        figure = plot_run(result, figure_path, scenario=scenario)
    except swqp.SwqpError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    outcome = "success" if result.success else f"failure ({result.stop_reason})"
    print(
        f"{scenario.name} ({args.mode}): {outcome}, {result.sim_time:.2f} s simulated in "
        f"{result.wall_time:.1f} s (rendering included)\n"
        f"video   {video}\nfigure  {figure}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
