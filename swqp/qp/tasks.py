r"""The QP objective, as a sum of tasks (in the spirit of mink's tasks).

Each task is a small value with one method, ``objective(kin)``, that returns its
:class:`~swqp.qp.problem.Objective` for the tick's kinematics. A least-squares task
:math:`w \|A \dot q - b\|^2` contributes :math:`H = 2 w A^T A`, :math:`c = -2 w A^T b`.

* :class:`EndEffectorVelocity`: track the modulated end-effector velocity (primary).
* :class:`OrientationHold`: hold (or reach) a tool orientation, :math:`\omega = k_o
  \log(R_t R^T)`, the short way round or, where the joints' range asks for it
  (:func:`long_way_round`), the long way.
* :class:`NullSpacePosture`: a posture toward :math:`q_{nom}` in the null space
  :math:`N` of the end-effector's linear velocity (of its whole twist for a pose
  goal), so it never pulls the tool off its target.
* :class:`JointRecovery`: pulls a joint inside its margin band back to the band's
  edge (the joint box only forbids it to go deeper).
* :class:`Damping`: Tikhonov damping of :math:`\dot q`.
* :class:`BodyRepulsion`: the paper's null-space potential field inside the QP: a
  linear reward for links moving away from obstacles they approach.
* :class:`LinkSidestep`: links near an approaching moving obstacle move across its
  line of travel, out of its way, instead of being pushed ahead of it.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from swqp._validation import plain
from swqp.qp import _kernels
from swqp.qp.problem import DistanceRows, JointBox, Objective, Sidestep

if TYPE_CHECKING:
    from swqp.robots.base import RobotModel

#: damping of the null-space projector's inverse, m^2
_PROJECTOR_DAMPING = 1e-6
#: a goal rotation at least this far may be turned the long way round, rad (the long way
#: is then at most twice the short one)
LONG_WAY_MIN_RAD = 2.0 * math.pi / 3.0


@dataclass(frozen=True)
class Kinematics:
    """What the tasks read of one tick.

    Attributes:
        q: (nv,) joint positions, rad.
        jacobian: (6, nv) end-effector Jacobian, linear rows first.
        rotation: (3, 3) end-effector orientation.
        null: (nv, nv) projector onto the null space of ``jacobian[:3]``.
    """

    q: np.ndarray
    jacobian: np.ndarray
    rotation: np.ndarray
    null: np.ndarray

    @staticmethod
    def of(q: np.ndarray, jacobian: np.ndarray, rotation: np.ndarray) -> Kinematics:
        return Kinematics(q, jacobian, rotation, null_space_projector(jacobian[:3]))


def null_space_projector(jv: np.ndarray) -> np.ndarray:
    """Damped projector ``N = I - J^T (J J^T + eps I)^-1 J`` onto the null space of ``jv``."""
    return _kernels.null_space_projector(plain(jv), _PROJECTOR_DAMPING)


def twist_null_space_projector(jacobian: np.ndarray) -> np.ndarray:
    """Damped projector ``N = I - J^T (J J^T + eps I)^-1 J`` onto the null space of the
    whole (6, nv) end-effector Jacobian (linear and angular rows)."""
    gram = jacobian @ jacobian.T + _PROJECTOR_DAMPING * np.eye(jacobian.shape[0])
    return np.eye(jacobian.shape[1]) - jacobian.T @ np.linalg.solve(gram, jacobian)


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector log(R_t R_c^T) taking ``current`` to ``target``, rad."""
    rel = target @ current.T
    cos = min(max(0.5 * (float(rel.trace()) - 1.0), -1.0), 1.0)
    angle = math.acos(cos)
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    sin = math.sin(angle)
    if sin > 1e-6:
        return axis * (angle / (2.0 * sin))
    if angle < 1e-3:  # small angle: log ~ vee(R - R^T) / 2
        return 0.5 * axis
    # angle near pi: the axis from the diagonal of (R + I) / 2
    diag = np.sqrt(np.maximum((np.diag(rel) + 1.0) / 2.0, 0.0))
    i = int(np.argmax(diag))
    vec = (rel[:, i] + rel[i, :]) / (4.0 * diag[i])
    vec[i] = diag[i]
    return angle * vec / np.linalg.norm(vec)


@functools.lru_cache(maxsize=8)
def _zero(nv: int) -> Objective:
    """The objective of a task with nothing to do (read-only arrays, shared)."""
    H, c = np.zeros((nv, nv)), np.zeros(nv)
    H.setflags(write=False)
    c.setflags(write=False)
    return Objective(H, c)


@functools.lru_cache(maxsize=8)
def _damping(weight: float, nv: int) -> Objective:
    """``weight * |qdot|^2`` (read-only arrays, shared)."""
    H = 2.0 * weight * np.eye(nv)
    H.setflags(write=False)
    c = _zero(nv).c
    return Objective(H, c)


def _least_squares(weight: float, A: np.ndarray, b: np.ndarray) -> Objective:
    """``weight * |A x - b|^2`` as ``(H, c)``."""
    n = A.shape[1]
    H, c = np.zeros((n, n)), np.zeros(n)
    _kernels.add_least_squares(H, c, weight, plain(A), plain(b))
    return Objective(H, c)


@dataclass(frozen=True)
class EndEffectorVelocity:
    """Track the end-effector's linear velocity ``v_des`` (3,), m/s; weight in (s/m)^2."""

    v_des: np.ndarray
    weight: float

    def objective(self, kin: Kinematics) -> Objective:
        return _least_squares(self.weight, kin.jacobian[:3], self.v_des)


@dataclass(frozen=True)
class OrientationHold:
    r"""Turn the tool toward ``target`` (3, 3) at ``gain`` (1/s) of the error, in the null
    space of the end effector's position: ``weight * |J_w N qdot - omega|^2``, so the
    position stays the primary task (it is met first; the orientation takes what the
    arm has left). ``weight >= 0``; 0 leaves the orientation free. With ``long_way`` the
    error is taken the long way round, :math:`-(2\pi - \theta) u` for the rotation
    :math:`\theta u` of :func:`rotation_error`."""

    target: np.ndarray
    weight: float
    gain: float
    long_way: bool = False

    def objective(self, kin: Kinematics) -> Objective:
        if self.weight == 0.0:
            return _zero(kin.q.shape[0])
        error = rotation_error(self.target, kin.rotation)
        if self.long_way:
            angle = float(np.linalg.norm(error))
            if angle > 1e-9:
                error = error * (1.0 - 2.0 * math.pi / angle)
        return _least_squares(self.weight, kin.jacobian[3:] @ kin.null, self.gain * error)


def long_way_round(
    jacobian: np.ndarray,
    q: np.ndarray,
    error: np.ndarray,
    q_lower: np.ndarray,
    q_upper: np.ndarray,
) -> bool:
    r"""Whether to turn the tool the long way round to a goal rotation ``error`` (3,)
    (:func:`rotation_error`, rad) away, at joints ``q`` with the (6, nv) ``jacobian``.

    A wrist joint that reaches its limit part way through the turn stops the tool with
    its rotation off, where turning the other way round would have stayed in range. To
    first order the turn :math:`\omega` with the tool's position held moves the joints
    by :math:`J^+ [0; \omega]`: the way round whose displacement leaves the joints more
    room to their range (``q_lower``, ``q_upper``, rad) is taken, for rotations of at
    least :data:`LONG_WAY_MIN_RAD` (below, the short way).
    """
    angle = float(np.linalg.norm(error))
    if angle < LONG_WAY_MIN_RAD:
        return False
    gram = jacobian @ jacobian.T + _PROJECTOR_DAMPING * np.eye(6)

    def room(turn: np.ndarray) -> float:
        dq = jacobian.T @ np.linalg.solve(gram, np.concatenate([np.zeros(3), turn]))
        moved = q + dq
        return float(np.minimum(q_upper - moved, moved - q_lower).min())

    return room(error * (1.0 - 2.0 * math.pi / angle)) > room(error)


@dataclass
class TurnWay:
    """Which way round the tool turns to a pose goal's rotation: decided on the first
    tick that turns toward a rotation (:func:`long_way_round`), kept until the turn has
    passed half a turn (the short way's axis then flips: it is the way the tool turns)."""

    goal: bytes = b""
    long: bool = False
    last: np.ndarray | None = None

    def long_way(
        self, robot: RobotModel, q: np.ndarray, error: np.ndarray, goal: bytes, margin_rad: float
    ) -> bool:
        """Whether to turn the long way round to the goal rotation ``goal`` (its bytes),
        ``error`` (:func:`rotation_error`) away, for ``robot`` at ``q`` with its joint
        limits ``margin_rad`` inside."""
        if goal != self.goal or self.last is None:
            lower, upper = robot.q_min + margin_rad, robot.q_max - margin_rad
            self.goal = goal
            self.long = long_way_round(robot.ee_jacobian(), q, error, lower, upper)
        else:
            self.long = self.long and float(error @ self.last) >= 0.0
        self.last = error
        return self.long


@dataclass(frozen=True)
class NullSpacePosture:
    """``weight * |N (qdot - gain (q_nominal - q))|^2``: the posture, in the null space
    ``N`` of the end effector's linear velocity (``kin.null``) or, for a pose goal, of its
    whole twist (:func:`twist_null_space_projector`). In the position's null space alone
    the posture competes with the goal rotation, which lives there too, and the two
    settle at a lasting orientation error; in the twist's the posture takes only what
    the pose leaves. ``pose`` in [0, 1] is the twist's share of the weight (a pose goal
    tracked in full: 1; its rotation faded far from the goal: less, and the posture
    takes the position's null space for the rest)."""

    q_nominal: np.ndarray
    weight: float
    gain: float
    pose: float = 0.0

    def objective(self, kin: Kinematics) -> Objective:
        pull = self.gain * (self.q_nominal - kin.q)
        parts = []
        if self.pose < 1.0:
            parts.append(_least_squares((1.0 - self.pose) * self.weight, kin.null, kin.null @ pull))
        if self.pose > 0.0:
            null = twist_null_space_projector(kin.jacobian)
            parts.append(_least_squares(self.pose * self.weight, null, null @ pull))
        return sum(parts[1:], parts[0])


@dataclass(frozen=True)
class JointRecovery:
    """Pull joints in their margin band back toward its edge at ``gain`` (1/s) of the depth.

    ``weight * sum_j (qdot_j - gain * depth_j)^2`` over the joints in the band
    (``box.band_depth``, rad): the speed that closes ``gain`` of the depth per second.
    """

    box: JointBox
    weight: float
    gain: float

    def objective(self, kin: Kinematics) -> Objective:
        recovering = self.box.recovering
        if not recovering.any():
            return _zero(kin.q.shape[0])
        mask = recovering.astype(float)
        H = np.diag(2.0 * self.weight * mask)
        return Objective(H, -2.0 * self.weight * mask * (self.gain * self.box.band_depth))


@dataclass(frozen=True)
class Damping:
    """``weight * |qdot|^2``."""

    weight: float

    def objective(self, kin: Kinematics) -> Objective:
        return _damping(self.weight, kin.q.shape[0])


#: approach speed at which the links' sidestep has its full weight, m/s (LinkSidestep)
SIDESTEP_FULL_SPEED_MPS = 0.1


def _proximity(distance: np.ndarray, safety_m: float, influence_m: float) -> np.ndarray:
    """phi = clip(1 - (d - d_s)/d_i, 0, 1): 0 at the influence distance, 1 at d_s."""
    return np.clip(1.0 - (distance - safety_m) / influence_m, 0.0, 1.0)


@dataclass(frozen=True)
class BodyRepulsion:
    r"""A linear reward for links moving away from the obstacles of nearby rows.

    .. math:: c = -w N^T \sum_k \phi_k D_k^T, \quad
              \phi_k = \mathrm{clip}(1 - (d_k - d_s)/d_i, 0, 1)

    ``phi`` grows from 0 at the influence distance to 1 at the safety distance; the
    reward is projected into the null space N so that it never pulls the tool off
    its target. Weight ``w`` per m/s of distance rate.
    """

    rows: DistanceRows
    weight: float
    safety_m: float
    influence_m: float

    def objective(self, kin: Kinematics) -> Objective:
        nv = kin.q.shape[0]
        if self.weight <= 0.0 or self.rows.count == 0:
            return _zero(nv)
        phi = _proximity(self.rows.distance, self.safety_m, self.influence_m)
        return Objective(np.zeros((nv, nv)), -self.weight * (kin.null.T @ (phi @ self.rows.matrix)))


@dataclass(frozen=True)
class LinkSidestep:
    r"""Links leave the path of an approaching moving set (:class:`~swqp.qp.problem.Sidestep`).

    .. math:: \sum_k w\,\phi_k s_k \left(t_k^T J_k \dot q - \sigma a_k\right)^2,
              \quad \phi_k = \mathrm{clip}(1 - (d_k - d_s)/d_i, 0, 1),
              \quad s_k = \min(a_k / a_{full}, 1)^2

    in the whole joint space: a link about to be hit matters more than the tool's
    path. a_k = n_k^T v_k is the approach speed, a_full
    :data:`SIDESTEP_FULL_SPEED_MPS`. A least-squares term also brakes every other
    lateral motion of the link, so a slow approach gets a weak term: at full weight
    for slowly drifting sets it held the links still among the paper's oscillating
    spheres (the way to the goal took twice as long, and an arm so delayed was caught
    between two spheres). Weight ``w`` in (s/m)^2, ``gain`` σ the lateral speed per
    m/s of approach.
    """

    sidestep: Sidestep | None
    weight: float
    gain: float
    safety_m: float
    influence_m: float

    def objective(self, kin: Kinematics) -> Objective:
        nv = kin.q.shape[0]
        side = self.sidestep
        if side is None or self.weight <= 0.0 or self.gain <= 0.0:
            return _zero(nv)
        phi = _proximity(side.distance, self.safety_m, self.influence_m)
        phi *= np.minimum(side.speed / SIDESTEP_FULL_SPEED_MPS, 1.0) ** 2
        if not phi.any():
            return _zero(nv)
        weighted = (2.0 * self.weight * phi)[:, None] * side.matrix
        return Objective(weighted.T @ side.matrix, -(weighted.T @ (self.gain * side.speed)))


def total_objective(kin: Kinematics, tasks: tuple) -> Objective:
    """The sum of the tasks' objectives."""
    nv = kin.q.shape[0]
    H = np.zeros((nv, nv))
    c = np.zeros(nv)
    for task in tasks:
        part = task.objective(kin)
        if part is _zero(nv):
            continue
        H += part.H
        c += part.c
    return Objective(H, c)
