"""Real-time factor of a full simulated trial, with both joint tracking laws.

A measurement, not a test: run ``python benchmarks/bench_sim.py`` (``--help`` for
the flags). The issue's target: a 60 s scenario simulates at least 10x faster than
real time at the default control rate (100 Hz).

The trial is the ``wall`` scenario with ``timeout_s = --duration`` and a goal out of
the arm's reach (:data:`UNREACHABLE_GOAL`), so that every run lasts the full
duration. Three controllers:

* ``hold``: a stand-in that commands zero joint velocity. Its wall time is the
  simulation side alone: physics, tracking law, per-tick metrics.
* ``raw`` / ``starworld``: :class:`swqp.Controller` in that mode.

Each runs with ``simulate(tracking="computed_torque")`` (the numpy law at every
1 kHz physics step, the baseline) and ``tracking="actuators"`` (the law built into
the MuJoCo world), interleaved, in one process. The table gives the real-time
factor (sim time / wall time), its ratio to the baseline, the same from the
process's CPU time (less sensitive to other processes on a shared machine), and
the wall time per simulated second split into the controller's own
``cmd.timings["total"]`` and the rest (the simulation side).
"""

from __future__ import annotations

import argparse
import statistics
import time
from dataclasses import dataclass

import numpy as np

import swqp
from swqp.reporting import markdown_output
from swqp.simulation import TRACKING_LAWS, simulate

#: out of the Panda's reach (about 0.85 m from the shoulder): the trial always times out
UNREACHABLE_GOAL = (1.3, 0.3, 0.42)
BASELINE = "computed_torque"
CASES = ("hold", "raw", "starworld")
#: the issue's target real-time factor
TARGET_RTF = 10.0


@dataclass
class _Cmd:
    qdot: np.ndarray
    status: str = "ok"


class Hold:
    """Stand-in controller: zero joint velocity (the arm holds its start pose)."""

    mode = "hold"

    def step(self, q: np.ndarray, goal: np.ndarray, obstacles: list, dt: float) -> _Cmd:
        return _Cmd(np.zeros_like(q))


@dataclass
class Row:
    case: str
    law: str
    sim_s: float
    wall_s: float
    cpu_s: float
    controller_s: float
    tracking_mrad: float
    clearance_mm: float

    @property
    def rtf(self) -> float:
        return self.sim_s / self.wall_s

    @property
    def rtf_cpu(self) -> float:
        return self.sim_s / self.cpu_s


def run(case: str, law: str, duration_s: float) -> Row:
    scenario = swqp.load_scenario("wall").with_(
        timeout_s=duration_s, goal=np.array(UNREACHABLE_GOAL)
    )
    controller = Hold() if case == "hold" else None
    mode = "raw" if case == "hold" else case
    cpu_start = time.process_time()
    res = simulate(scenario, mode=mode, controller=controller, tracking=law, record=False)
    cpu_s = time.process_time() - cpu_start
    total = res.timings.get("total")
    controller_s = total.mean * total.count if total is not None else 0.0
    return Row(
        case,
        law,
        res.sim_time,
        res.wall_time,
        cpu_s,
        controller_s,
        1e3 * res.max_tracking_error,
        1e3 * res.min_clearance,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--duration", type=float, default=60.0, help="simulated s per run")
    parser.add_argument("--repeats", type=int, default=1, help="runs per (case, law)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated subset")
    parser.add_argument("--quick", action="store_true", help="10 s runs")
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args()
    with markdown_output(args.markdown, "Simulation speed"):
        return _run(args)


def _run(args: argparse.Namespace) -> None:
    duration = 10.0 if args.quick else args.duration
    cases = [c for c in args.cases.split(",") if c]
    laws = (BASELINE,) + tuple(law for law in TRACKING_LAWS if law != BASELINE)

    rows: dict[tuple[str, str], list[Row]] = {}
    for case in cases:
        for k in range(args.repeats):
            # alternate the order so that slow phases of a busy machine hit both laws
            for law in laws if k % 2 == 0 else laws[::-1]:
                rows.setdefault((case, law), []).append(run(case, law, duration))

    print(f"wall scenario, {duration:g} s simulated, goal {UNREACHABLE_GOAL} (unreachable)")
    print(f"median of {args.repeats} run(s); target real-time factor >= {TARGET_RTF:g}")
    header = (
        f"{'case':10s} {'tracking':16s} {'wall s':>7s} {'RTF':>6s} {'x base':>7s} "
        f"{'RTF cpu':>7s} {'x base':>7s} {'ctrl ms/s':>9s} {'rest ms/s':>9s} "
        f"{'track mrad':>10s} {'clear mm':>8s}"
    )
    print(header)
    print("-" * len(header))
    for case in cases:
        base = statistics.median(r.rtf for r in rows[(case, BASELINE)])
        base_cpu = statistics.median(r.rtf_cpu for r in rows[(case, BASELINE)])
        for law in laws:
            runs = rows[(case, law)]
            rtf = statistics.median(r.rtf for r in runs)
            rtf_cpu = statistics.median(r.rtf_cpu for r in runs)
            wall = statistics.median(r.wall_s for r in runs)
            ctrl = statistics.median(1e3 * r.controller_s / r.sim_s for r in runs)
            rest = statistics.median(1e3 * (r.wall_s - r.controller_s) / r.sim_s for r in runs)
            flag = "" if rtf >= TARGET_RTF else "  (< target)"
            print(
                f"{case:10s} {law:16s} {wall:7.2f} {rtf:6.2f} {rtf / base:7.2f} "
                f"{rtf_cpu:7.2f} {rtf_cpu / base_cpu:7.2f} "
                f"{ctrl:9.1f} {rest:9.1f} {runs[0].tracking_mrad:10.3f} "
                f"{runs[0].clearance_mm:8.1f}{flag}"
            )


if __name__ == "__main__":
    main()
