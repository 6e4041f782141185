"""NEO, the peer method (swqp.peers.neo): it reaches goals, keeps the joint box and the
clearance, solves its QP exactly, and runs in the campaign on the same episodes."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
import scipy.sparse as sp

import swqp
from swqp.campaign import Episode, parse_method, plan_episodes, run_episode
from swqp.errors import InvalidInputError
from swqp.peers import NeoController, NeoParams, manipulability_jacobian, solve_neo
from swqp.peers.neo import controller as neo_module
from swqp.qp import joint_box

DT = 0.01


@pytest.fixture(scope="module")
def panda() -> swqp.Panda:
    return swqp.Panda()


@pytest.fixture(scope="module")
def neo(panda) -> NeoController:
    return NeoController(panda)


def _drive(robot, ctrl, q, goal, obstacles, ticks, **pose):
    """Euler-integrate the commands from ``q``; the last command and the final q."""
    ctrl.reset()
    cmd = None
    for _ in range(ticks):
        cmd = ctrl.step(q, goal, obstacles, DT, **pose)
        q = q + cmd.qdot * DT
    return cmd, q


def _manipulability(robot, q) -> float:
    robot.forward(q)
    jac = robot.ee_jacobian()
    return float(np.sqrt(np.linalg.det(jac @ jac.T)))


def test_manipulability_jacobian_matches_finite_differences(panda):
    rng = np.random.default_rng(0)
    h = 1e-6
    for _ in range(3):
        q = panda.q_nominal + rng.uniform(-0.4, 0.4, 7)
        panda.forward(q)
        m, grad = manipulability_jacobian(panda.ee_jacobian())
        assert m == pytest.approx(_manipulability(panda, q), rel=1e-12)
        numeric = np.array(
            [
                (_manipulability(panda, q + h * e) - _manipulability(panda, q - h * e)) / (2 * h)
                for e in np.eye(7)
            ]
        )
        assert np.allclose(grad, numeric, atol=1e-8)


def test_reaches_a_free_space_position_goal(panda, neo):
    q0 = panda.q_nominal.copy()
    panda.forward(q0)
    goal = panda.ee_position() + np.array([0.1, 0.25, -0.15])
    cmd, q = _drive(panda, neo, q0, goal, [], 400)
    panda.forward(q)
    assert np.linalg.norm(panda.ee_position() - goal) < 5e-3
    assert "goal_reached" in cmd.flags
    assert _manipulability(panda, q) > _manipulability(panda, q0), "it maximises m on the way"


def test_reaches_a_free_space_pose_goal(panda, neo):
    q0 = panda.q_nominal.copy()
    panda.forward(q0)
    goal = panda.ee_position() + np.array([0.05, -0.2, 0.1])
    angle = 0.5
    turn = np.array(  # 0.5 rad about the world x axis
        [[1, 0, 0], [0, np.cos(angle), -np.sin(angle)], [0, np.sin(angle), np.cos(angle)]]
    )
    rotation = turn @ panda.ee_rotation()
    _, q = _drive(panda, neo, q0, goal, [], 500, orientation=rotation)
    panda.forward(q)
    assert np.linalg.norm(panda.ee_position() - goal) < 5e-3
    cos = 0.5 * (np.trace(rotation.T @ panda.ee_rotation()) - 1.0)
    assert np.arccos(np.clip(cos, -1.0, 1.0)) < 0.02


def test_commands_stay_inside_the_joint_box(panda, neo):
    """From random states and previous velocities, every command lies in the box that
    swqp's other methods obey (rate limit, velocity limit, braking distance)."""
    rng = np.random.default_rng(1)
    cfg = neo.config
    margin = cfg.joint_margin_rad
    low, high = panda.q_min + margin, panda.q_max - margin
    ball = swqp.Sphere([0.45, 0.1, 0.45], 0.08)
    for _ in range(60):
        q = low + rng.random(7) * (high - low)
        previous = rng.uniform(-1.0, 1.0, 7) * panda.v_max
        goal = rng.uniform([0.2, -0.5, 0.1], [0.7, 0.5, 0.8])
        neo.reset()
        cmd = neo.step(q, goal, [ball], DT, qdot_measured=previous)
        box = joint_box(q, previous, DT, panda.q_min, panda.q_max, panda.v_max,
                        panda.a_max, margin)  # fmt: skip
        assert np.all(np.isfinite(cmd.qdot))
        assert np.all(cmd.qdot >= box.lower - 1e-12) and np.all(cmd.qdot <= box.upper + 1e-12)
        assert np.all(np.abs(cmd.qdot - previous) <= panda.a_max * DT + 1e-12)
    # driven at a goal beyond reach, the joints stay out of their margin bands
    _, q = _drive(panda, neo, panda.q_nominal.copy(), np.array([1.2, 0.0, 0.4]), [], 300)
    assert np.all(q >= low - 1e-6) and np.all(q <= high + 1e-6)


def test_keeps_the_clearance_from_a_sphere_in_simulation(panda):
    """MuJoCo, real distances: the links pass a ball by the path and stay d_s from it."""
    q0 = panda.q_nominal.copy()
    panda.forward(q0)
    x0 = panda.ee_position().copy()
    ball = swqp.Sphere(x0 + np.array([0.0, 0.17, 0.0]), 0.05)
    scenario = swqp.Scenario("neo-ball", "", q0, x0 + np.array([0.0, 0.35, -0.1]), [ball],
                             timeout_s=3.0)  # fmt: skip
    config = scenario.controller_config()
    result = swqp.simulate(scenario, controller=NeoController(panda, config=config))
    d_s = config.link_clearance_m
    assert d_s - 1e-3 <= result.min_clearance < d_s + 0.02, "the dampers held it near d_s"
    assert result.success
    assert result.joint_limit_violation == 0.0


@pytest.mark.filterwarnings("ignore:The default value of raise_error:PendingDeprecationWarning")
def test_qp_optimum_matches_an_independent_osqp_solve(panda, neo):
    """The paper's QP (equality with slack, dampers, bounds) solved by OSQP through
    qpsolvers gives DAQP's optimum."""
    q0 = panda.q_nominal.copy()
    panda.forward(q0)
    x0 = panda.ee_position().copy()
    ball = swqp.Sphere(x0 + np.array([0.0, 0.17, 0.0]), 0.05)
    _drive(panda, neo, q0, x0 + np.array([0.0, 0.35, -0.1]), [ball], 60,
           orientation=panda.ee_rotation())  # fmt: skip
    problem = neo.last_problem
    assert problem.b_eq.shape == (6,) and problem.A_in.shape[0] > 0
    ours, _, status = solve_neo(problem)
    assert status == "optimal"
    theirs = qpsolvers.solve_qp(
        sp.csc_matrix(problem.Q), problem.c, sp.csc_matrix(problem.A_in), problem.b_in,
        sp.csc_matrix(problem.A_eq), problem.b_eq,
        problem.lower, problem.upper, solver="osqp", eps_abs=1e-10, eps_rel=1e-10,
        max_iter=200000, polishing=True, verbose=False,
    )  # fmt: skip
    assert theirs is not None
    assert np.allclose(ours, theirs, atol=1e-6)
    assert max(problem.residuals(ours)) < 1e-9


def test_an_obstacle_faster_than_the_arm_relaxes_the_dampers_instead_of_braking(panda, neo):
    """A ball thrown at the elbow faster than the joint box lets it yield: the rows that
    braking misses take slack (swqp's relaxation), the arm keeps moving away, no brake."""
    q = panda.q_nominal.copy()
    panda.forward(q)
    p0, p1 = panda.capsule_segments()
    elbow = 0.5 * (p0[4] + p1[4])
    velocity = np.array([0.0, -1.5, 0.0])
    start = elbow - 0.45 * velocity / np.linalg.norm(velocity)
    goal = panda.ee_position()
    neo.reset()
    flags = set()
    for k in range(40):
        ball = swqp.Sphere(start + velocity * k * DT, 0.06, velocity=velocity)
        cmd = neo.step(q, goal, [ball], DT)
        flags.update(cmd.flags)
        assert "solver_failure" not in cmd.flags
        q = q + cmd.qdot * DT
    assert "distance_slack" in flags
    assert neo.last_step.status in ("optimal", "held", "relaxed")


def test_a_failed_solve_brakes_within_the_box(panda, monkeypatch):
    ctrl = NeoController(panda)
    q = panda.q_nominal.copy()
    panda.forward(q)
    goal = panda.ee_position() + np.array([0.0, 0.3, 0.0])
    for _ in range(20):  # get moving
        previous = ctrl.step(q, goal, [], DT).qdot
        q = q + previous * DT
    assert np.abs(previous).max() > 0.05
    monkeypatch.setattr(neo_module, "solve_neo", lambda p: (None, np.zeros(0), "failed: test"))
    for _ in range(40):
        cmd = ctrl.step(q, goal, [], DT)
        assert cmd.flags[0] == "solver_failure"
        assert np.all(np.abs(cmd.qdot) <= np.abs(previous) + 1e-12), "it brakes"
        previous = cmd.qdot
        q = q + cmd.qdot * DT
    assert np.abs(previous).max() < 1e-12, "at rest after braking"


@pytest.mark.parametrize(
    ("q", "goal", "dt", "obstacles", "match"),
    [
        (np.full(7, np.nan), np.zeros(3), DT, [], "q contains NaN"),
        (np.zeros(6), np.zeros(3), DT, [], "q must have length 7"),
        (None, np.array([0.5, np.inf, 0.3]), DT, [], "goal contains NaN or inf"),
        (None, np.zeros(3), 0.0, [], "dt must be"),
        (None, np.zeros(3), DT, "sphere", "list of swqp obstacles"),
        (None, np.zeros(3), DT, [(0.5, 0.0, 0.5)], "not an swqp obstacle"),
    ],
)
def test_bad_input_is_a_clear_error(panda, neo, q, goal, dt, obstacles, match):
    q = panda.q_nominal if q is None else q
    with pytest.raises(InvalidInputError, match=match):
        neo.step(q, goal, obstacles, dt)


@pytest.mark.parametrize(
    ("field", "value"),
    [("servo_gain", 0.0), ("min_error", -1.0), ("max_slack", np.inf), ("damper_gain_mps", "1")],
)
def test_bad_params_are_clear_errors(field, value):
    with pytest.raises(InvalidInputError, match=field):
        NeoParams(**{field: value})


def test_the_campaign_runs_neo_on_the_same_episodes():
    assert parse_method("neo") == ("neo", "neo")
    plan = plan_episodes(["test"], range(2), ["neo", "raw+qp"])
    assert {(e.seed, e.method) for e in plan} == {
        (s, m) for s in range(2) for m in ("neo", "raw+qp")
    }
    row = run_episode(Episode("test", 0, "neo"), timeout_s=0.5)
    assert row["status"] == "ok", row.get("traceback")
    assert row["mode"] == "neo" and row["step_hist"]
