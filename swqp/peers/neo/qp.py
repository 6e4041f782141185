r"""NEO's QP of one tick (:mod:`swqp.peers.neo`, step 2): the problem in the paper's form
as a value, the joint dampers, and its DAQP solve with swqp's
relaxation of rows that cannot all be met (docs/design.md §5.6).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from swqp.peers.neo.params import NeoParams
from swqp.qp import DistanceRows, JointBox
from swqp.qp.solvers import SLACK_CURVATURE

#: an infinite bound as DAQP takes it
_INF = 1e30
#: DAQP's constraint sense of an equality row (ACTIVE + IMMUTABLE)
_DAQP_EQUALITY = 5


@dataclass(frozen=True)
class NeoProblem:
    r"""One tick's QP in the paper's form, inspectable before it is solved.

    ``min 1/2 x^T Q x + c^T x  s.t.  A_eq x = b_eq,  A_in x <= b_in,  lower <= x <= upper``
    with :math:`x = [\dot q;\ \delta]`, N = nv + m.

    Attributes:
        Q: (N, N) diagonal, positive. c: (N,).
        A_eq: (m, N) :math:`[J_t\ I]`; b_eq: (m,) the servo velocity :math:`\nu`.
        A_in: (k, N) the velocity dampers, then the joint dampers; b_in: (k,).
        lower, upper: (N,) the joint box, then :math:`\mp\delta_{max}`.
        nv: number of joint velocities n.
        distance: (k_o,) distance of each velocity damper's pair, m (its first k_o rows).
        slack_cap: (k,) the slack each row may take in the capped relaxation (velocity
            dampers: ``DistanceRows.slack_cap``; joint dampers: unbounded).
        slack_weight: the relaxation's penalty per unit of row slack.
    """

    Q: np.ndarray
    c: np.ndarray
    A_eq: np.ndarray
    b_eq: np.ndarray
    A_in: np.ndarray
    b_in: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    nv: int
    distance: np.ndarray
    slack_cap: np.ndarray
    slack_weight: float

    def residuals(
        self, x: np.ndarray, slack: np.ndarray | None = None
    ) -> tuple[float, float, float]:
        """Worst violation by ``x`` (N,) of the equality, the rows (less their ``slack``)
        and the bounds, each >= 0."""
        eq = float(np.abs(self.A_eq @ x - self.b_eq).max(initial=0.0))
        lhs = self.A_in @ x - (0.0 if slack is None else slack)
        rows = float((lhs - self.b_in).max(initial=0.0))
        bounds = float(max((self.lower - x).max(), (x - self.upper).max(), 0.0))
        return eq, max(rows, 0.0), bounds


def joint_dampers(
    q: np.ndarray,
    q_min: np.ndarray,
    q_max: np.ndarray,
    stop_rad: float,
    influence_rad: float,
    gain: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Joint-position dampers ``A qdot <= b``: for room :math:`\rho < \rho_i` to a limit,
    :math:`\pm\dot q_j \le \eta (\rho - \rho_s)/(\rho_i - \rho_s)` (+ toward the upper
    limit, - toward the lower).

    Returns:
        (A (k, n), b (k,)), one row per joint and limit within ``influence_rad``.
    """
    n = q.shape[0]
    rows, rhs = [], []
    for sign, room in ((1.0, q_max - q), (-1.0, q - q_min)):
        for j in np.flatnonzero(room < influence_rad):
            row = np.zeros(n)
            row[j] = sign
            rows.append(row)
            rhs.append(gain * (room[j] - stop_rad) / (influence_rad - stop_rad))
    if not rows:
        return np.zeros((0, n)), np.zeros(0)
    return np.array(rows), np.array(rhs)


def neo_problem(
    task_jacobian: np.ndarray,
    nu: np.ndarray,
    error: float,
    manipulability_grad: np.ndarray,
    box: JointBox,
    dampers: DistanceRows,
    joint_rows: tuple[np.ndarray, np.ndarray],
    params: NeoParams,
    slack_weight: float,
) -> NeoProblem:
    r"""The tick's QP (:mod:`swqp.peers.neo`, step 2).

    Args:
        task_jacobian: (m, n) :math:`J_t`, the rows of J that ν commands.
        nu: (m,) the servo velocity.
        error: pose error e, m (+ rad).
        manipulability_grad: (n,) :math:`J_m`.
        box: the joint box, bounds of :math:`\dot q`.
        dampers: the velocity dampers as swqp rows ``D qdot >= r``.
        joint_rows: the joint dampers ``(A, b)``, ``A qdot <= b``.
        params: the gains.
        slack_weight: penalty per unit of row slack in the relaxation
            (``ControllerConfig.slack_weight``).
    """
    m, n = task_jacobian.shape
    size = n + m
    weights = np.concatenate(
        [
            np.full(n, params.joint_weight(error)),
            np.full(m, 1.0 / max(error, params.min_error)),
        ]
    )
    c = np.zeros(size)
    c[:n] = -params.manipulability_gain * manipulability_grad
    a_eq = np.hstack([task_jacobian, np.eye(m)])
    joint_a, joint_b = joint_rows
    # swqp's rows D qdot >= r are the paper's -D qdot <= -r
    a_in = np.zeros((dampers.count + joint_b.shape[0], size))
    a_in[: dampers.count, :n] = -dampers.matrix
    a_in[dampers.count :, :n] = joint_a
    b_in = np.concatenate([-dampers.rhs, joint_b])
    slack = np.full(m, params.max_slack)
    lower = np.concatenate([box.lower, -slack])
    upper = np.concatenate([box.upper, slack])
    caps = np.concatenate([dampers.slack_cap, np.full(joint_b.shape[0], _INF)])
    return NeoProblem(np.diag(weights), c, a_eq, nu.copy(), a_in, b_in, lower, upper, n,
                      dampers.distance, caps, slack_weight)  # fmt: skip


def solve_neo(problem: NeoProblem) -> tuple[np.ndarray | None, np.ndarray, str]:
    """Solve a :class:`NeoProblem` with DAQP (exact dual active set, equality rows as
    such), relaxing the rows that braking misses if it is infeasible (:mod:`swqp.peers.neo`).

    Returns:
        ``(x, row_slack, status)``: status ``"optimal"``, ``"held"``, ``"relaxed"``,
        ``"infeasible"`` or ``"failed: ..."``; x is ``None`` unless solved.
    """
    p = problem
    k = p.b_in.shape[0]
    none = np.zeros(k)
    x, status = _daqp(p.Q, p.c, p.A_eq, p.b_eq, p.A_in, p.b_in, p.lower, p.upper)
    if status != "infeasible" or k == 0:
        return x, none, status
    # z = [x, s]: min f(x) + w sum(s) + eps/2 |s|^2, A_in x - E s <= b_in, 0 <= s <= cap;
    # only the rows that the hardest braking (the box's point nearest qdot = 0) misses
    # get a slack, so the relaxed QP stays feasible (as swqp.qp.solvers.solve)
    brake_point = np.zeros(p.c.shape[0])
    brake_point[: p.nv] = np.clip(0.0, p.lower[: p.nv], p.upper[: p.nv])
    loose = np.flatnonzero(p.A_in @ brake_point > p.b_in)
    size, extra = p.c.shape[0], loose.size
    Q = np.zeros((size + extra, size + extra))
    Q[:size, :size] = p.Q
    Q[size:, size:] = SLACK_CURVATURE * np.eye(extra)
    c = np.concatenate([p.c, np.full(extra, p.slack_weight)])
    a_eq = np.hstack([p.A_eq, np.zeros((p.b_eq.shape[0], extra))])
    a_in = np.hstack([p.A_in, np.zeros((k, extra))])
    a_in[loose, size + np.arange(extra)] = -1.0
    lower = np.concatenate([p.lower, np.zeros(extra)])
    for caps, outcome in ((p.slack_cap[loose], "held"), (np.full(extra, _INF), "relaxed")):
        upper = np.concatenate([p.upper, caps])
        z, status = _daqp(Q, c, a_eq, p.b_eq, a_in, p.b_in, lower, upper)
        if z is not None:
            slack = none.copy()
            slack[loose] = np.maximum(z[size:], 0.0)
            return z[:size], slack, outcome
        if status != "infeasible":
            break
    return None, none, status


def _daqp(Q, c, a_eq, b_eq, a_in, b_in, lower, upper):  # noqa: ANN001, ANN202 - arrays
    """``min 1/2 x^T Q x + c^T x, a_eq x = b_eq, a_in x <= b_in, lower <= x <= upper`` by
    DAQP: ``(x, "optimal")``, ``(None, "infeasible")`` or ``(None, "failed: ...")``."""
    import daqp  # noqa: PLC0415 - a dependency; imported where it is used

    size, m, k = c.shape[0], b_eq.shape[0], b_in.shape[0]
    upper_all = np.concatenate([upper, b_eq, b_in])
    lower_all = np.concatenate([lower, b_eq, np.full(k, -_INF)])
    sense = np.zeros(size + m + k, dtype=np.int32)
    sense[size : size + m] = _DAQP_EQUALITY
    x, _, exitflag, _ = daqp.solve(Q, c, np.vstack([a_eq, a_in]), upper_all, lower_all, sense)
    if exitflag > 0:  # 1 optimal, 2 optimal with soft constraints
        return np.asarray(x, dtype=float), "optimal"
    if exitflag == -1:
        return None, "infeasible"
    return None, f"failed: DAQP exit flag {exitflag}"
