"""Time the QP back-ends on the controller's own QPs.

A measurement, not a test: run ``python benchmarks/bench_qp.py``. The QPs are those of
closed-loop star-world motions of the Panda (``Controller.last_problem`` of every
tick) in work cells (:mod:`swqp.campaign.workcells`) and among random spheres near the
arm (``bench_step.make_scene``). Each back-end (``swqp.qp.solvers.make_backend``) then
solves every recorded QP through :func:`swqp.qp.solvers.solve` (the hard rows, else
the relaxations), in the order they were recorded (OSQP's workspace is warm-started
from the previous tick, as in the controller). Printed: median and p99 in µs, the
ratio to OSQP's, how many solves failed, and the largest distance of each answer to
DAQP's (they solve the same problem).
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from bench_step import DT_S, make_scene
from bench_workcell import _clear_start, _pre_grasp

import swqp
from swqp.campaign import workcells
from swqp.qp.solvers import make_backend, solve
from swqp.reporting import markdown_output

BACKENDS = ("daqp", "osqp", "proxqp", "clarabel")
BASELINE = "osqp"


def record(rollouts: int, ticks: int, rng: np.random.Generator) -> list:
    """The QPs of ``rollouts`` motions per scene family, ``ticks`` each."""
    robot = swqp.Panda()
    problems = []
    for r in range(2 * rollouts):
        if r % 2 == 0:
            furniture = workcells.KINDS[("shelf", "cage", "cell")[r // 2 % 3]](rng)
            obstacles = furniture.obstacles
            q = _clear_start(robot, obstacles, rng)
            if q is None:
                continue
            goal = _pre_grasp(furniture, rng)
        else:
            scene = make_scene(robot, 15, rng)
            q, goal, obstacles = scene.q0.copy(), scene.goal, list(scene.obstacles)
        ctrl = swqp.Controller(swqp.Panda(), mode="starworld")
        for _ in range(ticks):
            cmd = ctrl.step(q, goal, obstacles, DT_S)
            if ctrl.last_problem is not None:
                problems.append(ctrl.last_problem)
            q = np.clip(q + cmd.qdot * DT_S, robot.q_min, robot.q_max)
    return problems


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=3, help="motions per scene family")
    parser.add_argument("--ticks", type=int, default=150)
    parser.add_argument(
        "--markdown", metavar="FILE", help="also write the output as a Markdown report"
    )
    args = parser.parse_args(argv)
    with markdown_output(args.markdown, "The controller's QPs: DAQP, OSQP and proxqp"):
        return _run(args)


def _run(args: argparse.Namespace) -> None:
    problems = record(args.rollouts, args.ticks, np.random.default_rng(11))
    rows = np.array([p.rows.count for p in problems])
    print(
        f"{len(problems)} QPs, 7 variables, distance rows median {np.median(rows):.0f}, "
        f"max {rows.max()}"
    )
    reference = [solve(p, make_backend("daqp")) for p in problems]
    results = {}
    for name in BACKENDS:
        try:
            backend = make_backend(name)
        except swqp.SwqpError as exc:
            print(f"{name}: skipped ({exc})")
            continue
        times, failed, worst = [], 0, 0.0
        for problem, ref in zip(problems, reference, strict=True):
            t0 = time.perf_counter()
            sol = solve(problem, backend)
            times.append(time.perf_counter() - t0)
            if not sol.ok:
                failed += 1
            elif ref.ok:
                worst = max(worst, float(np.abs(sol.qdot - ref.qdot).max()))
        results[name] = (np.array(times) * 1e6, failed, worst)
    base = results[BASELINE][0]
    print(f"{'back-end':<10} {'median us':>10} {'p99 us':>8} {'x med':>6} {'x p99':>6} "
          f"{'failed':>6} {'max |dq - daqp|':>15}")  # fmt: skip
    for name, (t, failed, worst) in results.items():
        print(
            f"{name:<10} {np.median(t):>10.1f} {np.percentile(t, 99):>8.1f} "
            f"{np.median(t) / np.median(base):>6.2f} "
            f"{np.percentile(t, 99) / np.percentile(base, 99):>6.2f} {failed:>6} {worst:>15.1e}"
        )
    print(f"x med / x p99: ratio to {BASELINE}; rad/s for the distance to DAQP's answers.")


if __name__ == "__main__":
    main()
