"""The warm-up loads (or compiles) every kernel a tick uses, before the first tick: in a
fresh process, closed-loop ticks among every shape kind, in both modes, with a goal
inside an inflation and a folded arm, compile nothing more."""

from __future__ import annotations

import subprocess
import sys
import textwrap

_EPISODE = textwrap.dedent(
    """
    import numpy as np
    import swqp
    from swqp._compile import all_dispatchers, warm_up
    from swqp.campaign.generators import generate

    warm_up()
    robot = swqp.Panda()
    controllers = [swqp.Controller(robot, mode=m) for m in ("raw", "starworld")]
    scenes = [generate("cell", 1), generate("cluttered", 3), generate("shelf", 2)]
    before = {id(d): len(d.signatures) for d in all_dispatchers()}
    for ctrl in controllers:
        for scene in scenes:
            ctrl.reset()
            q = scene.start_q.copy()
            obstacles = [o for o, _ in scene.obstacles]
            for _ in range(40):
                cmd = ctrl.step(q, scene.goal, obstacles, 0.01)
                q = q + cmd.qdot * 0.01
        folded = robot.q_nominal.copy()
        folded[3] = robot.q_min[3] + 0.1  # elbow folded: self-collision rows in reach
        folded[5] = robot.q_max[5] - 0.1
        ctrl.reset()
        ctrl.step(folded, np.array([0.3, 0.0, 0.3]), [], 0.01)
    grown = [
        f"{d.py_func.__module__}.{d.__name__}"
        for d in all_dispatchers()
        if len(d.signatures) != before[id(d)]
    ]
    print("GROWN", grown)
    """
)


def test_ticks_after_the_warm_up_compile_nothing():
    out = subprocess.run(
        [sys.executable, "-c", _EPISODE], capture_output=True, text=True, timeout=900, check=True
    )
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("GROWN")][-1]
    assert line == "GROWN []", out.stdout + out.stderr


_TWO_PROCESSES = textwrap.dedent(
    """
    import swqp._compile as c

    c._cached = lambda dispatcher: False  # as on a new machine: every kernel to compile
    c.warm_up(jobs=2)  # the star world's kernels in a spawned process (loaded from the cache)
    print("READY", all(len(d.signatures) > 0 for d in c._dispatchers()))
    """
)


def test_compiling_in_two_processes_ends_with_every_kernel_loaded():
    out = subprocess.run(
        [sys.executable, "-c", _TWO_PROCESSES], capture_output=True, text=True, timeout=900,
        check=True,
    )  # fmt: skip
    assert "READY True" in out.stdout, out.stdout + out.stderr
    assert "compiled in" in out.stderr and "failed" not in out.stderr, out.stderr
