"""benchmarks/bench_step.py still runs: a short static and a short moving run.

The timings are not checked (a benchmark measures, it does not test); what is checked
is that every method ran on every call, and that ``--speed`` moves the spheres (the
star world is rebuilt instead of re-certified) without changing the scenes.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

import swqp

# mink's calls through qpsolvers and OSQP warn about their own defaults
pytestmark = [
    pytest.mark.filterwarnings("ignore:Converted matrix"),
    pytest.mark.filterwarnings("ignore:The default value of raise_error"),
]

BENCH = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_step.py"


@pytest.fixture(scope="module")
def bench():
    spec = importlib.util.spec_from_file_location("bench_step", BENCH)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclasses look their module up
    spec.loader.exec_module(module)
    yield module
    sys.modules.pop(spec.name, None)


def test_a_short_run_times_every_method(bench) -> None:
    out = bench.main(["--quick", "--counts", "2", "--no-sim", "--speed", "0.1"])
    per = out["results"]["2"]
    assert set(per) == {"swqp raw", "swqp starworld", "mink osqp", "mink daqp"}
    for s in per.values():
        assert s["calls"] == 20
        assert np.isfinite([s["median_us"], s["p99_us"]]).all()
        assert s["failures"] == 0
    assert out["meta"]["sphere_speed_mps"] == 0.1


def test_moving_spheres_rebuild_the_star_world(bench, monkeypatch) -> None:
    """Static: the world is re-certified on later ticks; moving: rebuilt every tick."""
    builds = {}
    real = swqp.starworld.StarWorldUpdater.update
    for speed in (0.0, 0.1):
        counts = {"reuses": 0, "calls": 0}

        def counted(self, *args, _counts=counts, **kwargs):
            before = self.world_reuses
            world = real(self, *args, **kwargs)
            _counts["calls"] += 1
            _counts["reuses"] += self.world_reuses - before
            return world

        monkeypatch.setattr(swqp.starworld.StarWorldUpdater, "update", counted)
        bench.run_count(2, 20, np.random.default_rng(bench.SEED), speed=speed)
        builds[speed] = counts
    assert builds[0.0]["reuses"] > builds[0.0]["calls"] // 2
    assert builds[0.1]["reuses"] == 0
    assert builds[0.1]["calls"] == builds[0.0]["calls"]


def test_a_bad_speed_is_refused(bench) -> None:
    with pytest.raises(SystemExit):
        bench.main(["--quick", "--counts", "1", "--no-sim", "--speed", "-1"])
