"""The QP's parts alone: the rate-limited joint box, the back-ends, the relaxation."""

from __future__ import annotations

import numpy as np
import pytest
import qpsolvers
from hypothesis import given, settings
from hypothesis import strategies as st

from swqp.config import PANDA_A_MAX
from swqp.errors import SolverError
from swqp.qp import (
    DistanceRows,
    JointBox,
    Objective,
    QpProblem,
    joint_box,
    make_backend,
    solve,
)

Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
V_MAX = np.array([2.175] * 4 + [2.61] * 3)
MARGIN = 0.05
DT = 0.01


def _box(q, qdot_prev, dt=DT, jerk=None, accel=None):
    return joint_box(q, qdot_prev, dt, Q_MIN, Q_MAX, V_MAX, PANDA_A_MAX, MARGIN, jerk, accel)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_zero_is_feasible_inside_limits(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(Q_MIN + MARGIN, Q_MAX - MARGIN)
    b = _box(q, np.zeros(7))
    assert np.all(b.lower <= 0.0) and np.all(b.upper >= 0.0)
    assert not b.pinned.any() and not b.recovering.any()


@pytest.mark.parametrize("dt", [1e-3, 0.01, 0.1])
def test_integrating_worst_case_never_crosses_limits(dt):
    """Push every joint at its bound toward a limit: each tick's command is within the
    rate limit of the last, and the joint stops before the margin band."""
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = rng.uniform(Q_MIN + MARGIN, Q_MAX - MARGIN)
        qdot = np.zeros(7)
        direction = rng.choice([-1.0, 1.0], size=7)
        for _ in range(int(6.0 / dt)):
            b = _box(q, qdot, dt)
            assert not b.pinned.any()
            new = np.where(direction > 0, b.upper, b.lower)
            assert np.all(np.abs(new - qdot) <= PANDA_A_MAX * dt + 1e-12)
            assert np.all(np.abs(new) <= V_MAX + 1e-12)
            qdot = new
            q = q + qdot * dt
            assert np.all(q >= Q_MIN + MARGIN - 1e-9) and np.all(q <= Q_MAX - MARGIN + 1e-9)


def test_rate_limit_relative_to_previous_command():
    q = 0.5 * (Q_MIN + Q_MAX)
    prev = np.full(7, 0.3)
    b = _box(q, prev)
    assert np.allclose(b.upper, np.minimum(prev + PANDA_A_MAX * DT, V_MAX))
    assert np.allclose(b.lower, prev - PANDA_A_MAX * DT)


@pytest.mark.parametrize("past", [0.0, 0.03, 0.05, 0.051])
def test_a_joint_in_its_margin_band_may_not_go_deeper_and_starts_gently(past):
    """Near (or up to 1e-3 past) a limit, from rest: no jump (the rate limit holds), no
    motion deeper into the band; the band is reported for the soft recovery."""
    q = 0.5 * (Q_MIN + Q_MAX)
    q[3] = Q_MIN[3] + MARGIN - past
    b = _box(q, np.zeros(7))
    assert b.upper[3] <= PANDA_A_MAX[3] * DT + 1e-12
    assert b.lower[3] >= -1e-12  # not toward the lower limit
    assert b.recovering[3] == (past > 0.0)
    assert b.band_depth[3] == pytest.approx(max(past, 0.0))


def test_a_joint_too_fast_for_its_limit_brakes_within_the_rate_limit():
    q = 0.5 * (Q_MIN + Q_MAX)
    q[0] = Q_MAX[0] - MARGIN - 1e-4  # at the margin, while moving fast toward the limit
    prev = np.zeros(7)
    prev[0] = 2.0
    b = _box(q, prev)
    assert b.pinned[0] and not b.pinned[1:].any()
    assert b.lower[0] == b.upper[0] == pytest.approx(2.0 - PANDA_A_MAX[0] * DT)


def test_jerk_limit_bounds_the_change_of_acceleration():
    q = 0.5 * (Q_MIN + Q_MAX)
    prev = np.zeros(7)
    jerk = np.full(7, 500.0)
    b = _box(q, prev, jerk=jerk, accel=np.zeros(7))
    assert np.allclose(b.upper, jerk * DT * DT)  # acceleration 0 -> at most jerk * dt
    b = _box(q, prev, jerk=jerk, accel=np.full(7, 10.0))
    assert np.allclose(b.upper, np.minimum(10.0 + 500.0 * DT, PANDA_A_MAX) * DT)
    assert np.allclose(b.lower, (10.0 - 500.0 * DT) * DT)


def _rows(D, rhs, cap=None):
    k = rhs.shape[0]
    cap = np.full(k, np.inf) if cap is None else cap
    return DistanceRows(D, rhs, np.zeros(k), cap, np.zeros(k, int), np.zeros(k, int))


def _random_problem(rng, k):
    J = rng.normal(size=(3, 7))
    v = rng.normal(size=3) * 0.2
    H = 2.0 * (J.T @ J + 1e-2 * np.eye(7))
    c = -2.0 * J.T @ v
    lower = -rng.uniform(0.1, 1.0, 7)
    upper = rng.uniform(0.1, 1.0, 7)
    D = rng.normal(size=(k, 7))
    rhs = -rng.uniform(0.0, 0.3, k)  # qdot = 0 feasible
    box = JointBox(lower, upper, np.zeros(7, bool), np.zeros(7))
    return QpProblem(Objective(H, c), box, _rows(D, rhs), 1e2)


@pytest.mark.parametrize("name", ["osqp", "proxqp"])
def test_backends_find_daqps_optimum_and_meet_constraints(name):
    rng = np.random.default_rng(3)
    backend = make_backend(name)
    daqp = make_backend("daqp")
    for trial in range(40):
        problem = _random_problem(rng, k=int(rng.integers(0, 20)))  # past OSQP's capacity
        a = solve(problem, backend)
        b = solve(problem, daqp)
        assert a.status == b.status == "optimal"
        box, rows = problem.residuals(a.qdot)
        assert box < 1e-5 and rows < 1e-5
        assert np.allclose(a.qdot, b.qdot, atol=1e-4), trial


def test_daqp_optimum_is_the_kkt_point():
    """Independent check of the default back-end: feasible, and the gradient is a
    non-negative combination of the active constraints' normals (KKT), with the
    multipliers found here by non-negative least squares."""
    from scipy.optimize import nnls

    rng = np.random.default_rng(8)
    for _ in range(30):
        problem = _random_problem(rng, 8)
        x = solve(problem, make_backend("daqp")).qdot
        box, rows = problem.residuals(x)
        assert box < 1e-9 and rows < 1e-9
        H, c = problem.objective.H, problem.objective.c
        D, r = problem.rows.matrix, problem.rows.rhs
        eye = np.eye(7)
        # active constraints as g(x) >= 0 with inward normals: rows, lower, upper bounds
        normals = [D[i] for i in np.flatnonzero(D @ x - r < 1e-8)]
        normals += [eye[j] for j in np.flatnonzero(x - problem.box.lower < 1e-8)]
        normals += [-eye[j] for j in np.flatnonzero(problem.box.upper - x < 1e-8)]
        gradient = H @ x + c
        if normals:
            _, residual = nnls(np.array(normals).T, gradient)
        else:
            residual = float(np.linalg.norm(gradient))
        assert residual < 1e-8


def test_slack_appears_only_when_rows_conflict():
    rng = np.random.default_rng(4)
    problem = _random_problem(rng, 2)
    D = problem.rows.matrix
    # two opposite rows demanding motion both ways: infeasible without slack
    conflicting = _rows(np.vstack([D[0], -D[0]]), np.array([0.1, 0.1]))
    hard = QpProblem(problem.objective, problem.box, conflicting, 1e4)
    solution = solve(hard, make_backend("daqp"))
    assert solution.status == "held"
    assert solution.slack.sum() == pytest.approx(0.2, abs=1e-4)


def test_slack_caps_hold_a_row_before_they_give_way():
    """The first relaxation keeps each row's slack within its cap; only when even that
    is infeasible are the caps lifted."""
    rng = np.random.default_rng(5)
    problem = _random_problem(rng, 0)
    d = rng.normal(size=7)
    # row 0 wants +0.1 along d and may give up to 0.1 (it then holds: d.qdot >= 0);
    # row 1 wants d.qdot <= -0.05 and may give anything
    rows = _rows(np.vstack([d, -d]), np.array([0.1, 0.05]), np.array([0.1, np.inf]))
    held = solve(QpProblem(problem.objective, problem.box, rows, 1e2), make_backend("daqp"))
    assert held.status == "held"
    assert held.slack[0] <= 0.1 + 1e-9
    assert d @ held.qdot >= -1e-9
    # now row 1 demands d.qdot <= -0.05 with no give: the caps cannot hold, and the
    # relaxation without them violates the two rows by the least total (0.15)
    rows = _rows(np.vstack([d, -d]), np.array([0.1, 0.05]), np.array([0.1, 0.0]))
    relaxed = solve(QpProblem(problem.objective, problem.box, rows, 1e2), make_backend("daqp"))
    assert relaxed.status == "relaxed"
    assert relaxed.slack.sum() == pytest.approx(0.15, abs=1e-6)


def test_rows_met_by_braking_hold_when_others_are_relaxed():
    """A relaxation slackens only rows that the hardest braking (here qdot = 0, in the
    box) would not meet: every row with r <= 0 holds exactly, and the relaxed QP is
    optimal among those that keep them (checked against DAQP on that QP written out).
    With a box that excludes qdot = 0, the rows braking meets hold."""
    rng = np.random.default_rng(12)
    for _ in range(40):
        base = _random_problem(rng, 0)
        d = rng.normal(size=7)
        D = np.vstack([d, -d, rng.normal(size=(6, 7))])
        rhs = np.r_[0.2, 0.2, -rng.uniform(0.0, 0.2, 6)]  # two conflicting rows, six easy
        problem = QpProblem(base.objective, base.box, _rows(D, rhs), 1e2)
        sol = solve(problem, make_backend("daqp"))
        assert sol.status in ("held", "relaxed")
        assert np.all(sol.slack[2:] == 0.0)
        assert np.all(D[2:] @ sol.qdot >= rhs[2:] - 1e-9)
        # the same QP written out: z = [qdot, s0, s1]
        H = np.zeros((9, 9))
        H[:7, :7] = base.objective.H
        H[7:, 7:] = 1e-2 * np.eye(2)
        c = np.r_[base.objective.c, 1e2, 1e2]
        G = np.hstack([D, np.r_[np.eye(2), np.zeros((6, 2))]])
        lb = np.r_[base.box.lower, 0.0, 0.0]
        ub = np.r_[base.box.upper, np.inf, np.inf]
        z = qpsolvers.solve_qp(H, c, -G, -rhs, lb=lb, ub=ub, solver="daqp")
        assert np.allclose(sol.qdot, z[:7], atol=1e-6)
        # a box above zero (the last command was fast): braking is its lower corner
        shifted = JointBox(base.box.lower + 1.2, base.box.upper + 1.2, base.box.pinned,
                           base.box.band_depth)  # fmt: skip
        brake = shifted.lower
        problem = QpProblem(base.objective, shifted, _rows(D, rhs), 1e2)
        sol = solve(problem, make_backend("daqp"))
        if sol.status in ("held", "relaxed"):
            met = D @ brake >= rhs
            assert np.all(sol.slack[met] == 0.0)
            assert np.all(D[met] @ sol.qdot >= rhs[met] - 1e-9)


def _hard_margin(problem):
    """The largest t with D qdot >= r + t inside the box (an LP, as a QP by DAQP)."""
    b = problem.box
    D, r = problem.rows.matrix, problem.rows.rhs
    nv = D.shape[1]
    P = np.diag(np.r_[np.full(nv, 1e-9), 1e-9])
    c = np.r_[np.zeros(nv), -1.0]
    G = np.hstack([-D, np.ones((D.shape[0], 1))])
    x = qpsolvers.solve_qp(
        P, c, G, -r, lb=np.r_[b.lower, -10.0], ub=np.r_[b.upper, 10.0], solver="daqp"
    )
    return float(x[-1])


@pytest.mark.parametrize("name", ["daqp", "osqp"])
def test_slack_is_used_exactly_when_the_hard_rows_are_infeasible(name):
    """Near the feasibility boundary: the hard optimum when the rows can be met, slack
    only when they cannot (decided independently by an LP on the same rows)."""
    rng = np.random.default_rng(11)
    backend = make_backend(name)
    seen = {"feasible": 0, "infeasible": 0}
    for _ in range(120):
        base = _random_problem(rng, 0)
        D = rng.normal(size=(3, 7))
        rhs = rng.uniform(0.2, 3.0) * rng.uniform(0.5, 1.0, 3)
        problem = QpProblem(base.objective, base.box, _rows(D, rhs), 1e2)
        margin = _hard_margin(problem)
        if abs(margin) < 1e-3:
            continue  # too close to call for either side
        solution = solve(problem, backend)
        assert solution.ok
        box, rows = problem.residuals(solution.qdot, solution.slack)
        assert box < 1e-5 and rows < 1e-5  # OSQP: ADMM to 1e-6, unpolished
        if margin > 0.0:
            seen["feasible"] += 1
            assert solution.status == "optimal"
        else:
            seen["infeasible"] += 1
            assert solution.slack.max() > 0.0
    assert min(seen.values()) >= 20, seen


def test_unknown_backend_is_a_clear_error():
    with pytest.raises(SolverError, match="not available"):
        make_backend("no-such-solver")
