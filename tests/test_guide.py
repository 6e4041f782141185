"""The global guide (swqp.guide): plans, the worker, and a guided controller."""

from __future__ import annotations

import os
import sys
import time

import numpy as np
import pytest

from swqp import ControllerConfig, InvalidInputError
from swqp.campaign import run_campaign
from swqp.campaign.generators import generate
from swqp.campaign.stats import format_guide
from swqp.campaign.workcell_families import WORKCELL_FAMILIES
from swqp.controller import Controller
from swqp.metrics import capsule_clearance
from swqp.qp.tasks import rotation_error
from swqp.robots import Panda

pytest.importorskip("ompl", reason="the global guide needs the extra swqp[guide] (OMPL)")

from swqp.guide import FLAG_GUIDE_ASKED, FLAG_GUIDED, PlanRequest, plan  # noqa: E402
from swqp.guide.worker import WORKER_NICENESS, shared_worker  # noqa: E402


@pytest.fixture(scope="module")
def robot() -> Panda:
    return Panda()


def _request(scenario, clearance=0.03, time_s=1.0) -> PlanRequest:
    return PlanRequest(
        q_start=np.asarray(scenario.start_q, dtype=float),
        goal=np.asarray(scenario.goal, dtype=float),
        rotation=scenario.goal_rotation,
        obstacles=tuple(o for o, _ in scenario.obstacles),
        clearance_m=clearance,
        self_clearance_m=0.01,
        joint_margin_rad=0.05,
        time_s=time_s,
        seed=0,
    )


@pytest.mark.parametrize("family,seed", [("shelf", 0), ("cage", 1)])
def test_plan_is_collision_free_and_ends_at_the_goal_pose(robot, family, seed):
    scenario = generate(family, seed)
    request = _request(scenario)
    answer = plan(robot, request)
    assert answer.found, answer.reason
    path = answer.path
    assert np.allclose(path[0], request.q_start)
    assert np.abs(np.diff(path, axis=0)).max() <= 0.05 + 1e-9
    assert (path >= robot.q_min + 0.05 - 1e-9).all() and (path <= robot.q_max - 0.05 + 1e-9).all()
    obstacles = [o for o, _ in scenario.obstacles]
    # every waypoint keeps the clearance the path was planned with (the metric of swqp.simulate)
    for q in path:
        robot.forward(q)
        p0, p1 = robot.capsule_segments()
        gap = capsule_clearance(p0, p1, robot.capsule_radii, obstacles)
        assert gap >= answer.clearance_m - 1e-6
    robot.forward(path[-1])
    assert np.linalg.norm(robot.ee_position() - request.goal) < 3e-3
    assert np.linalg.norm(rotation_error(request.rotation, robot.ee_rotation())) < 0.03
    assert np.allclose(answer.tool[-1], robot.ee_position())


def test_plan_reports_an_unreachable_goal(robot):
    scenario = generate("table", 0)
    request = _request(scenario)
    far = PlanRequest(**{**request.__dict__, "goal": np.array([2.0, 0.0, 0.5])})
    answer = plan(robot, far)
    assert not answer.found and answer.reason == "no_goal_configuration"


def test_guide_needs_the_extra(monkeypatch, robot):
    monkeypatch.setitem(sys.modules, "ompl", None)  # import ompl raises ImportError
    with pytest.raises(InvalidInputError, match=r"swqp\[guide\]"):
        Controller(robot, config=ControllerConfig(guide="ompl"))


def test_guide_name_is_checked():
    with pytest.raises(InvalidInputError, match="guide"):
        ControllerConfig(guide="rrt")


def test_tick_does_not_wait_for_the_plan(robot):
    scenario = generate("shelf", 0)
    controller = Controller(robot, config=scenario.controller_config(guide="ompl"))
    q = np.asarray(scenario.start_q, dtype=float)
    obstacles = scenario.obstacles_at(0.0)
    cmd = controller.step(q, scenario.goal, obstacles, 0.01, orientation=scenario.goal_rotation)
    assert FLAG_GUIDE_ASKED in cmd.flags and controller.guide.pending
    assert np.isfinite(cmd.qdot).all()
    controller.guide.wait(timeout=120.0)
    cmd = controller.step(q, scenario.goal, obstacles, 0.01, orientation=scenario.goal_rotation)
    assert FLAG_GUIDED in cmd.flags and not controller.guide.pending
    assert controller.guide.counters["found"] == 1


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_the_worker_leaves_the_cpu_to_the_control_loop(robot):
    """The planner runs niced, its math libraries on one thread: on a 2-core machine a
    BLAS pool or a planner at the loop's priority took the loop's core for a 4 ms slice."""
    scenario = generate("table", 0)
    controller = Controller(robot, config=scenario.controller_config(guide="ompl"))
    q = np.asarray(scenario.start_q, dtype=float)
    controller.step(q, scenario.goal, scenario.obstacles_at(0.0), 0.01)
    controller.guide.wait(timeout=120.0)  # answered: the worker is past its start
    pid = shared_worker()._process.pid
    expected = min(os.getpriority(os.PRIO_PROCESS, 0) + WORKER_NICENESS, 19)
    assert os.getpriority(os.PRIO_PROCESS, pid) == expected
    with open(f"/proc/{pid}/environ", "rb") as f:
        env = dict(e.split(b"=", 1) for e in f.read().split(b"\0") if b"=" in e)
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        assert env[name.encode()] == os.environ.get(name, "1").encode()


def test_a_dead_worker_is_reported_and_replaced(robot):
    scenario = generate("table", 1)
    controller = Controller(robot, config=scenario.controller_config(guide="ompl"))
    q = np.asarray(scenario.start_q, dtype=float)
    obstacles = scenario.obstacles_at(0.0)
    worker = shared_worker()
    worker._process.kill()
    worker._process.wait()
    cmd = controller.step(q, scenario.goal, obstacles, 0.01)
    assert np.isfinite(cmd.qdot).all()
    for _ in range(200):  # seen once the reader thread has met the closed pipe
        cmd = controller.step(q, scenario.goal, obstacles, 0.01)
        assert np.isfinite(cmd.qdot).all()
        if "worker_died" in controller.guide.failures:
            break
        time.sleep(0.01)
    assert "worker_died" in controller.guide.failures
    controller.reset()
    controller.step(q, scenario.goal, obstacles, 0.01)  # a new goal: asked of a new worker
    controller.guide.wait(timeout=120.0)
    controller.step(q, scenario.goal, obstacles, 0.01)
    assert controller.guide.counters["found"] >= 1


def test_small_guided_campaign_of_every_work_cell_family(tmp_path):
    """The issue's CI campaign: seed 0 of every work-cell family, guided, run to the end
    on a process pool: the shelf, the table, the cage, the cell, the pick from under the
    table and the shelf with a ball sweeping across its front (the plan does not know the
    ball: the reactive layer steps out of its way). Each reaches its pose goal without a
    collision or a joint-limit violation, on a path the guide found."""
    result = run_campaign(
        tmp_path / "guided.jsonl", list(WORKCELL_FAMILIES), 1, ["starworld+qp+guide"],
        workers=2, progress=False,
    )  # fmt: skip
    assert sorted(r["family"] for r in result.rows) == sorted(WORKCELL_FAMILIES)
    for row in result.rows:
        assert row["status"] == "ok", (row["family"], row.get("error"))
        assert row["success"] and not row["collision"], row["family"]
        assert row["final_orientation_error"] < 0.1, row["family"]
        assert row["guide_counts"]["found"] >= 1, row["family"]
        assert row["joint_limit_violation"] == 0.0, row["family"]
    assert "plans asked" in format_guide(result.rows)


def test_a_new_obstacle_or_one_come_to_rest_asks_for_a_new_plan(robot):
    from swqp import Sphere  # noqa: PLC0415

    scenario = generate("table", 2)
    controller = Controller(robot, config=scenario.controller_config(guide="ompl"))
    q = np.asarray(scenario.start_q, dtype=float)
    obstacles = scenario.obstacles_at(0.0)
    goal = scenario.goal
    controller.step(q, goal, obstacles, 0.01)
    controller.guide.wait(timeout=120.0)
    assert FLAG_GUIDED in controller.step(q, goal, obstacles, 0.01).flags
    ball = Sphere(goal + np.array([0.0, 0.0, 0.3]), 0.05)
    cmd = controller.step(q, goal, [*obstacles, ball], 0.01)  # an obstacle more
    assert FLAG_GUIDE_ASKED in cmd.flags
    controller.guide.wait(timeout=120.0)
    asked = controller.guide.counters["asked"]
    for _ in range(5):  # the ball moves, then stays where it stopped
        ball = ball.moved_to(ball.center + np.array([0.01, 0.0, 0.0]))
        assert FLAG_GUIDE_ASKED not in controller.step(q, goal, [*obstacles, ball], 0.01).flags
    flags = [controller.step(q, goal, [*obstacles, ball], 0.01).flags for _ in range(110)]
    assert sum(FLAG_GUIDE_ASKED in f for f in flags) == 1  # once, when it has kept still 1 s
    assert controller.guide.counters["asked"] == asked + 1
