r"""QP back-ends, and the relaxation of distance rows that cannot all be met.

A back-end solves one dense QP

.. math:: \min_x \tfrac12 x^T H x + c^T x \quad\text{s.t.}\quad l \le x \le u,\ G x \ge g

and says whether it found the optimum, proved the problem infeasible, or failed.
Three are offered (``ControllerConfig.solver``):

* ``"daqp"`` (default): DAQP's dual active-set method through its own Python API.
  It is exact (the optimum of the active set it ends on, to rounding) and proves
  infeasibility; on the controller's QPs (7 joints, up to ~40 rows) it is the
  fastest of the back-ends measured in ``benchmarks/bench_qp.py``.
* ``"osqp"``: a persistent OSQP workspace (fixed sparsity, ``update`` + warm start
  every tick, tight tolerances). Polishing is off: OSQP 1.x prints a line on stdout
  for every solve without active constraints when it is on, whatever its verbosity
  (osqp/osqp issue 785), and a control loop must not log.
* any other name: that solver through qpsolvers (``"proxqp"``, ``"clarabel"``, ...),
  set up per call.

:func:`solve` runs the problem of one tick: the hard rows first; if they are
infeasible, each row that the hardest braking would not meet (``D_k b < r_k`` for
``b`` the box's point nearest qdot = 0) gets a slack ``s_k >= 0`` with the exact penalty
``slack_weight * s_k``, first capped by the row's ``slack_cap`` (a link inside its
safety distance keeps its distance, one outside reaches it at most within the tick),
then, if even that is infeasible, uncapped (the arm minimises how far it is pushed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from swqp.errors import SolverError
from swqp.qp.problem import QpProblem

#: outcomes of a back-end call
OPTIMAL = "optimal"
INFEASIBLE = "infeasible"
#: outcomes of :func:`solve` beyond OPTIMAL: rows relaxed within their caps / beyond them
HELD = "held"
RELAXED = "relaxed"
#: curvature of each slack variable (keeps the relaxed problem strictly convex)
SLACK_CURVATURE = 1e-2
#: an infinite bound as the back-ends take it
_INF = 1e30
#: OSQP's status at its iteration cap
_OSQP_CAPPED = "maximum iterations reached"


@dataclass(frozen=True)
class QpSolution:
    """What :func:`solve` found.

    Attributes:
        qdot: (nv,) joint velocity, rad/s (zeros when not ``ok``).
        slack: (k,) slack of each distance row, m/s (zeros unless relaxed).
        status: ``"optimal"``, ``"held"`` (rows relaxed within their caps),
            ``"relaxed"`` (beyond them) or ``"failed: ..."``.
    """

    qdot: np.ndarray
    slack: np.ndarray
    status: str

    @property
    def ok(self) -> bool:
        return self.status in (OPTIMAL, HELD, RELAXED)


class Backend(Protocol):
    """One dense QP solver (module docstring)."""

    name: str

    def solve_qp(
        self,
        H: np.ndarray,
        c: np.ndarray,
        lower: np.ndarray,
        upper: np.ndarray,
        G: np.ndarray,
        g: np.ndarray,
    ) -> tuple[np.ndarray | None, str]:
        """``(x, OPTIMAL)``, ``(None, INFEASIBLE)`` or ``(None, "failed: ...")``."""
        ...

    def reset(self) -> None:
        """Forget anything kept from earlier calls."""
        ...


class DaqpBackend:
    """DAQP through its own Python API (exact dual active-set method)."""

    name = "daqp"

    def __init__(self) -> None:
        import daqp  # noqa: PLC0415 - a dependency; imported where it is used

        self._daqp = daqp

    def reset(self) -> None:
        """Nothing is kept between calls."""

    def solve_qp(self, H, c, lower, upper, G, g):  # noqa: ANN001, ANN201 - see Backend
        n = c.shape[0]
        k = g.shape[0]
        bupper = np.empty(n + k)
        blower = np.empty(n + k)
        bupper[:n] = upper
        blower[:n] = lower
        bupper[n:] = _INF
        blower[n:] = g
        sense = np.zeros(n + k, dtype=np.int32)
        x, _, exitflag, _ = self._daqp.solve(H, c, G, bupper, blower, sense)
        if exitflag > 0:  # 1 optimal, 2 optimal with soft constraints
            return x, OPTIMAL
        if exitflag == -1:
            return None, INFEASIBLE
        return None, f"failed: DAQP exit flag {exitflag}"


class OsqpBackend:
    """A persistent OSQP workspace for problems of ``n`` variables.

    P is kept as its dense upper triangle and A as the identity (the box) stacked on
    ``capacity`` dense rows; a problem with fewer rows fills the rest with free rows,
    one with more doubles the capacity (a new setup). Problems of another size (the
    relaxed problems, with one slack per row) get a workspace of their own.
    """

    name = "osqp"

    def __init__(self, eps_abs: float = 1e-6, eps_rel: float = 1e-6, max_iter: int = 20000) -> None:
        import osqp  # noqa: PLC0415
        import scipy.sparse as sp  # noqa: PLC0415

        self._osqp = osqp
        self._sp = sp
        self._settings = dict(
            verbose=False,
            eps_abs=eps_abs,
            eps_rel=eps_rel,
            eps_prim_inf=1e-7,
            eps_dual_inf=1e-7,
            max_iter=max_iter,
            polishing=False,  # module docstring
            warm_starting=True,
        )
        self._workspaces: dict[int, tuple[object, int]] = {}

    def reset(self) -> None:
        """Drop every workspace (the next call sets up anew, cold)."""
        self._workspaces.clear()

    def _workspace(self, n: int, rows: int) -> tuple[object, int]:
        found = self._workspaces.get(n)
        if found is not None and found[1] >= rows:
            return found
        capacity = max(16, rows, 2 * (found[1] if found else 0))
        sp = self._sp
        P = sp.csc_matrix(np.triu(np.ones((n, n))))
        A = sp.csc_matrix(np.ones((n + capacity, n)))
        solver = self._osqp.OSQP()
        free = np.full(n + capacity, _INF)
        solver.setup(P, np.zeros(n), A, -free, free, **self._settings)
        self._workspaces[n] = (solver, capacity)
        return solver, capacity

    def solve_qp(self, H, c, lower, upper, G, g):  # noqa: ANN001, ANN201 - see Backend
        n = c.shape[0]
        k = g.shape[0]
        solver, capacity = self._workspace(n, k)
        A = np.zeros((n + capacity, n))
        A[:n] = np.eye(n)
        A[n : n + k] = G
        lo = np.full(n + capacity, -_INF)
        hi = np.full(n + capacity, _INF)
        lo[:n] = lower
        hi[:n] = upper
        lo[n : n + k] = g
        # CSC data: P's upper triangle column by column, A column by column
        Px = H.T[np.tril_indices(n)]
        solver.update(Px=Px, Ax=A.T.ravel(), q=c, l=lo, u=hi)
        result = solver.solve(raise_error=False)
        status = result.info.status
        if status in ("solved", "solved inaccurate") and np.isfinite(result.x).all():
            return np.array(result.x), OPTIMAL
        if ("infeasible" in status and "dual" not in status) or status == _OSQP_CAPPED:
            # at its cap OSQP has not decided; the relaxation is always feasible and, by
            # its exact penalty, uses no slack when the hard rows are feasible
            return None, INFEASIBLE
        return None, f"failed: OSQP {status}"


class QpsolversBackend:
    """Any qpsolvers back-end by name, dense, set up per call.

    qpsolvers returns no solution both for an infeasible problem and for a failure;
    both count as infeasible here, so that :func:`solve` tries the relaxation (which
    is always feasible) before it gives up.
    """

    #: tolerances of back-ends whose defaults are looser than the controller's check
    _OPTIONS: dict[str, dict[str, float]] = {
        "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
        "clarabel": {"tol_gap_abs": 1e-9, "tol_feas": 1e-9},
    }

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
        """Nothing is kept between calls."""

    def solve_qp(self, H, c, lower, upper, G, g):  # noqa: ANN001, ANN201 - see Backend
        try:
            x = self._qpsolvers.solve_qp(
                H,
                c,
                -G if g.shape[0] else None,
                -g if g.shape[0] else None,
                lb=lower,
                ub=upper,
                solver=self.name,
                **self._OPTIONS.get(self.name, {}),
            )
        except Exception as exc:  # noqa: BLE001 - any back-end error is a failed solve
            return None, f"failed: {self.name}: {exc}"
        if x is None or not np.isfinite(x).all():
            return None, INFEASIBLE
        return np.asarray(x, dtype=float), OPTIMAL


def make_backend(name: str) -> Backend:
    """The back-end called ``name`` (module docstring)."""
    if name == "daqp":
        return DaqpBackend()
    if name == "osqp":
        return OsqpBackend()
    return QpsolversBackend(name)


def solve(problem: QpProblem, backend: Backend) -> QpSolution:
    """Solve one tick's QP: the hard rows, else the capped, else the free relaxation."""
    objective, box, rows = problem.objective, problem.box, problem.rows
    nv, k = problem.nv, rows.count
    x, status = backend.solve_qp(
        objective.H, objective.c, box.lower, box.upper, rows.matrix, rows.rhs
    )
    if status == OPTIMAL:
        return QpSolution(x, np.zeros(k), OPTIMAL)
    if status != INFEASIBLE or k == 0:
        return QpSolution(np.zeros(nv), np.zeros(k), status)
    # z = [qdot, s]: min f(qdot) + w sum(s) + eps/2 |s|^2, D qdot + E s >= r, 0 <= s <= cap.
    # Only rows that the hardest braking (the box's point nearest qdot = 0) does not meet
    # get a slack: that point meets the others, so the relaxed QP stays feasible, small,
    # and never lets a row go that braking would keep.
    brake = np.clip(0.0, box.lower, box.upper)
    loose = np.flatnonzero(rows.matrix @ brake < rows.rhs)
    m = loose.size
    n = nv + m
    H = np.zeros((n, n))
    H[:nv, :nv] = objective.H
    H[nv:, nv:] = np.diag(np.full(m, SLACK_CURVATURE))
    c = np.concatenate([objective.c, np.full(m, problem.slack_weight)])
    G = np.zeros((k, n))
    G[:, :nv] = rows.matrix
    G[loose, nv + np.arange(m)] = 1.0
    lower = np.concatenate([box.lower, np.zeros(m)])
    for caps, outcome in ((rows.slack_cap[loose], HELD), (np.full(m, _INF), RELAXED)):
        upper = np.concatenate([box.upper, caps])
        x, status = backend.solve_qp(H, c, lower, upper, G, rows.rhs)
        if status == OPTIMAL:
            slack = np.zeros(k)
            slack[loose] = np.maximum(x[nv:], 0.0)
            return QpSolution(x[:nv], slack, outcome)
        if status != INFEASIBLE:
            break
    return QpSolution(np.zeros(nv), np.zeros(k), status)
