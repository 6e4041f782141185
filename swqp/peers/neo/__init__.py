r"""NEO, a peer of swqp: a reactive QP with velocity dampers, manipulability and slack.

J. Haviland and P. Corke, "NEO: A Novel Expeditious Optimisation Algorithm for Reactive
Motion Control of Manipulators", IEEE Robotics and Automation Letters 6(2), 2021
(arXiv:2010.08686). Written from the paper on swqp's robot model; it has no star world and
no modulation: obstacles enter only as velocity dampers on their real shapes.

Per control tick, with the joints :math:`q`, the tool position :math:`x`, rotation
:math:`R` and its world-frame Jacobian :math:`J` (6 x n), and the goal :math:`x_g` (with a
rotation :math:`R_g` for a pose goal):

1. **P-servo** (the paper's resolved-rate motion control): the spatial velocity toward the
   goal, :math:`\nu = k\,[x_g - x;\ \log(R_g R^T)]`, each part scaled down (not turned) to
   its speed cap. A position goal has the linear rows only (m = 3), a pose goal all six
   (m = 6); :math:`J_t` is the matching rows of J.
2. **QP** (the paper's Eq. of NEO) in :math:`x = [\dot q;\ \delta] \in \mathbb{R}^{n+m}`,
   :math:`\delta` the slack of the end-effector velocity:

   .. math::

       \min_x\ \tfrac12 x^T Q x + c^T x \quad\text{s.t.}\quad
       [J_t\ \ I_m]\, x = \nu,\qquad A x \le b,\qquad x^- \le x \le x^+

   * :math:`Q = \mathrm{diag}(\lambda_q I_n, \lambda_\delta I_m)` with
     :math:`\lambda_\delta = 1/e`, e the pose error :math:`\|x_g - x\| + \|\log(R_g R^T)\|`
     (m + rad), so that slack costs more the nearer the goal; :math:`\lambda_q` grows from
     ``joint_velocity_weight`` to ``goal_joint_velocity_weight`` over the last
     ``weight_ramp_m`` of error, so that the arm comes to rest at the goal.
   * :math:`c = [-k_m J_m;\ 0]`, :math:`J_m` the manipulability Jacobian,
     :math:`\partial m/\partial q_i = m\,\mathrm{tr}((J J^T)^{-1} J H_i^T)` of Yoshikawa's
     :math:`m = \sqrt{\det J J^T}`, with :math:`H_i = \partial J/\partial q_i` the kinematic
     Hessian (:mod:`swqp.peers.manipulability`): the QP maximises manipulability.
   * **Velocity dampers** (Faverjon & Tournassoud, as in the paper), one per (link
     capsule, obstacle) pair at its closest points with distance :math:`d < d_i`:
     :math:`-n^T (J_p(w)\,\dot q - v_o) \le \xi\,(d - d_s)/(d_i - d_s)`, with n the unit
     normal from the obstacle toward the witness w, :math:`v_o` the obstacle's velocity,
     :math:`d_s` = ``link_clearance_m`` and :math:`d_i = d_s +` ``influence_distance_m``
     (:func:`swqp.qp.distance.pair_distances` and :func:`~swqp.qp.distance.distance_rows`
     on the uninflated obstacles).
   * **Joint dampers**: a joint with room :math:`\rho < \rho_i` to a limit gets
     :math:`\pm\dot q_j \le \eta\,(\rho - \rho_s)/(\rho_i - \rho_s)`, :math:`\rho_s` =
     ``joint_margin_rad``.
   * **Bounds**: :math:`\dot q` in swqp's rate-limited joint box (:func:`swqp.qp.joint_box`:
     the velocity limits of the paper, intersected with the rate limit and the braking
     distance that every swqp method obeys), :math:`|\delta| \le \delta_{max}`.

3. **Safety**, swqp's own (docs/design.md §5.6, §6.2): when the dampers cannot all be met
   inside the box, the rows that the hardest braking misses get a slack with the exact
   penalty ``slack_weight``, first capped (``DistanceRows.slack_cap``: a link inside d_s
   keeps its distance), then uncapped, flag ``"distance_slack"``. The answer's
   :math:`\dot q` is clipped into the joint box and checked against every row; a failed
   solve or a violated row gives the braking command of :func:`swqp.safety_filter.brake`,
   flag ``"solver_failure"``. So a campaign compares control laws, not safety layers.

What swqp adds for the campaign's report, and nothing else: the speed caps of the
P-servo (the same linear cap as swqp's field), and the flags ``"stagnation"``,
``"unreachable"`` and ``"goal_reached"`` (:class:`swqp.stagnation.GoalProgress`; NEO
neither recovers nor settles). The paper has no self-collision rows, and neither has this.
"""

from swqp.peers.neo.controller import NeoController, NeoStep, servo_velocity
from swqp.peers.neo.params import NeoParams
from swqp.peers.neo.qp import NeoProblem, joint_dampers, neo_problem, solve_neo

__all__ = [
    "joint_dampers",
    "neo_problem",
    "NeoController",
    "NeoParams",
    "NeoProblem",
    "NeoStep",
    "servo_velocity",
    "solve_neo",
]
