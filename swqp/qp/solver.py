"""QP back-ends: a persistent OSQP workspace, and any qpsolvers back-end by name.

The OSQP workspace keeps one sparsity pattern -- P dense upper triangle, A an
identity block for the box over ``[qdot, s]`` stacked on ``capacity`` dense
distance rows -- and only calls ``update(Px, Ax, q, l, u)`` each step, warm
started from the previous solution. Unused distance rows hold zeros and
infinite bounds. The pattern is rebuilt only when more rows are needed than
the capacity, which then doubles. OSQP itself is set up (~1 ms) only when it
first has to run on a pattern: most ticks end without it (below).

OSQP's own polishing is off: osqp 1.1.3 prints "Polishing not needed" even
with ``verbose=False`` (DESIGN 3.4). We polish ourselves the same way: guess
the active set from OSQP's primal and dual iterates, solve the equality-
constrained KKT system of that set exactly, and keep the result only if it is
primal feasible and its multipliers have the right signs -- then it is the
exact optimum of the convex QP. Otherwise OSQP's own iterate stands. Every
solution is checked against the constraints by the caller as well.

OSQP runs a probe of ``_PROBE`` iterations, then chunks of ``_CHUNK``, and the
iterate is polished after each: the first certified polish ends the solve
(the polish is compiled, :func:`swqp._kernels.polish_active_set`, ~10 us, so
polishing early is cheap). Most ticks end after the probe; a tick whose rows
are nearly in conflict no longer waits for OSQP's residuals (and its
infeasibility detection, often 1000-2000 iterations) once the active set is
right.

Before any OSQP iteration, the tick is solved from the last answer (x and
multipliers) by an exact active-set method on this tick's data. First the plain
polish with at most two changes of the last active set (in a smooth motion the
set rarely changes from one tick to the next: ~10 us). Then, if that does not
certify, the dual active-set method of Goldfarb and Idnani
(:func:`swqp._kernels.dual_active_set`), started from the last answer's set.
It ends at the optimum, certified by the same polish, or proves the hard rows
infeasible; then the relaxed problem is solved the same way and is the answer.
:meth:`OsqpWorkspace.reset` (called by the controller's reset) forgets the last
answer and OSQP's state, so a new motion starts as in a fresh workspace.
When the last answer needed the slack, the relaxed problem is tried first. Its
answer is kept when it does not use the slack, or when a Farkas certificate
proves the hard rows infeasible; otherwise the hard problem follows.
OSQP runs only when the active-set method fails (step cap, or a numerically
singular set), warm started from its own last iterate (from the last answer
if the last tick ended without OSQP), as follows.

The slack is first fixed at zero (which keeps the problem well conditioned:
~50 ADMM iterations instead of ~300). If that problem is not solved by the
probe and one chunk (OSQP finds it infeasible, or has not converged), it is solved
again with the slack free. The relaxed optimum is the hard one if it does not
use the slack; if it does, it is returned when OSQP found the hard problem
infeasible or the relaxed multipliers prove it infeasible (a Farkas
certificate over the joint box); otherwise the hard problem is iterated
further from there, as before.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg.lapack import dgesv as _gesv

from swqp._kernels import (
    DUAL_FAILED,
    DUAL_INFEASIBLE,
    DUAL_OPTIMAL,
    box_guess,
    dual_active_set,
    polish_active_set,
)
from swqp.errors import SolverError
from swqp.qp.problem import QpProblem

_INF = 1e30
#: tolerances of back-ends whose defaults are looser than the post-solve check
_BACKEND_OPTIONS: dict[str, dict[str, float]] = {
    "proxqp": {"eps_abs": 1e-7, "eps_rel": 0.0},
    "clarabel": {"tol_gap_abs": 1e-9, "tol_feas": 1e-9},
}
#: tiny quadratic weight on the slack keeps P positive definite
_SLACK_CURVATURE = 1e-2


#: status of an answer polished from the last tick's active set, without OSQP
_GUESSED = "solved (dual active set from the last answer)"
#: step cap of the dual active-set method (each adds or drops one constraint)
_DUAL_STEPS = 40
#: active-set changes the plain polish of the last answer may make before the dual method
_QUICK_CHANGES = 2
#: a fresh workspace starts the dual active-set method from the box the unconstrained
#: optimum crosses (:func:`swqp._kernels.box_guess`; False: from nothing)
_BOX_START = True
#: OSQP's status when it stopped at its iteration cap (here: one chunk)
_UNFINISHED = "maximum iterations reached"
#: OSQP iterations between two polishing attempts (at least OSQP's
#: adaptive_rho_interval: the count restarts with every solve call)
_CHUNK = 100
#: OSQP iterations before the first polishing attempt
_PROBE = 10


@dataclass(frozen=True)
class _Attempt:
    """Where one problem (hard or relaxed) stands after some OSQP chunks.

    ``exact``: ``x`` is the polished, KKT-certified optimum and ``y`` its
    multipliers (OSQP's sign convention); otherwise both are OSQP's iterate.
    """

    status: str
    iterations: int
    x: np.ndarray | None
    y: np.ndarray | None
    exact: bool

    @property
    def ok(self) -> bool:
        return self.x is not None and (self.exact or self.status in _SOLVED)


#: OSQP statuses whose iterate is accepted unpolished
_SOLVED = ("solved", "solved inaccurate")


@dataclass(frozen=True)
class QpSolution:
    """Result of a back-end.

    Attributes:
        qdot: (nv,) joint velocity, rad/s (NaN-free when ``ok``).
        slack: distance-row slack used, m/s (0 when every row is met).
        ok: the back-end reported an optimal solution.
        status: the back-end's own status text.
        iterations: solver iterations (0 where unknown).
    """

    qdot: np.ndarray
    slack: float
    ok: bool
    status: str
    iterations: int


class OsqpWorkspace:
    """A persistent OSQP problem for a fixed number of joints.

    Args:
        nv: number of joint velocities.
        eps_abs, eps_rel: OSQP tolerances.
        max_iter: iteration cap.
        capacity: initial number of distance rows.
        active_set_start: solve from the last answer by the active-set method
            first, OSQP only when it fails (else OSQP every solve).
    """

    def __init__(
        self,
        nv: int,
        eps_abs: float,
        eps_rel: float,
        max_iter: int,
        capacity: int = 16,
        active_set_start: bool = True,
    ) -> None:
        try:
            import osqp  # noqa: PLC0415
        except ImportError as exc:  # pragma: no cover - osqp is a dependency
            raise SolverError("osqp is not installed: pip install osqp") from exc
        self._osqp = osqp
        self.active_set_start = active_set_start
        self.nv = nv
        self.nz = nv + 1
        self._max_iter = max_iter
        self._chunk = min(max_iter, _CHUNK)
        self._probe = min(max_iter, _PROBE)
        self._settings = dict(
            verbose=False,
            eps_abs=eps_abs,
            eps_rel=eps_rel,
            eps_prim_inf=1e-6,
            eps_dual_inf=1e-6,
            max_iter=self._chunk,
            polishing=False,
            warm_starting=True,
            adaptive_rho=True,
            # Measured on bench_step rollouts (1-15 spheres): rho updated every
            # 100 iterations instead of OSQP's time-based default, and the
            # residuals checked every 5, halve the mean and the p99 iteration
            # count (e.g. 108 -> 58 and 460 -> 200 at 15 spheres); same tolerances.
            check_termination=5,
            adaptive_rho_interval=100,
        )
        # Px: the upper triangle of P in CSC order (column by column), as flat indices
        # into the row-major P
        rows, cols = np.triu_indices(self.nz)
        order = np.lexsort((rows, cols))
        self._P_index = rows[order] * self.nz + cols[order]
        self._setup(capacity)

    @property
    def capacity(self) -> int:
        """Number of distance rows the current pattern holds."""
        return self._capacity

    def _setup(self, capacity: int) -> None:
        """The workspace's arrays for ``capacity`` distance rows; OSQP is set up lazily
        (:meth:`_make_osqp`), at its first run, since most ticks end without it
        (at once with ``active_set_start=False``)."""
        nz = self.nz
        self._capacity = capacity
        self._A = np.zeros((nz + capacity, nz))
        self._A[:nz, :nz] = np.eye(nz)
        self._rows_used = 0  # distance rows written last solve; those past it are zero
        # the last answer (x, multipliers y; exact when it was certified): the guess of
        # the next active set (see solve); ``_osqp_stale``: OSQP's own iterate is older
        # than that answer (the tick ended without running OSQP)
        self._guess_x = np.zeros(nz)
        self._guess_y = np.zeros(nz + capacity)
        self._osqp_stale = False
        self._answered = False  # the guess is a last answer (not the zeros of a start)
        self._l = np.full(nz + capacity, -_INF)
        self._u = np.full(nz + capacity, _INF)
        self._P = np.eye(nz)
        self._c = np.zeros(nz)
        self._solver = None
        self._ext = None
        if not self.active_set_start:  # OSQP runs on every solve: set it up now
            self._make_osqp()

    def _make_osqp(self) -> None:
        """Set OSQP up on the current pattern (~1 ms), warm started from zero."""
        nz = self.nz
        mask = np.zeros_like(self._A, dtype=bool)
        mask[:nz, :nz] = np.eye(nz, dtype=bool)
        mask[nz:, :] = True
        # Ax: the pattern's entries in CSC order (those of mask.T in row-major order),
        # as flat indices into the row-major A
        flat_t = np.flatnonzero(mask.T)
        self._A_index = (flat_t % mask.shape[0]) * nz + flat_t // mask.shape[0]
        # the structural ones are placeholders: every run writes the real values
        A = sp.csc_matrix(mask.astype(float))
        P = sp.csc_matrix(np.triu(np.ones((nz, nz))))
        self._solver = self._osqp.OSQP()
        lower = np.full(self._l.shape, -_INF)
        upper = np.full(self._u.shape, _INF)
        self._solver.setup(P, np.zeros(nz), A, lower, upper, **self._settings)
        self._cap = self._settings["max_iter"]
        # The compiled solver behind osqp's Python wrapper: its update / solve skip
        # the wrapper's per-call bookkeeping (constant lookups, clipping to
        # OSQP_INFTY, which our +-1e30 bounds already are, derivative caches, and a
        # namespace rebuilt from the info struct), ~40 us a tick. Wrapper if absent.
        ext = getattr(self._solver, "_solver", None)
        needed = (
            "update_data_vec",
            "update_data_mat",
            "update_settings",
            "solve",
            "info",
            "solution",
        )
        self._ext = ext if all(hasattr(ext, name) for name in needed) else None

    def _update(self, **data: np.ndarray) -> None:
        """Write new ``Px``, ``Ax``, ``q``, ``l``, ``u`` (any subset) into the workspace."""
        ext = self._ext
        if ext is None:
            self._solver.update(**data)
            return
        if "q" in data or "l" in data or "u" in data:
            ext.update_data_vec(q=data.get("q"), l=data.get("l"), u=data.get("u"))
        if "Px" in data or "Ax" in data:
            ext.update_data_mat(P_x=data.get("Px"), P_i=None, A_x=data.get("Ax"), A_i=None)

    def _set_cap(self, cap: int) -> None:
        """OSQP's iteration cap for the next solves."""
        if cap == self._cap:
            return
        self._cap = cap
        if self._ext is None:
            self._solver.update_settings(max_iter=cap)
            return
        settings = self._solver.settings
        settings.max_iter = cap
        self._ext.update_settings(settings)

    def reset(self) -> None:
        """Forget the last answer and OSQP's state: the workspace is as new.

        The next solve starts from x = 0 without multipliers, and OSQP, if it runs, is
        set up again (from zero, with its initial rho; ~0.5 ms, now with
        ``active_set_start=False``, else at its first run). The pattern keeps its
        capacity, so that the next motion does not grow it again: its unused rows
        (zeros, infinite bounds) change no answer (tested against a fresh workspace).
        """
        self._setup(self._capacity)

    def _warm_start(self) -> None:
        """Start OSQP's next iterations from the last answer."""
        if self._ext is None:
            self._solver.warm_start(x=self._guess_x, y=self._guess_y)
        else:
            self._ext.warm_start(self._guess_x, self._guess_y)

    def _run(self) -> tuple[str, int, np.ndarray | None, np.ndarray | None]:
        """Solve from the current warm start: (status text, iterations, x, y)."""
        ext = self._ext
        if ext is None:
            result = self._solver.solve(raise_error=False)
            return str(result.info.status), int(result.info.iter), result.x, result.y
        ext.solve()
        info = ext.info
        solution = ext.solution
        return str(info.status), int(info.iter), solution.x, solution.y

    def _iterate(self, rows: int, budget: int, before: int = 0, chunk: int = 0) -> _Attempt:
        """OSQP chunk by chunk from the current iterate, polished after each chunk.

        Stops at the first chunk whose iterate polishes to the exact optimum, or
        when OSQP ends by itself (solved, infeasible, ...), or after ``budget``
        iterations; ``before`` iterations are added to the count. Chunks of
        ``chunk`` iterations (default: ``_CHUNK``).
        """
        A, lower, upper = self._A[:rows], self._l[:rows], self._u[:rows]
        self._set_cap(chunk or self._chunk)
        iterations = before
        spent = 0
        while True:
            status, more, x, y = self._run()
            iterations += more
            spent += more
            if x is None or y is None or not np.isfinite(x).all():
                return _Attempt(status, iterations, None, None, False)
            # an infeasibility certificate is no iterate to polish
            if "infeasible" not in status:
                polished = _polish(self._P, self._c, A, lower, upper, x, y[:rows])
                if polished is not None:
                    return _Attempt(status, iterations, polished[0], polished[1], True)
            if status != _UNFINISHED or spent >= budget or more == 0:
                return _Attempt(status, iterations, x, y[:rows], False)

    def _infeasible(self, relaxed: _Attempt, k: int) -> bool:
        """Whether the relaxed solution's row multipliers prove the hard rows infeasible.

        Farkas: multipliers ``lam >= 0`` of ``D qdot >= r`` with
        ``lam^T r > max over the box of lam^T D qdot`` leave no qdot in the box
        that meets every row.
        """
        nz = self.nz
        lam = np.maximum(-relaxed.y[nz : nz + k], 0.0)
        D = self._A[nz : nz + k, : self.nv]
        g = lam @ D
        lo, up = self._l[: self.nv], self._u[: self.nv]
        best = np.maximum(g * lo, g * up)
        demand = lam @ self._l[nz : nz + k]
        margin = 1e-9 * (float(np.abs(best).sum()) + abs(demand)) + 1e-12
        return bool(demand > best.sum() + margin)

    def _from_guess(self, rows: int) -> tuple[int, _Attempt | None]:
        """This tick's exact optimum by the dual active-set method from the last answer.

        :func:`swqp._kernels.dual_active_set` starts from the last answer's active set
        (x and multipliers) on this tick's data and ends at the optimum, or with a
        proof that the rows cannot all be met (``DUAL_INFEASIBLE``); the optimum is
        then certified by the polish (the KKT system of its active set, primal
        feasible, multipliers of the right signs). Returns (outcome, attempt or None).
        """
        A, lower, upper = self._A[:rows], self._l[:rows], self._u[:rows]
        if self._answered:
            # most ticks: the last active set, or one change of it, is already right
            polished = _polish(
                self._P,
                self._c,
                A,
                lower,
                upper,
                self._guess_x,
                self._guess_y[:rows],
                _QUICK_CHANGES,
            )
            if polished is not None:
                return DUAL_OPTIMAL, _Attempt(_GUESSED, 0, polished[0], polished[1], True)
        elif _BOX_START:
            # a fresh workspace: the bounds of the box that the unconstrained optimum
            # crosses start active (on a first tick from rest most joints end at their
            # acceleration bounds: the method starts near its end, not from nothing)
            box_guess(self._P, self._c, self._l, self._u, self._guess_x, self._guess_y)
        outcome, x, y = dual_active_set(
            self._P, self._c, A, lower, upper, self._guess_x, self._guess_y[:rows], _DUAL_STEPS
        )
        if outcome != DUAL_OPTIMAL:
            return outcome, None
        polished = _polish(self._P, self._c, A, lower, upper, x, y)
        if polished is None:
            return DUAL_FAILED, None
        return DUAL_OPTIMAL, _Attempt(_GUESSED, 0, polished[0], polished[1], True)

    def _solution(self, attempt: _Attempt, rows: int) -> QpSolution:
        """The answer of ``attempt``, kept as the next tick's active-set guess."""
        nv = self.nv
        guess_y = self._guess_y
        guess_y[rows:] = 0.0  # rows not in this problem: inactive
        self._answered = attempt.x is not None
        if attempt.x is None:
            self._guess_x[:] = 0.0
            guess_y[:rows] = 0.0
        else:
            self._guess_x[:] = attempt.x
            guess_y[:rows] = attempt.y
        if not attempt.ok:
            return QpSolution(np.zeros(nv), 0.0, False, attempt.status, attempt.iterations)
        x = attempt.x
        return QpSolution(
            x[:nv].copy(), float(max(x[nv], 0.0)), True, attempt.status, attempt.iterations
        )

    def _relaxed_from_guess(self, rows: int) -> _Attempt | None:
        """:meth:`_from_guess` of the relaxed problem (the distance rows' slack freed)."""
        nv = self.nv
        self._u[nv] = _INF
        relaxed = self._from_guess(rows)[1]
        self._u[nv] = 0.0
        return relaxed

    def _settled(self, attempt: _Attempt, rows: int) -> QpSolution:
        """The answer of a tick that ended without OSQP (whose iterate is now stale)."""
        self._osqp_stale = True
        return self._solution(attempt, rows)

    def solve(self, problem: QpProblem) -> QpSolution:
        nv, nz = self.nv, self.nz
        k = problem.distances.count
        if k > self._capacity:  # a larger pattern, keeping the last answer
            guess_x, guess_y = self._guess_x, self._guess_y
            answered = self._answered
            self._setup(max(k, 2 * self._capacity))
            self._guess_x[:] = guess_x
            self._guess_y[: guess_y.shape[0]] = guess_y
            self._answered = answered
        P = self._P
        P[:nv, :nv] = problem.objective.H
        P[nv, nv] = _SLACK_CURVATURE
        self._c[:nv] = problem.objective.c
        self._c[nv] = problem.slack_weight
        A = self._A
        A[nz : nz + k, :nv] = problem.distances.matrix
        A[nz : nz + k, nv] = 1.0
        self._l[:nv] = problem.bounds.lower
        self._u[:nv] = problem.bounds.upper
        self._l[nv] = 0.0
        self._u[nv] = 0.0
        self._l[nz : nz + k] = problem.distances.rhs
        if self._rows_used > k:  # rows of the last solve not used now: back to zeros, -inf
            A[nz + k : nz + self._rows_used, :] = 0.0
            self._l[nz + k : nz + self._rows_used] = -_INF
        self._rows_used = k
        rows = nz + k
        if not self.active_set_start:
            return self._osqp_solve(rows, k, False)
        # the dual active-set method from the last answer: in a smooth motion the
        # active set rarely changes from one tick to the next, so most ticks end
        # here, without OSQP (whose data is then not updated)
        relaxed = None
        if k and self._guess_x[nv] > 0.0:
            # the last answer needed the slack, and so, probably, does this tick: the
            # relaxed problem first, kept if its optimum does not use the slack (then
            # it is the hard optimum) or if its multipliers prove the hard rows
            # infeasible
            relaxed = self._relaxed_from_guess(rows)
            if relaxed is not None and (relaxed.x[nv] <= 0.0 or self._infeasible(relaxed, k)):
                return self._settled(relaxed, rows)
        outcome, hard = self._from_guess(rows)
        if hard is not None:
            return self._settled(hard, rows)
        # the method proved the hard rows infeasible: the relaxed optimum is the answer
        hopeless = outcome == DUAL_INFEASIBLE and k > 0
        if hopeless:
            if relaxed is None:
                relaxed = self._relaxed_from_guess(rows)
            if relaxed is not None:
                return self._settled(relaxed, rows)
        return self._osqp_solve(rows, k, hopeless)

    def _osqp_solve(self, rows: int, k: int, hopeless: bool) -> QpSolution:
        """This tick by OSQP, warm started from its own last iterate (from the last
        answer if the last tick ended without OSQP); only the relaxed problem when
        the hard rows are known to be infeasible (``hopeless``)."""
        nv = self.nv
        P, A = self._P, self._A
        if self._solver is None:
            self._make_osqp()
        self._u[nv] = _INF if hopeless else 0.0
        self._update(
            Px=P.take(self._P_index),
            Ax=A.take(self._A_index),
            q=self._c,
            l=self._l,
            u=self._u,
        )
        self._u[nv] = 0.0
        if self._osqp_stale:  # OSQP's iterate is older than the last answer
            self._warm_start()
        self._osqp_stale = False
        if hopeless:
            return self._solution(self._iterate(rows, self._max_iter), rows)
        # the hard problem (slack fixed at zero): a short probe, where most ticks end,
        # then one chunk
        hard = self._iterate(rows, self._probe, chunk=self._probe)
        if not hard.exact and hard.status == _UNFINISHED:
            hard = self._iterate(rows, self._chunk, hard.iterations)
        if hard.exact or hard.status == "solved" or k == 0:
            if not hard.exact and hard.status != "solved":  # k == 0: no slack to free
                hard = self._iterate(rows, self._max_iter - self._chunk, hard.iterations)
            return self._solution(hard, rows)
        # OSQP found the hard rows infeasible, or has not converged yet: free the slack
        self._u[nv] = _INF  # let the distance rows give way, at a price
        self._update(u=self._u)
        relaxed = self._iterate(rows, self._max_iter, hard.iterations)
        if relaxed.ok:
            if relaxed.x[nv] <= 0.0:
                # the relaxation's optimum does not use the slack: it is the hard optimum
                return self._solution(relaxed, rows)
            if hard.status == "primal infeasible" or self._infeasible(relaxed, k):
                return self._solution(relaxed, rows)
        # not proven infeasible: go on with the hard problem, from where the relaxed one is
        self._u[nv] = 0.0
        self._update(u=self._u)
        resumed = self._iterate(rows, self._max_iter - self._chunk, relaxed.iterations)
        if resumed.exact or resumed.status == "solved" or not relaxed.ok:
            return self._solution(resumed, rows)
        return self._solution(relaxed, rows)


def _polish(
    P: np.ndarray,
    c: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    max_changes: int = 12,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact optimum on an active set guessed from an ADMM iterate (x, y), or None.

    :func:`_polish_numpy`, compiled (:func:`swqp._kernels.polish_active_set`; the
    same LAPACK solves, ~5 us instead of ~30 us a call).
    """
    certified, xp, multipliers = polish_active_set(
        P,
        c,
        np.ascontiguousarray(A),
        lower,
        upper,
        np.ascontiguousarray(x, dtype=float),
        np.ascontiguousarray(y, dtype=float),
        max_changes,
    )
    return (xp, multipliers) if certified else None


def _polish_numpy(
    P: np.ndarray,
    c: np.ndarray,
    A: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    x: np.ndarray,
    y: np.ndarray,
    max_changes: int = 12,
) -> tuple[np.ndarray, np.ndarray] | None:
    """Exact optimum on an active set guessed from an ADMM iterate (x, y).

    OSQP's convention: y < 0 on active lower bounds, y > 0 on active upper ones.
    The equality-constrained KKT system of the guessed set is solved; while the
    result violates an inactive row or has a multiplier of the wrong sign, the
    worst offender enters or leaves the set (a few primal-dual active-set
    corrections, started from OSQP's guess). Returns the polished x once it is
    feasible with consistent multipliers -- the exact optimum of the convex
    QP -- with its multipliers ``y`` (OSQP's sign convention, zero on the
    inactive rows), else None.
    """
    z = A @ x
    at_lower = (z - lower) < -y
    at_upper = ((upper - z) < y) & ~at_lower
    n = x.shape[0]
    minus_c = -c
    for _ in range(max_changes):
        active = at_lower | at_upper
        rows = active.nonzero()[0]
        A_act = A[rows]
        m = rows.shape[0]
        kkt = np.zeros((n + m, n + m))
        kkt[:n, :n] = P
        kkt[:n, n:] = A_act.T
        kkt[n:, :n] = A_act
        # +1 on an active lower bound, -1 on an active upper one
        low_rows = at_lower[rows]
        sign = low_rows.astype(float) - at_upper[rows]
        rhs = np.empty(n + m)
        rhs[:n] = minus_c
        rhs[n:] = np.where(low_rows, lower[rows], upper[rows])
        wanted = rhs.copy()
        # LAPACK gesv straight from scipy (np.linalg.solve costs ~10 us more per call)
        sol, info = _gesv(kkt, rhs, overwrite_b=True)[2:]
        if info != 0:
            sol = np.linalg.lstsq(kkt, wanted, rcond=None)[0]
        if not np.isfinite(sol).all():
            return None
        # a nearly singular set (dependent active rows) can come back from gesv
        # without an error but not solved: only a solution of its own system counts
        residual = np.abs(kkt @ sol - wanted)
        if (residual > 1e-9 * (np.abs(kkt) @ np.abs(sol) + np.abs(wanted)) + 1e-12).any():
            return None
        xp = sol[:n]
        wrong = sign * sol[n:]  # a multiplier of the wrong sign is > 0
        zp = A @ xp
        scale = 1e-9 * (1.0 + np.abs(zp))
        viol_low = lower - zp - scale
        viol_low[rows] = 0.0
        viol_up = zp - upper - scale
        viol_up[rows] = 0.0
        if m:
            worst = int(wrong.argmax())  # the methods: np.argmax adds ~2 us a call
            if wrong[worst] > 1e-9:
                at_lower[rows[worst]] = at_upper[rows[worst]] = False
                continue
        i_low, i_up = int(viol_low.argmax()), int(viol_up.argmax())
        if viol_low[i_low] <= 0.0 and viol_up[i_up] <= 0.0:
            multipliers = np.zeros(lower.shape[0])
            multipliers[rows] = sol[n:]
            return xp, multipliers
        if viol_low[i_low] >= viol_up[i_up]:
            at_lower[i_low] = True
        else:
            at_upper[i_up] = True
    return None


class QpsolversBackend:
    """Any qpsolvers back-end (``daqp``, ``proxqp``, ...), dense, set up per call."""

    def __init__(self, name: str) -> None:
        import qpsolvers  # noqa: PLC0415

        if name not in qpsolvers.available_solvers:
            raise SolverError(
                f"QP solver {name!r} is not available; installed: "
                f"{', '.join(sorted(qpsolvers.available_solvers))}"
            )
        self._qpsolvers = qpsolvers
        self.name = name

    def reset(self) -> None:
        """Nothing to forget: every call sets its problem up anew."""

    def solve(self, problem: QpProblem) -> QpSolution:
        nv = problem.nv
        nz = nv + 1
        P = np.zeros((nz, nz))
        P[:nv, :nv] = problem.objective.H
        P[nv, nv] = _SLACK_CURVATURE
        c = np.append(problem.objective.c, problem.slack_weight)
        lb = np.append(problem.bounds.lower, 0.0)
        ub = np.append(problem.bounds.upper, np.inf)
        k = problem.distances.count
        G = h = None
        if k:
            G = -np.hstack([problem.distances.matrix, np.ones((k, 1))])
            h = -problem.distances.rhs
        try:
            x = self._qpsolvers.solve_qp(
                P, c, G, h, lb=lb, ub=ub, solver=self.name, **_BACKEND_OPTIONS.get(self.name, {})
            )
        except Exception as exc:  # noqa: BLE001 - any back-end failure is a failed solve
            return QpSolution(np.zeros(nv), 0.0, False, f"error: {exc}", 0)
        if x is None or not np.all(np.isfinite(x)):
            return QpSolution(np.zeros(nv), 0.0, False, "infeasible or failed", 0)
        return QpSolution(x[:nv].copy(), float(max(x[nv], 0.0)), True, "solved", 0)


def make_backend(
    name: str,
    nv: int,
    eps_abs: float,
    eps_rel: float,
    max_iter: int,
    active_set_start: bool = True,
) -> OsqpWorkspace | QpsolversBackend:
    """The back-end called ``name``: ``"osqp"`` is the persistent workspace."""
    if name == "osqp":
        return OsqpWorkspace(nv, eps_abs, eps_rel, max_iter, active_set_start=active_set_start)
    return QpsolversBackend(name)
