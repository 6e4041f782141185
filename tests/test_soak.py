"""Long runs among moving obstacles: no exception, no internal error, memory flat.

The short run traces every allocation (tracemalloc, which slows it several times);
the 100,000-tick run reads the process's resident memory instead.
"""

from __future__ import annotations

import gc
import os
import tracemalloc

import numpy as np
import pytest

import swqp
from swqp.motion import SinusoidalMotion


def _resident_bytes() -> int:
    with open(f"/proc/{os.getpid()}/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def soak(ticks: int, mode: str, traced: bool) -> tuple[int, int]:
    """Run ``ticks`` kinematic ticks; (memory after the first tenth, at the end), bytes:
    traced by tracemalloc, or the resident set."""
    robot = swqp.Panda()
    ctrl = swqp.Controller(robot, mode=mode)
    shapes = [
        (swqp.Sphere([0.45, 0.0, 0.45], 0.06), [0.0, 0.25, 0.0], 0.3),
        (swqp.Box([0.35, 0.2, 0.3], [0.05, 0.08, 0.04]), [0.1, 0.0, 0.1], 0.2),
        (swqp.Cylinder([0.5, -0.2, 0.5], 0.04, 0.1), [0.0, 0.0, 0.15], 0.4),
    ]
    motions = [
        (shape, SinusoidalMotion(shape.center, amplitude, frequency))
        for shape, amplitude, frequency in shapes
    ]
    goals = (np.array([0.45, 0.3, 0.4]), np.array([0.45, -0.3, 0.5]))
    dt = 0.01
    q = robot.q_nominal.copy()
    if traced:
        tracemalloc.start()
    measure = (lambda: tracemalloc.get_traced_memory()[0]) if traced else _resident_bytes
    early = 0
    try:
        for k in range(ticks):
            t = k * dt
            obstacles = [motion.apply(shape, t) for shape, motion in motions]
            goal = goals[int(t // 5.0) % 2]
            cmd = ctrl.step(q, goal, obstacles, dt)
            assert "internal_error" not in cmd.flags, repr(ctrl.last_error)
            assert np.isfinite(cmd.qdot).all()
            q = np.clip(q + cmd.qdot * dt, robot.q_min, robot.q_max)
            if k == ticks // 10:
                gc.collect()
                early = measure()
        gc.collect()
        late = measure()
    finally:
        if traced:
            tracemalloc.stop()
    return early, late


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_a_short_soak_keeps_memory_flat(mode):
    early, late = soak(1_000, mode, traced=True)
    assert late - early < 200_000, (early, late)


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_a_100000_tick_soak_keeps_memory_flat(mode):
    early, late = soak(100_000, mode, traced=False)
    assert late - early < 8_000_000, (early, late)
