"""Time of one control tick with the global guide on, against the same tick without it.

A measurement, not a test: run ``python benchmarks/bench_guide.py`` (``--help`` for the
flags); it needs the extra ``swqp[guide]``. Everything runs in one process: per scene of
the work-cell families (:mod:`swqp.campaign.workcell_families`), two star-world
controllers, ``ControllerConfig(guide="ompl")`` and the default, step at the same state
at every tick, in an order that rotates, so machine noise hits both alike, each with its
own obstacle objects (generated twice from the seed). The rollout
follows the guided command (``q <- q + qdot dt`` at 100 Hz) and never waits for a plan:
the planner works in its process while the ticks are timed, as on a robot.

Printed: per method the tick's median and p99 in µs and their ratio to the tick without
the guide (all runs pooled), the ticks timed while a plan was in flight, the plans and
their wall time, each run's p99 ratio; then the issue's target line (p99 within 10 %, over
the pooled ticks).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from swqp.campaign.generators import generate
from swqp.controller import Controller
from swqp.reporting import markdown_output
from swqp.robots import Panda

FAMILIES = ("table", "shelf", "cage", "cell", "shelf_sweep")
DT_S = 0.01
#: the issue's target: the tick's p99 with the guide within this of the tick without
TARGET_P99_RATIO = 1.10


def rollout(family: str, seed: int, ticks: int, robot: Panda) -> dict[str, list[float]]:
    """Per method the tick times, s, of one scene's rollout, and the in-flight ticks."""
    scenario = generate(family, seed)
    config = scenario.controller_config()
    controllers = {
        "guide off": Controller(robot, config=config),
        "guide on": Controller(robot, config=config.with_(guide="ompl")),
    }
    # each its own obstacle objects, as on a robot (what one computes of an obstacle and
    # keeps on it is not there for free for the other)
    scenes = {name: generate(family, seed) for name in controllers}
    guided = controllers["guide on"]
    q = np.asarray(scenario.start_q, dtype=float)
    times: dict[str, list[float]] = {name: [] for name in (*controllers, "in flight")}
    first = (FAMILIES.index(family) + seed) % 2  # who goes first alternates by scene
    order = list(controllers)[:: 1 - 2 * first]
    pose = {"orientation": scenario.goal_rotation}
    for k in range(ticks):
        order = order[1:] + order[:1]
        qdot = None
        for name in order:
            controller = controllers[name]
            obstacles = scenes[name].obstacles_at(k * DT_S)
            pending = controller.guide is not None and controller.guide.pending
            start = time.perf_counter()
            cmd = controller.step(q, scenario.goal, obstacles, DT_S, **pose)
            times[name].append(time.perf_counter() - start)
            if pending:
                times["in flight"].append(times[name][-1])
            if controller is guided:
                qdot = cmd.qdot
        q = np.clip(q + qdot * DT_S, robot.q_min, robot.q_max)
    times["plans"] = list(guided.guide.plan_times)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=3, help="seeds per family (default 3)")
    parser.add_argument("--ticks", type=int, default=400, help="ticks per scene (default 400)")
    parser.add_argument(
        "--repeats", type=int, default=1,
        help="run every scene this many times (default 1): the table pools them, each run's "
        "p99 ratio is listed (a guided rollout differs from run to run with the plans' timing)",
    )  # fmt: skip
    parser.add_argument("--markdown", help="also write the table as Markdown to this file")
    args = parser.parse_args()
    robot = Panda()
    merged: dict[str, list[float]] = {}
    run_ratios = []
    for _ in range(args.repeats):
        run: dict[str, list[float]] = {}
        for family in FAMILIES:
            for seed in range(args.scenes):
                for name, values in rollout(family, seed, args.ticks, robot).items():
                    run.setdefault(name, []).extend(values)
        run_ratios.append(np.percentile(run["guide on"], 99) / np.percentile(run["guide off"], 99))
        for name, values in run.items():
            merged.setdefault(name, []).extend(values)
    base = np.array(merged["guide off"]) * 1e6
    rows = []
    for name in ("guide off", "guide on"):
        t = np.array(merged[name]) * 1e6
        rows.append(
            f"| {name} | {np.median(t):.0f} | {np.percentile(t, 99):.0f} | "
            f"{np.median(t) / np.median(base):.2f} | "
            f"{np.percentile(t, 99) / np.percentile(base, 99):.2f} |"
        )
    flight = np.array(merged["in flight"]) * 1e6
    plans = np.array(merged["plans"])
    ratio = np.percentile(np.array(merged["guide on"]), 99) / np.percentile(
        np.array(merged["guide off"]), 99
    )
    lines = [
        f"{len(FAMILIES)} families x {args.scenes} scenes x {args.ticks} ticks x "
        f"{args.repeats} runs, star world",
        "",
        "| method | median µs | p99 µs | median ratio | p99 ratio |",
        "|---|---|---|---|---|",
        *rows,
        "",
        f"ticks while a plan was in flight: {flight.size}, median {np.median(flight):.0f} µs, "
        f"p99 {np.percentile(flight, 99):.0f} µs"
        if flight.size
        else "no tick while planning",
        f"plans: {plans.size}, wall time median {np.median(plans):.2f} s, "
        f"p95 {np.percentile(plans, 95):.2f} s"
        if plans.size
        else "no plan answered",
        f"p99 ratio of each run: {', '.join(f'{r:.2f}' for r in run_ratios)} "
        f"(median {np.median(run_ratios):.2f})",
        f"target: p99 with the guide <= {TARGET_P99_RATIO:.2f} x without: "
        f"{'met' if ratio <= TARGET_P99_RATIO else 'NOT met'} ({ratio:.2f})",
    ]
    with markdown_output(args.markdown, "Benchmark: the tick with and without the global guide"):
        print("\n".join(lines))


if __name__ == "__main__":
    main()
