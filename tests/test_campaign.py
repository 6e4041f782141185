"""Randomized families, their rejection rules, statistics, crash-safe storage and campaigns."""

from __future__ import annotations

import csv
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import swqp
from swqp.campaign import (
    FAMILIES,
    METHODS,
    CampaignError,
    Episode,
    EpisodeStore,
    generate,
    generate_instance,
    plan_episodes,
    rejection_counts,
    run_campaign,
    run_episode,
    summarize,
    wilson_interval,
)
from swqp.campaign import runner as runner_module
from swqp.campaign.stats import histogram_quantile, merge_histograms, step_histogram
from swqp.campaign.validity import (
    MAX_REACH_M,
    goal_clearance,
    goal_reach,
    rejection_reason,
    start_clearance,
)
from swqp.campaign.workcell_families import WORKCELL_FAMILIES


@pytest.fixture(scope="module")
def robot() -> swqp.Panda:
    return swqp.Panda()


def _fingerprint(scenario: swqp.Scenario) -> str:
    parts = [scenario.name, repr(scenario.start_q.tolist()), repr(scenario.goal.tolist())]
    parts += [f"{obs!r} {motion!r}" for obs, motion in scenario.obstacles]
    return "\n".join(parts)


# ---------------------------------------------------------------- generators
@pytest.mark.parametrize("family", FAMILIES)
def test_generate_is_deterministic_and_seeds_differ(family: str, robot: swqp.Panda) -> None:
    a = generate(family, 3, robot)
    b = generate(family, 3)  # a fresh robot: no hidden state carried between calls
    c = generate(family, 4, robot)
    assert _fingerprint(a) == _fingerprint(b)
    assert _fingerprint(a) != _fingerprint(c)
    assert a.name == f"{family}-3"


@pytest.mark.parametrize("family", [f for f in FAMILIES if f not in WORKCELL_FAMILIES])
def test_generated_instances_have_clear_start_and_goal(family: str, robot: swqp.Panda) -> None:
    """The inflated-obstacle rules (the work-cell families' own rules: test_pose_goals)."""
    for seed in range(4):
        scenario = generate(family, seed, robot)
        assert start_clearance(scenario, robot) > 0.0
        assert goal_clearance(scenario) > 0.0
        assert goal_reach(scenario) <= MAX_REACH_M
        assert np.all(scenario.start_q > robot.q_min) and np.all(scenario.start_q < robot.q_max)


def test_paper_family_perturbations_stay_in_their_ranges(robot: swqp.Panda) -> None:
    base = swqp.load_scenario("wall")
    for seed in range(5):
        scenario = generate("wall", seed, robot)
        assert np.all(np.abs(scenario.goal - base.goal) <= 0.03 + 1e-12)
        assert np.all(np.abs(scenario.start_q - base.start_q) <= 0.05 + 1e-12)
        for (obs, _), (ref, _) in zip(scenario.obstacles, base.obstacles, strict=True):
            assert np.all(np.abs(obs.center - ref.center) <= 0.03 + 1e-12)
            assert 0.85 * ref.radius <= obs.radius <= 1.15 * ref.radius


def test_moving_obstacles_keep_their_motion_kind_and_start_at_their_centre() -> None:
    base = swqp.load_scenario("moderate")
    scenario = generate("moderate", 2)
    for (obs, motion), (_, ref) in zip(scenario.obstacles, base.obstacles, strict=True):
        assert type(motion) is type(ref)
        np.testing.assert_allclose(motion.position(0.0), obs.center)


def test_cluttered_family_mixes_shapes_and_counts() -> None:
    kinds, counts = set(), set()
    for seed in range(8):
        scenario = generate("cluttered", seed)
        assert 5 <= scenario.num_obstacles <= 15
        counts.add(scenario.num_obstacles)
        kinds |= {type(obs).__name__ for obs, _ in scenario.obstacles}
    assert kinds == {"Sphere", "Box", "Ellipsoid", "Cylinder"}
    assert len(counts) > 2


def test_rejections_are_counted_and_redrawn() -> None:
    instances = [generate_instance("overlap", seed) for seed in range(12)]
    assert any(i.num_rejected > 0 for i in instances)  # the start is tight in overlap
    for inst in instances:
        assert inst.attempts == 1 + sum(inst.rejections.values())
        assert set(inst.rejections) <= {"start_collision", "goal_collision", "goal_unreachable"}
    counted = generate_instance("overlap", 0)
    assert counted.rejections == generate_instance("overlap", 0).rejections


def test_rejection_rules(robot: swqp.Panda) -> None:
    base = swqp.load_scenario("test")
    assert rejection_reason(base, robot) is None
    on_goal = base.with_(obstacles=(swqp.Sphere(base.goal + [0.0, 0.0, 0.12], 0.05),))
    assert rejection_reason(on_goal, robot) == "goal_collision"
    # a sphere that sweeps through the goal only later in the trial
    sweep = swqp.SinusoidalMotion(base.goal + [0.0, 0.0, 0.4], [0.0, 0.0, -0.4], 0.05, 0.0)
    passing = base.with_(obstacles=((swqp.Sphere(base.goal + [0.0, 0.0, 0.4], 0.05), sweep),))
    assert rejection_reason(passing.with_(timeout_s=1.0), robot) is None
    assert rejection_reason(passing, robot) == "goal_collision"
    robot.forward(base.start_q)
    on_hand = base.with_(obstacles=(swqp.Sphere(robot.ee_position() + [0.0, 0.0, 0.15], 0.03),))
    assert rejection_reason(on_hand, robot) == "start_collision"
    far = base.with_(goal=[0.0, 0.85, 0.333], obstacles=())
    assert rejection_reason(far, robot) == "goal_unreachable"


def test_unknown_family_and_bad_seed_are_clear_errors() -> None:
    with pytest.raises(swqp.InvalidInputError, match="valid families: test, overlap"):
        generate("nope", 0)
    with pytest.raises(swqp.InvalidInputError, match="non-negative"):
        generate("test", -1)


# ---------------------------------------------------------------- statistics
@pytest.mark.parametrize(
    ("k", "n", "low", "high"),
    [
        (0, 10, 0.0, 0.27753),
        (10, 10, 0.72247, 1.0),
        (5, 10, 0.23659, 0.76341),
        (1, 2, 0.09453, 0.90547),
        (81, 263, 0.25529, 0.36621),
        (0, 0, 0.0, 1.0),
    ],
)
def test_wilson_interval_known_values(k: int, n: int, low: float, high: float) -> None:
    lo, hi = wilson_interval(k, n)
    assert lo == pytest.approx(low, abs=5e-5)
    assert hi == pytest.approx(high, abs=5e-5)


def test_wilson_interval_contains_the_estimate_and_narrows() -> None:
    widths = []
    for n in (10, 100, 1000):
        lo, hi = wilson_interval(3 * n // 10, n)
        assert lo < 0.3 < hi
        widths.append(hi - lo)
    assert widths[0] > widths[1] > widths[2]
    lo90, hi90 = wilson_interval(30, 100, confidence=0.90)
    lo95, hi95 = wilson_interval(30, 100)
    assert lo95 < lo90 and hi90 < hi95
    with pytest.raises(ValueError):
        wilson_interval(3, 2)


def test_pooled_step_quantiles_from_histograms() -> None:
    rng = np.random.default_rng(0)
    a = rng.lognormal(np.log(1e-3), 0.3, 5000)
    b = rng.lognormal(np.log(3e-3), 0.3, 5000)
    merged = merge_histograms([json.loads(json.dumps(step_histogram(x))) for x in (a, b)])
    both = np.concatenate([a, b])
    for q in (0.5, 0.99):
        assert histogram_quantile(merged, q) == pytest.approx(np.quantile(both, q), rel=0.13)
    assert np.isnan(histogram_quantile({}, 0.5))


def _row(family: str, seed: int, method: str, **metrics: object) -> dict:
    row = {"family": family, "seed": seed, "method": method, "status": "ok", "error": None}
    row.update(
        success=True,
        collision=False,
        min_clearance=0.05,
        joint_limit_violation=0.0,
        path_ratio=1.2,
        time_to_goal=3.0,
        gen_attempts=1,
        gen_rejections={},
        step_hist={"-60": 10},
        timeout_override=None,
        episode_wall_s=0.1,
    )
    row.update(metrics)
    return row


def test_summary_counts_errors_as_failures_and_collisions_over_runs() -> None:
    rows = [
        _row("wall", 0, "raw+qp"),
        _row("wall", 1, "raw+qp", success=False, collision=True, min_clearance=-0.01),
        _row("wall", 2, "raw+qp", status="error", error="boom", success=False),
        _row(
            "wall",
            0,
            "starworld+qp",
            joint_limit_violation=0.01,
            gen_attempts=3,
            gen_rejections={"start_collision": 2},
        ),
    ]
    raw, star = summarize(rows)
    assert (raw.episodes, raw.errors, raw.successes, raw.collisions) == (3, 1, 1, 1)
    assert raw.success_rate == pytest.approx(1 / 3)
    assert raw.collision_rate == pytest.approx(1 / 2)
    assert (raw.success_low, raw.success_high) == pytest.approx(wilson_interval(1, 3))
    assert star.joint_limit_violations == 1
    counts = rejection_counts(rows)
    assert counts["wall"]["instances"] == 3  # seeds 0, 1, 2, each counted once


# ---------------------------------------------------------------- storage
def test_store_drops_a_line_cut_short_and_appends_after_it(tmp_path) -> None:
    path = tmp_path / "rows.jsonl"
    store = EpisodeStore(path)
    store.append(_row("test", 0, "raw+qp"))
    store.append(_row("test", 1, "raw+qp"))
    with open(path, "ab") as handle:  # a kill in the middle of a write
        handle.write(b'{"family": "test", "seed": 2, "meth')
    rows = store.load()
    assert sorted(k[1] for k in rows) == [0, 1]
    store.append(_row("test", 2, "raw+qp"))
    lines = path.read_text().splitlines()
    assert len(lines) == 3 and all(json.loads(line) for line in lines)


def test_a_campaign_file_that_cannot_be_read_is_a_path_error(tmp_path, monkeypatch) -> None:
    path = tmp_path / "rows.jsonl"
    EpisodeStore(path).append(_row("test", 0, "raw+qp"))

    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "read_bytes", denied)  # chmod does not stop root
    where = re.escape(str(path))
    with pytest.raises(
        swqp.PathError, match=f"cannot read campaign file {where}: Permission denied$"
    ):
        EpisodeStore(path).load()


@pytest.mark.skipif(not Path("/dev/full").exists(), reason="needs /dev/full")
def test_a_full_disk_is_a_path_error_naming_the_campaign_file(tmp_path) -> None:
    link = tmp_path / "rows.jsonl"
    link.symlink_to("/dev/full")  # every write fails with ENOSPC
    message = f"cannot append to campaign file {re.escape(str(link))}: No space left on device"
    with pytest.raises(swqp.PathError, match=message):
        EpisodeStore(link).append(_row("test", 0, "raw+qp"))


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs Linux /proc")
def test_a_lock_file_that_cannot_be_made_is_a_path_error() -> None:
    with pytest.raises(swqp.PathError, match="cannot create the lock file /proc/nope/r.jsonl.lock"):
        run_campaign("/proc/nope/r.jsonl", ["test"], 1, ["raw+qp"], workers=1, progress=False)


def _fake_episode(episode: Episode, timeout_s: float | None = None) -> dict:
    return _row(*episode, timeout_override=timeout_s)


def test_resume_after_a_kill_runs_only_the_missing_episodes(tmp_path, monkeypatch) -> None:
    out = tmp_path / "c.jsonl"
    families, methods, n = ["test", "wall"], ["raw+qp", "starworld+qp"], 3
    total = len(families) * len(methods) * n
    calls: list[Episode] = []

    def dying(episode: Episode, timeout_s: float | None = None) -> dict:
        if len(calls) == 5:
            raise KeyboardInterrupt  # the process is killed after 5 episodes
        calls.append(episode)
        return _fake_episode(episode, timeout_s)

    monkeypatch.setattr(runner_module, "run_episode", dying)
    with pytest.raises(KeyboardInterrupt):
        run_campaign(out, families, n, methods, workers=1, progress=False)
    with open(out, "ab") as handle:
        handle.write(b'{"family": "wall", "se')  # and the sixth row was cut short
    assert len(EpisodeStore(out).load()) == 5

    monkeypatch.setattr(runner_module, "run_episode", _fake_episode)
    result = run_campaign(out, families, n, methods, workers=1, progress=False)
    assert (result.ran, result.skipped, len(result.rows)) == (total - 5, 5, total)
    lines = out.read_text().splitlines()
    keys = [(r["family"], r["seed"], r["method"]) for r in map(json.loads, lines)]
    assert len(keys) == total == len(set(keys))
    assert {e.key for e in plan_episodes(families, range(n), methods)} == set(keys)
    with open(result.csv_path, newline="") as handle:
        assert len(list(csv.DictReader(handle))) == total

    again = run_campaign(out, families, n, methods, workers=1, progress=False)
    assert (again.ran, again.skipped) == (0, total)
    with pytest.raises(CampaignError, match="timeout"):
        run_campaign(out, families, n, methods, workers=1, timeout_s=5.0, progress=False)


def test_an_episode_that_raises_is_a_recorded_failure() -> None:
    row = run_episode(Episode("test", 0, "bogus+qp"))
    assert row["status"] == "error" and row["success"] is False
    assert "unknown method" in row["error"]
    json.dumps(row, allow_nan=False)


def test_plan_is_paired_and_validates_names() -> None:
    plan = plan_episodes(["test", "wall"], range(2), METHODS)
    assert len(plan) == 2 * 2 * len(METHODS)
    for seed in range(2):
        for family in ("test", "wall"):
            assert {e.method for e in plan if e.seed == seed and e.family == family} == set(METHODS)
    with pytest.raises(swqp.InvalidInputError, match="valid methods"):
        plan_episodes(["test"], range(1), ["raw"])
    with pytest.raises(swqp.InvalidInputError, match="valid families"):
        plan_episodes(["walls"], range(1), ["raw+qp"])


# ---------------------------------------------------------------- real runs
def test_tiny_real_campaign_on_a_process_pool(tmp_path) -> None:
    out = tmp_path / "real.jsonl"
    methods = ["raw+qp", "starworld+qp"]
    result = run_campaign(
        out, ["test", "overlap"], 2, methods, workers=2, timeout_s=1.5, progress=False
    )
    assert result.ran == 8 and len(result.rows) == 8
    assert all(r["status"] == "ok" for r in result.rows), [r.get("error") for r in result.rows]
    for row in result.rows:
        assert row["timeout_s"] == 1.5 and row["sim_time"] <= 1.5 + 0.02
        assert sum(int(c) for c in row["step_hist"].values()) == row["num_ticks"]
    groups = summarize(result.rows)
    assert [(g.family, g.method, g.episodes) for g in groups[:4]] == [
        ("test", "raw+qp", 2),
        ("test", "starworld+qp", 2),
        ("overlap", "raw+qp", 2),
        ("overlap", "starworld+qp", 2),
    ]
    assert [g.episodes for g in groups[4:]] == [4, 4]  # pooled "all" rows
    assert all(g.errors == 0 and g.step_median_s > 0 for g in groups)
    # paired: both methods saw the same instances
    by_key = {(r["family"], r["seed"], r["method"]): r for r in result.rows}
    for family in ("test", "overlap"):
        for seed in range(2):
            a, b = (by_key[(family, seed, m)] for m in methods)
            assert a["straight_distance"] == pytest.approx(b["straight_distance"], abs=1e-9)


def test_small_campaign_of_every_family_and_method(tmp_path) -> None:
    """The issue's CI campaign: N = 3 seeds of every family with every method, on a
    process pool (short trials): every episode runs, once, paired across methods."""
    out = tmp_path / "small.jsonl"
    result = run_campaign(
        out, list(FAMILIES), 3, list(METHODS), workers=2, timeout_s=0.5, progress=False
    )
    expected = {(f, seed, m) for f in FAMILIES for seed in range(3) for m in METHODS}
    keys = [(r["family"], r["seed"], r["method"]) for r in result.rows]
    assert result.ran == len(expected) == 3 * len(FAMILIES) * len(METHODS)
    assert sorted(keys) == sorted(expected)
    assert all(r["status"] == "ok" for r in result.rows), [r.get("error") for r in result.rows]
    assert all(r["sim_time"] <= 0.5 + 0.02 and r["num_ticks"] > 0 for r in result.rows)
    for family in FAMILIES:  # paired: every method saw the same instance of each seed
        for seed in range(3):
            goals = {r["straight_distance"] for r in result.rows if r["family"] == family
                     and r["seed"] == seed}  # fmt: skip
            assert len(goals) == 1
    groups = {(g.family, g.method): g for g in summarize(result.rows)}
    assert all(groups[(f, m)].episodes == 3 for f in FAMILIES for m in METHODS)
    assert all(groups[("all", m)].episodes == 3 * len(FAMILIES) for m in METHODS)
    assert len(EpisodeStore(out).load()) == len(expected)  # every row on disk


def _children(pid: int) -> set[int]:
    """Child process ids of ``pid`` (Linux /proc)."""
    out: set[int] = set()
    for task in Path(f"/proc/{pid}/task").iterdir():
        out |= {int(c) for c in (task / "children").read_text().split()}
    return out


def _running(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        status = Path(f"/proc/{pid}/status").read_text()
    except OSError:
        return False
    return "State:\tZ" not in status


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_sigterm_stops_the_campaign_and_its_workers(tmp_path) -> None:
    """A campaign killed with SIGTERM (e.g. by a job scheduler) stops its worker
    processes instead of leaving them behind, and keeps the rows already written."""
    out = tmp_path / "killed.jsonl"
    command = [sys.executable, "-m", "swqp.cli", "campaign", "--n", "20", "--families",
               "cluttered", "--methods", "raw+qp", "--workers", "2", "--out", str(out),
               "--no-progress"]  # fmt: skip
    errors = tmp_path / "stderr.txt"
    with errors.open("w") as stderr:
        proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=stderr)
    try:
        deadline = time.monotonic() + 120.0
        workers: set[int] = set()
        while time.monotonic() < deadline and proc.poll() is None:
            workers = _children(proc.pid)
            if len(workers) >= 2 and out.exists() and out.stat().st_size > 0:
                break  # both workers up and a first episode written
            time.sleep(0.2)
        assert proc.poll() is None and len(workers) >= 2, "the campaign did not get going"
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30.0) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and any(_running(w) for w in workers):
        time.sleep(0.1)
    alive = [w for w in workers if _running(w)]
    assert not alive, f"worker processes left running: {alive}"
    assert out.read_text().count("\n") >= 1  # what was written stays
    assert "Traceback" not in errors.read_text()


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed")
def test_ray_backend_in_local_mode(tmp_path) -> None:
    import ray

    ray.init(num_cpus=1, include_dashboard=False, log_to_driver=False)
    try:
        result = run_campaign(
            tmp_path / "ray.jsonl",
            ["test"],
            1,
            ["raw+qp"],
            backend="ray",
            timeout_s=0.5,
            progress=False,
        )
    finally:
        ray.shutdown()
    assert result.ran == 1
    (row,) = result.rows
    assert row["status"] == "ok", row.get("error")
    assert row["num_ticks"] > 0


def test_a_second_campaign_on_the_same_file_is_refused(tmp_path):
    """Two writers on one file would duplicate episodes: the second gets a clear error."""
    from swqp.campaign.runner import _lock_output

    out = tmp_path / "rows.jsonl"
    first = _lock_output(out)
    try:
        with pytest.raises(CampaignError, match="another campaign is writing"):
            _lock_output(out)
    finally:
        first.close()
    _lock_output(out).close()  # free again once the first is done


def _descendants(pid: int) -> set[int]:
    """Every process below ``pid``: children, their children, ... (Linux /proc)."""
    found: set[int] = set()
    todo = [pid]
    while todo:
        try:
            children = _children(todo.pop())
        except OSError:  # it exited meanwhile
            continue
        found |= children
        todo.extend(children)
    return found


def _wait_until_gone(pids: set[int], timeout_s: float) -> list[int]:
    """The processes of ``pids`` still running after at most ``timeout_s``; those are killed."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline and any(_running(p) for p in pids):
        time.sleep(0.05)
    left = sorted(p for p in pids if _running(p))
    for pid in left:  # a failing test must not leave them behind either
        os.kill(pid, signal.SIGKILL)
    return left


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_sigkill_of_the_campaign_ends_its_workers_and_the_resource_tracker(tmp_path) -> None:
    """SIGKILL runs no clean-up in the campaign process: its two workers (~350 MB
    each) and the multiprocessing resource tracker used to stay alive for ever."""
    out = tmp_path / "killed.jsonl"
    command = [sys.executable, "-m", "swqp.cli", "campaign", "--n", "20", "--families", "test",
               "--methods", "raw+qp", "--workers", "2", "--timeout", "5", "--out", str(out),
               "--no-progress"]  # fmt: skip
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120.0
        while time.monotonic() < deadline and proc.poll() is None:
            if len(_children(proc.pid)) >= 2 and out.exists() and out.stat().st_size > 0:
                break  # the workers are up and a first episode is written
            time.sleep(0.2)
        assert proc.poll() is None, "the campaign ended before it could be killed"
        below = _descendants(proc.pid)  # the workers and the resource tracker
        assert len(below) >= 2, "the campaign did not start its workers"
        proc.kill()
        proc.wait(timeout=10.0)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert _wait_until_gone(below, timeout_s=10.0) == []


_WATCHED = """
import os, threading, time
from swqp.campaign.backends import _exit_when_orphaned
threading.Thread(target=_exit_when_orphaned, args=(os.getppid(), 0.05), daemon=True).start()
print(os.getpid(), flush=True)
time.sleep(60)
"""


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="needs Linux /proc")
def test_the_parent_watch_alone_ends_an_orphaned_worker() -> None:
    """The fallback of workers where PR_SET_PDEATHSIG is missing (not Linux)."""
    spawner = f"import subprocess, sys; subprocess.run([sys.executable, '-c', {_WATCHED!r}])"
    parent = subprocess.Popen([sys.executable, "-c", spawner], stdout=subprocess.PIPE, text=True)
    try:
        child = int(parent.stdout.readline())
    finally:
        parent.kill()
        parent.wait(timeout=10.0)
        parent.stdout.close()
    assert _wait_until_gone({child}, timeout_s=5.0) == []


def test_a_worker_whose_parent_is_already_gone_exits_at_once() -> None:
    """The parent may die before the worker's initializer runs (prctl then never fires)."""
    code = (
        "import os, time; from swqp.campaign.backends import _end_with_parent; "
        "_end_with_parent(os.getppid() + 1); time.sleep(60)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert (done.returncode, done.stderr) == (1, "")


def test_a_symlink_to_the_output_cannot_get_a_second_writer(tmp_path, monkeypatch, capsys):
    """The lock is taken on the resolved path: a link to the file, or a path through
    a linked folder, is the same file and gets the same lock."""
    from swqp.campaign.runner import _lock_output
    from swqp.cli import main

    out = tmp_path / "rows.jsonl"
    link = tmp_path / "link.jsonl"
    link.symlink_to(out)
    (tmp_path / "alias").symlink_to(tmp_path, target_is_directory=True)
    monkeypatch.setattr(runner_module, "run_episode", _fake_episode)
    refused = f"another campaign is writing to {out.resolve()}; wait for it or use another --out"
    first = _lock_output(out)
    try:
        for other in (link, tmp_path / "alias" / "rows.jsonl"):
            with pytest.raises(CampaignError, match=re.escape(refused)):
                run_campaign(other, ["test"], 1, ["raw+qp"], workers=1, progress=False)
        argv = ["campaign", "--out", str(link), "--n", "1", "--families", "test"]
        assert main([*argv, "--methods", "raw+qp", "--workers", "1", "--no-progress"]) == 1
        assert capsys.readouterr().err == f"error: {refused}\n"
    finally:
        first.close()
    assert not out.exists() and not (tmp_path / "link.jsonl.lock").exists()
    result = run_campaign(link, ["test"], 1, ["raw+qp"], workers=1, progress=False)
    assert result.ran == 1 and result.path == out.resolve()
    assert link.is_symlink() and len(out.read_text().splitlines()) == 1


def test_failures_are_classified_by_what_the_controller_reported() -> None:
    from swqp.campaign.stats import failure_class, format_failures

    base = {"family": "shelf", "method": "starworld+qp", "status": "ok", "final_error": 0.2}
    rows = [
        {**base, "seed": 0, "success": True, "statuses": {"ok": 10}},
        {**base, "seed": 1, "success": False, "statuses": {"ok": 5, "stagnation": 9}},
        {**base, "seed": 2, "success": False, "statuses": {"unreachable": 4, "stagnation": 1}},
        {**base, "seed": 3, "success": False, "statuses": {"ok": 40}},
        {**base, "seed": 4, "status": "error", "success": False},
    ]
    assert [failure_class(r) for r in rows] == [
        None, "local_minimum", "unreachable", "timeout", "error"
    ]  # fmt: skip
    text = format_failures(rows)
    assert "4 failed" in text and "local_minimum 1 (e.g. seed 1)" in text
    assert "unreachable 1 (e.g. seed 2)" in text and "error 1 (e.g. seed 4)" in text
    assert format_failures(rows[:1]) == "no failures"
