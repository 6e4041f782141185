"""The QP's parts alone: joint-limit box, back-ends, residual check."""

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
    JointBounds,
    Objective,
    OsqpWorkspace,
    QpProblem,
    QpsolversBackend,
    joint_velocity_bounds,
    make_backend,
)

Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
V_MAX = np.array([2.175] * 4 + [2.61] * 3)
MARGIN = 0.05
DT = 0.01


def _bounds(q, qdot_prev):
    return joint_velocity_bounds(q, qdot_prev, DT, Q_MIN, Q_MAX, V_MAX, PANDA_A_MAX, MARGIN, 0.5)


@settings(max_examples=200, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_zero_is_feasible_inside_limits(seed):
    rng = np.random.default_rng(seed)
    q = rng.uniform(Q_MIN + MARGIN, Q_MAX - MARGIN)
    b = _bounds(q, np.zeros(7))
    assert np.all(b.lower <= 0.0) and np.all(b.upper >= 0.0)
    assert not np.any(b.relaxed)


def test_integrating_worst_case_never_crosses_limits():
    """Push every joint at its bound toward a limit, with acceleration: it stops inside."""
    rng = np.random.default_rng(1)
    for _ in range(20):
        q = rng.uniform(Q_MIN + MARGIN, Q_MAX - MARGIN)
        qdot = np.zeros(7)
        direction = rng.choice([-1.0, 1.0], size=7)
        for _ in range(600):
            b = _bounds(q, qdot)
            qdot = np.where(direction > 0, b.upper, b.lower)
            assert np.all(np.abs(qdot) <= V_MAX + 1e-12)
            q = q + qdot * DT
            assert np.all(q >= Q_MIN + MARGIN - 1e-9) and np.all(q <= Q_MAX - MARGIN + 1e-9)


def test_acceleration_bound_relative_to_previous_command():
    q = 0.5 * (Q_MIN + Q_MAX)
    prev = np.full(7, 0.3)
    b = _bounds(q, prev)
    assert np.allclose(b.upper, np.minimum(prev + PANDA_A_MAX * DT, V_MAX))
    assert np.allclose(b.lower, prev - PANDA_A_MAX * DT)


def test_conflict_relaxes_acceleration_and_flags_it():
    q = 0.5 * (Q_MIN + Q_MAX)
    q[0] = Q_MAX[0] - MARGIN - 1e-4  # at the margin, while moving fast toward the limit
    prev = np.zeros(7)
    prev[0] = 2.0
    b = _bounds(q, prev)
    assert b.relaxed[0] and not np.any(b.relaxed[1:])
    assert b.upper[0] <= 1e-2 * 0.5 / DT + 1e-12  # the position bound holds
    assert b.lower[0] <= b.upper[0]


def _random_problem(rng, k):
    J = rng.normal(size=(3, 7))
    v = rng.normal(size=3) * 0.2
    H = 2.0 * (J.T @ J + 1e-2 * np.eye(7))
    c = -2.0 * J.T @ v
    lower = -rng.uniform(0.1, 1.0, 7)
    upper = rng.uniform(0.1, 1.0, 7)
    D = rng.normal(size=(k, 7))
    rhs = -rng.uniform(0.0, 0.3, k)  # qdot = 0 feasible
    rows = DistanceRows(D, rhs, np.zeros(k), np.zeros(k, int), np.zeros(k, int))
    return QpProblem(Objective(H, c), JointBounds(lower, upper, np.zeros(7, bool)), rows, 1e2)


def test_osqp_workspace_matches_daqp_and_meets_constraints():
    rng = np.random.default_rng(3)
    osqp_ws = OsqpWorkspace(7, 1e-7, 1e-7, 4000, capacity=4)
    daqp = QpsolversBackend("daqp")
    for trial in range(60):
        problem = _random_problem(rng, k=int(rng.integers(0, 12)))  # grows past capacity
        a = osqp_ws.solve(problem)
        b = daqp.solve(problem)
        assert a.ok and b.ok
        box, rows = problem.residuals(a.qdot, a.slack)
        assert box < 1e-5 and rows < 1e-5
        assert a.slack < 1e-5, "qdot = 0 is feasible, so no slack is needed"
        assert np.allclose(a.qdot, b.qdot, atol=1e-4), trial
    assert osqp_ws.capacity >= 11


def test_slack_appears_only_when_rows_conflict():
    rng = np.random.default_rng(4)
    problem = _random_problem(rng, 2)
    rows = problem.distances
    # two opposite rows demanding motion both ways: infeasible without slack
    D = np.vstack([rows.matrix[0], -rows.matrix[0]])
    conflicting = DistanceRows(D, np.array([0.1, 0.1]), rows.distance, rows.capsule, rows.obstacle)
    hard = QpProblem(problem.objective, problem.bounds, conflicting, 1e4)
    solution = OsqpWorkspace(7, 1e-7, 1e-7, 4000).solve(hard)
    assert solution.ok
    assert solution.slack == pytest.approx(0.1, abs=1e-4)


def _near_conflict_problem(rng, demand):
    """Rows asking the arm to move away along three random directions at once.

    ``demand`` scales the right-hand sides: small ones fit in the joint box,
    large ones do not; in between the hard rows are barely feasible.
    """
    problem = _random_problem(rng, 0)
    D = rng.normal(size=(3, 7))
    rhs = demand * rng.uniform(0.5, 1.0, 3)
    rows = DistanceRows(D, rhs, np.zeros(3), np.zeros(3, int), np.zeros(3, int))
    return QpProblem(problem.objective, problem.bounds, rows, 1e2)


def _hard_feasible(problem):
    """The largest margin t of D qdot >= r + t inside the box (an LP, by DAQP on a QP)."""
    b = problem.bounds
    D, r = problem.distances.matrix, problem.distances.rhs
    nv = D.shape[1]
    P = np.diag(np.r_[np.full(nv, 1e-9), 1e-9])
    c = np.r_[np.zeros(nv), -1.0]
    G = np.hstack([-D, np.ones((D.shape[0], 1))])
    x = qpsolvers.solve_qp(
        P, c, G, -r, lb=np.r_[b.lower, -10.0], ub=np.r_[b.upper, 10.0], solver="daqp"
    )
    return float(x[-1])


def test_slack_is_used_exactly_when_the_hard_rows_are_infeasible():
    """Near the feasibility boundary: slack 0 and the hard optimum when the rows can be met,
    positive slack only when they cannot (decided here by an LP on the same rows)."""
    rng = np.random.default_rng(11)
    ws = OsqpWorkspace(7, 1e-4, 1e-4, 4000)  # the controller's tolerances
    daqp = QpsolversBackend("daqp")
    seen = {"feasible": 0, "infeasible": 0}
    for _ in range(120):
        problem = _near_conflict_problem(rng, rng.uniform(0.2, 3.0))
        margin = _hard_feasible(problem)
        if abs(margin) < 1e-3:
            continue  # too close to call for either side
        solution = ws.solve(problem)
        assert solution.ok
        box, rows = problem.residuals(solution.qdot, solution.slack)
        assert box < 1e-6 and rows < 1e-6
        if margin > 0.0:
            seen["feasible"] += 1
            assert solution.slack < 1e-12
            hard = QpProblem(problem.objective, problem.bounds, problem.distances, 1e9)
            assert np.allclose(solution.qdot, daqp.solve(hard).qdot, atol=1e-6)
        else:
            seen["infeasible"] += 1
            assert solution.slack > 0.0
    assert min(seen.values()) >= 20, seen


def test_polish_ends_the_solve_once_the_active_set_is_right():
    """A one-iteration cap still gives the exact optimum when the polish certifies it,
    and nothing when it cannot (then the caller falls back)."""
    rng = np.random.default_rng(12)
    exact = QpsolversBackend("daqp")
    certified = 0
    for _ in range(20):
        problem = _random_problem(rng, k=6)
        capped = OsqpWorkspace(7, 1e-4, 1e-4, max_iter=1).solve(problem)
        if capped.ok:
            certified += 1
            assert np.allclose(capped.qdot, exact.solve(problem).qdot, atol=1e-8)
        else:
            assert np.all(capped.qdot == 0.0)
    assert certified >= 5


def test_compiled_polish_is_the_numpy_polish():
    """The compiled active-set polish gives the numpy reference's answer, bit for bit
    (the same LAPACK solves), from early and late ADMM iterates, certified or not."""
    import osqp
    import scipy.sparse as sp

    from swqp.qp.solver import _polish, _polish_numpy

    rng = np.random.default_rng(14)
    outcomes = {"certified": 0, "not": 0}
    for _ in range(40):
        problem = _near_conflict_problem(rng, rng.uniform(0.2, 3.0))
        H, c = problem.objective.H, problem.objective.c
        D, r = problem.distances.matrix, problem.distances.rhs
        A = np.vstack([np.eye(7), D])
        lower = np.r_[problem.bounds.lower, r]
        upper = np.r_[problem.bounds.upper, np.full(r.shape[0], 1e30)]
        for iterations in (2, 10, 50):
            solver = osqp.OSQP()
            solver.setup(
                sp.csc_matrix(np.triu(H)),
                c,
                sp.csc_matrix(A),
                lower,
                upper,
                verbose=False,
                max_iter=iterations,
                polishing=False,
            )
            res = solver.solve(raise_error=False)
            args = (H, c, A, lower, upper, res.x, res.y)
            a, b = _polish(*args), _polish_numpy(*args)
            assert (a is None) == (b is None)
            if a is None:
                outcomes["not"] += 1
                continue
            outcomes["certified"] += 1
            np.testing.assert_array_equal(a[0], b[0])
            np.testing.assert_array_equal(a[1], b[1])
    assert min(outcomes.values()) >= 5, outcomes


def test_farkas_certificate_is_checked_not_trusted():
    """The infeasibility proof holds for conflicting rows and fails for compatible ones."""
    rng = np.random.default_rng(13)
    problem = _random_problem(rng, 1)
    d = problem.distances.matrix[0]
    for rhs, infeasible in (([0.2, 0.2], True), ([-0.2, -0.2], False)):
        rows = DistanceRows(
            np.vstack([d, -d]), np.array(rhs), np.zeros(2), np.zeros(2, int), np.zeros(2, int)
        )
        ws = OsqpWorkspace(7, 1e-4, 1e-4, 4000)
        solution = ws.solve(QpProblem(problem.objective, problem.bounds, rows, 1e2))
        assert solution.ok
        assert (solution.slack > 0.0) == infeasible
        if infeasible:
            assert solution.slack == pytest.approx(0.2, abs=1e-6)


def _drifting(problem, rng, scale):
    """``problem`` with its data moved a little, as from one control tick to the next."""
    o, b, d = problem.objective, problem.bounds, problem.distances
    rows = DistanceRows(
        d.matrix + scale * rng.normal(size=d.matrix.shape),
        d.rhs + scale * rng.normal(size=d.rhs.shape),
        d.distance,
        d.capsule,
        d.obstacle,
    )
    objective = Objective(o.H, o.c + scale * rng.normal(size=o.c.shape))
    return QpProblem(objective, b, rows, problem.slack_weight)


def _binding_problem(rng, k):
    """``k`` random rows that bind at the optimum, met with a margin inside the box."""
    while True:
        base = _random_problem(rng, 0)
        D = rng.normal(size=(k, 7))
        rows = DistanceRows(
            D, rng.uniform(0.1, 0.6, k), np.zeros(k), np.zeros(k, int), np.zeros(k, int)
        )
        problem = QpProblem(base.objective, base.bounds, rows, 1e2)
        if _hard_feasible(problem) > 0.05:
            return problem


def test_last_active_set_ends_a_smooth_sequence_without_osqp():
    """Ticks of a smooth motion end on the last answer's active set (no OSQP iteration),
    with the exact optimum; a jump falls back to OSQP, warm started from that answer."""
    from swqp.qp.solver import _GUESSED

    rng = np.random.default_rng(21)
    ws = OsqpWorkspace(7, 1e-4, 1e-4, 4000)  # the controller's tolerances
    exact = QpsolversBackend("daqp")
    outcomes = {"guessed": 0, "jump solved by OSQP": 0}
    for _ in range(12):
        problem = _binding_problem(rng, 7)  # a jump: new rows, new objective
        for tick in range(10):
            solution = ws.solve(problem)
            assert solution.ok and solution.slack < 1e-12
            assert max(problem.residuals(solution.qdot, solution.slack)) < 1e-9
            hard = QpProblem(problem.objective, problem.bounds, problem.distances, 1e9)
            np.testing.assert_allclose(solution.qdot, exact.solve(hard).qdot, atol=1e-7)
            if solution.status == _GUESSED:
                assert solution.iterations == 0
                outcomes["guessed"] += 1
            elif tick == 0:
                assert solution.iterations > 0
                outcomes["jump solved by OSQP"] += 1
            problem = _drifting(problem, rng, 1e-4)
    assert outcomes["guessed"] >= 90 and outcomes["jump solved by OSQP"] >= 4, outcomes


def test_slack_continues_on_the_last_active_set():
    """Conflicting rows tick after tick: the relaxed problem is polished from the last
    answer (Farkas-checked) instead of first iterating on the infeasible hard one; when
    the rows become compatible again, a relaxed answer that still uses the slack is not
    taken (the hard optimum is)."""
    from swqp.qp.solver import _GUESSED

    rng = np.random.default_rng(22)
    problem = _random_problem(rng, 1)
    d = problem.distances.matrix[0]
    ws = OsqpWorkspace(7, 1e-4, 1e-4, 4000)
    for tick in range(10):
        demand = 0.2 + 0.01 * tick
        rows = DistanceRows(
            np.vstack([d, -d]),
            np.array([demand, demand]),
            np.zeros(2),
            np.zeros(2, int),
            np.zeros(2, int),
        )
        solution = ws.solve(QpProblem(problem.objective, problem.bounds, rows, 1e2))
        assert solution.ok
        assert solution.slack == pytest.approx(demand, abs=1e-6)
        assert (solution.status == _GUESSED) == (tick > 0), (tick, solution.status)
    # compatible rows, and a slack so cheap that the relaxation would rather use it
    rows = DistanceRows(
        np.vstack([d, -d]),
        np.array([0.2, -0.3]),
        np.zeros(2),
        np.zeros(2, int),
        np.zeros(2, int),
    )
    cheap = QpProblem(problem.objective, problem.bounds, rows, 1e-6)
    assert QpsolversBackend("daqp").solve(cheap).slack > 0.01  # the relaxation's optimum
    solution = ws.solve(cheap)
    assert solution.ok and solution.slack < 1e-9
    hard = QpProblem(problem.objective, problem.bounds, rows, 1e9)
    np.testing.assert_allclose(solution.qdot, QpsolversBackend("daqp").solve(hard).qdot, atol=1e-6)


def test_unknown_backend_is_a_clear_error():
    with pytest.raises(SolverError, match="not available"):
        make_backend("no-such-solver", 7, 1e-6, 1e-6, 100)
