"""The QP's parts alone: joint-limit box, back-ends, residual check."""

from __future__ import annotations

from pathlib import Path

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


@pytest.mark.parametrize("dual", [True, False], ids=["dual active set", "osqp only"])
def test_osqp_workspace_matches_daqp_and_meets_constraints(dual):
    rng = np.random.default_rng(3)
    osqp_ws = OsqpWorkspace(7, 1e-7, 1e-7, 4000, capacity=4, active_set_start=dual)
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


@pytest.mark.parametrize("dual", [True, False], ids=["dual active set", "osqp only"])
def test_slack_is_used_exactly_when_the_hard_rows_are_infeasible(dual):
    """Near the feasibility boundary: slack 0 and the hard optimum when the rows can be met,
    positive slack only when they cannot (decided here by an LP on the same rows)."""
    rng = np.random.default_rng(11)
    ws = OsqpWorkspace(7, 1e-4, 1e-4, 4000, active_set_start=dual)  # the controller's tolerances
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


@pytest.mark.parametrize("dual", [True, False], ids=["dual active set", "osqp only"])
def test_smooth_sequences_and_jumps_end_at_the_exact_optimum(dual):
    """Ticks of a smooth motion, and jumps (new rows, new objective): the dual active-set
    method from the last answer ends them without OSQP, at the exact optimum; with the
    method off (``active_set_start=False``), OSQP solves every tick, warm started, to
    the same optimum."""
    from swqp.qp.solver import _GUESSED

    rng = np.random.default_rng(21)
    ws = OsqpWorkspace(7, 1e-4, 1e-4, 4000, active_set_start=dual)
    exact = QpsolversBackend("daqp")
    outcomes = {"without osqp": 0, "jump without osqp": 0, "osqp": 0}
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
                outcomes["without osqp"] += 1
                outcomes["jump without osqp"] += tick == 0
            else:
                assert solution.iterations > 0
                outcomes["osqp"] += 1
            problem = _drifting(problem, rng, 1e-4)
    if dual:
        assert outcomes["without osqp"] >= 114 and outcomes["jump without osqp"] >= 10, outcomes
    else:
        assert outcomes["osqp"] == 120, outcomes


def test_slack_continues_on_the_last_active_set():
    """Conflicting rows tick after tick: the relaxed problem is solved from the last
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
        # the first tick too: the dual method proves the hard rows infeasible
        assert solution.status == _GUESSED, (tick, solution.status)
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


def test_dual_active_set_is_the_optimum_or_a_true_infeasibility_proof():
    """The compiled dual active-set method against DAQP on random strictly convex QPs
    (a box, one- and two-sided rows, a variable fixed like the hard problem's slack), from
    an empty start and from random guesses: its optimum is DAQP's, and it calls a
    problem infeasible only when DAQP finds no solution either."""
    from swqp._kernels import DUAL_INFEASIBLE, DUAL_OPTIMAL, dual_active_set

    rng = np.random.default_rng(5)
    seen = {DUAL_OPTIMAL: 0, DUAL_INFEASIBLE: 0}
    for trial in range(400):
        n, k = 8, int(rng.integers(0, 25))
        R = rng.normal(size=(n, n))
        P = R @ R.T + 1e-2 * np.eye(n)
        c = 3.0 * rng.normal(size=n)
        D = rng.normal(size=(k, n))
        A = np.vstack([np.eye(n), D])
        shift = -0.5 if trial % 2 else 0.0  # mostly feasible / mostly infeasible
        lower = np.r_[-rng.uniform(0.05, 1.0, n), rng.normal(size=k) + shift]
        two_sided = rng.uniform(size=k) < 0.3
        upper = np.r_[
            rng.uniform(0.05, 1.0, n),
            np.where(two_sided, lower[n:] + rng.uniform(0.1, 2.0, k), 1e30),
        ]
        if trial % 3 == 0:
            lower[n - 1] = upper[n - 1] = 0.0  # the hard problem's slack
        if trial % 4 == 0:
            x0, y0 = np.zeros(n), np.zeros(n + k)
        else:
            x0, y0 = 0.3 * rng.normal(size=n), rng.normal(size=n + k)
        outcome, x, y = dual_active_set(P, c, A, lower, upper, x0, y0, 60)
        fixed = lower[:n] == upper[:n]  # DAQP takes a fixed variable as an equality
        reference = qpsolvers.solve_qp(
            P,
            c,
            np.vstack([-D, D[two_sided]]) if k else None,
            np.r_[-lower[n:], upper[n:][two_sided]] if k else None,
            A=np.eye(n)[fixed] if fixed.any() else None,
            b=lower[:n][fixed] if fixed.any() else None,
            lb=np.where(fixed, -1.0, lower[:n]),
            ub=np.where(fixed, 1.0, upper[:n]),
            solver="daqp",
        )
        assert outcome in seen, trial
        seen[outcome] += 1
        if outcome == DUAL_OPTIMAL:
            assert reference is not None, trial
            np.testing.assert_allclose(x, reference, atol=1e-7)
            z = A @ x
            assert (z >= lower - 1e-9).all() and (z <= upper + 1e-9).all()
            # OSQP's sign convention: y < 0 on active lower bounds, > 0 on upper ones
            assert (y[z > lower + 1e-7] >= 0.0).all() and (y[z < upper - 1e-7] <= 0.0).all()
            np.testing.assert_allclose(P @ x + c + A.T @ y, 0.0, atol=1e-8)
        else:
            assert reference is None, trial
    assert min(seen.values()) >= 100, seen


def test_box_guess_is_the_clipped_unconstrained_optimum():
    """The guess of a fresh workspace: -P^-1 c clipped to the box, the crossed bounds
    active with OSQP's signs (-1 below, +1 above); the entries past the box untouched."""
    from swqp._kernels import box_guess

    rng = np.random.default_rng(12)
    crossed = 0
    for _ in range(50):
        n = 8
        R = rng.normal(size=(n, n))
        P = R @ R.T + 1e-2 * np.eye(n)
        c = rng.normal(size=n)
        lower = np.r_[-rng.uniform(0.0, 1.0, n), -np.ones(3)]
        upper = np.r_[rng.uniform(0.0, 1.0, n), np.ones(3)]
        x, y = np.full(n, np.nan), np.full(n + 3, 7.0)
        box_guess(P, c, lower, upper, x, y)
        free = np.linalg.solve(P, -c)
        np.testing.assert_allclose(x, np.clip(free, lower[:n], upper[:n]), rtol=1e-12, atol=1e-12)
        signs = np.where(free < lower[:n], -1.0, np.where(free > upper[:n], 1.0, 0.0))
        assert (y[:n] == signs).all()
        assert (y[n:] == 7.0).all()
        crossed += int(np.count_nonzero(y[:n]))
    assert crossed > 50


def test_a_fresh_workspace_from_the_box_ends_at_the_optimum_from_nothing(monkeypatch):
    """The fresh workspace's start (the box the unconstrained optimum crosses) changes
    where the dual active-set method starts, not where it ends: the same status and
    answer as a start from nothing, on problems with and without slack."""
    import swqp.qp.solver as solver

    rng = np.random.default_rng(13)
    for trial in range(60):
        if trial % 2:
            problem = _random_problem(rng, k=int(rng.integers(0, 12)))
        else:
            problem = _near_conflict_problem(rng, demand=float(rng.uniform(0.0, 2.0)))
        answers = []
        for box in (True, False):
            monkeypatch.setattr(solver, "_BOX_START", box)
            answers.append(OsqpWorkspace(7, 1e-7, 1e-7, 4000, capacity=4).solve(problem))
        a, b = answers
        assert a.ok and b.ok and a.status == b.status, trial
        np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-9)
        assert abs(a.slack - b.slack) <= 1e-9, trial


def _daqp(P, c, A, lower, upper):
    """DAQP's answer to ``min 1/2 x'Px + c'x, lower <= A x <= upper`` (A: the box of the
    n variables, then one-sided rows), or None; a fixed variable as an equality."""
    n = P.shape[0]
    fixed = lower[:n] == upper[:n]
    return qpsolvers.solve_qp(
        P,
        c,
        -A[n:],
        -lower[n:],
        A=np.eye(n)[fixed] if fixed.any() else None,
        b=lower[:n][fixed] if fixed.any() else None,
        lb=np.where(fixed, -1.0, lower[:n]),
        ub=np.where(fixed, 1.0, np.minimum(upper[:n], 1e3)),
        solver="daqp",
    )


def test_degenerate_panda_vertices_are_proven_infeasible_not_solved_badly():
    """Four hard problems of a moving-sphere rollout (bench_step --speed 0.1), each with
    the last tick's answer as the guess: the rows the method meets on the way are
    dependent (two link rows with the slack's bound; rank 6 of 7). Taking the rounding
    of the dependent row's curvature for a step came back "optimal" with multipliers
    ~1e11 and rows violated by 5e-4 (or failed), and the tick went on to ~4,000 OSQP
    iterations. They are infeasible (DAQP agrees): the method proves it, and the
    relaxed problem is solved by the same method at DAQP's optimum."""
    from swqp._kernels import DUAL_INFEASIBLE, DUAL_OPTIMAL, dual_active_set

    data = np.load(Path(__file__).parent / "data" / "degenerate_vertices.npz")
    for m in range(4):
        P, c, A, lower, upper, x0, y0 = (
            data[f"{k}_{m}"] for k in ("P", "c", "A", "lower", "upper", "x_guess", "y_guess")
        )
        n = P.shape[0]
        assert lower[n - 1] == upper[n - 1] == 0.0  # the hard problem: the slack fixed
        assert _daqp(P, c, A, lower, upper) is None, m
        outcome, _, _ = dual_active_set(P, c, A, lower, upper, x0, y0, 40)
        assert outcome == DUAL_INFEASIBLE, m
        relaxed = upper.copy()
        relaxed[n - 1] = np.inf
        outcome, x, _ = dual_active_set(P, c, A, lower, relaxed, x0, y0, 40)
        assert outcome == DUAL_OPTIMAL, m
        z = A @ x
        assert (z >= lower - 1e-9).all() and (z <= relaxed + 1e-9).all(), m
        np.testing.assert_allclose(x, _daqp(P, c, A, lower, relaxed), atol=1e-7)
        assert x[n - 1] > 1e-4, m  # the slack is needed


@pytest.mark.parametrize("dual", [True, False], ids=["dual active set", "osqp only"])
def test_reset_makes_the_workspace_as_new(dual):
    """After other problems (more rows than the initial capacity, slack ticks), reset
    gives a fresh workspace's answers: the same status, iterations and bits."""
    rng = np.random.default_rng(23)
    used = OsqpWorkspace(7, 1e-4, 1e-4, 4000, capacity=4, active_set_start=dual)
    for _ in range(6):
        used.solve(_near_conflict_problem(rng, 3.0))
        used.solve(_random_problem(rng, 9))
    used.reset()
    fresh = OsqpWorkspace(7, 1e-4, 1e-4, 4000, capacity=4, active_set_start=dual)
    for _ in range(5):
        problem = _drifting(_binding_problem(rng, 5), rng, 1e-3)
        a, b = used.solve(problem), fresh.solve(problem)
        assert (a.status, a.iterations, a.slack) == (b.status, b.iterations, b.slack)
        assert np.array_equal(a.qdot, b.qdot)


def test_compiled_joint_box_is_the_numpy_box_bit_for_bit(monkeypatch):
    """The compiled box (``_kernels.joint_box``) equals the numpy expression exactly, also
    inside the margin band and where the acceleration limit gives way."""
    import swqp.qp.limits as limits

    rng = np.random.default_rng(29)
    relaxed = 0
    for _ in range(2000):
        q = rng.uniform(Q_MIN - 0.1, Q_MAX + 0.1)  # some inside the margin band, or past it
        qdot_prev = rng.normal(size=7) * rng.choice([0.1, 1.0, 3.0])
        dt = float(rng.choice([0.001, 0.01, 0.03]))
        args = (q, qdot_prev, dt, Q_MIN, Q_MAX, V_MAX, PANDA_A_MAX, MARGIN, 0.5)
        compiled = limits.joint_velocity_bounds(*args)
        monkeypatch.setattr(limits, "_COMPILED", False)
        reference = limits.joint_velocity_bounds(*args)
        monkeypatch.setattr(limits, "_COMPILED", True)
        assert np.array_equal(compiled.lower, reference.lower)
        assert np.array_equal(compiled.upper, reference.upper)
        assert np.array_equal(compiled.relaxed, reference.relaxed)
        relaxed += bool(reference.relaxed.any())
    assert relaxed >= 200
