r"""Joint limits as one box on the joint velocity, rate-limited on every tick.

For joint j with previous command (or measured velocity) :math:`p`, period
:math:`\Delta t` and the limits of the robot, the box is the intersection of

* the **rate limit**, always imposed: :math:`|\dot q - p| \le a_{max} \Delta t`
  (with a jerk limit :math:`j_{max}`, the acceleration may also change by at most
  :math:`j_{max} \Delta t` from the last tick's);
* the **velocity limit** :math:`|\dot q| \le v_{max}`;
* the **position limit over the braking distance**: toward a limit kept
  ``margin`` inside the joint's range, with room :math:`\rho` left, the speed
  :math:`v` is held for :math:`\Delta t` and must then be brakeable at
  :math:`a_{max}` before the limit, :math:`v \tau + v^2 / (2 a_{max}) \le \rho`,
  so :math:`v \le a_{max}(\sqrt{\tau^2 + 2\rho/a_{max}} - \tau)` with
  :math:`\tau = \Delta t` (plus :math:`2 a_{max}/j_{max}` with a jerk limit, the time
  to turn the acceleration around). Inside the margin band (:math:`\rho < 0`) the
  joint may not move deeper; the objective pulls it back out
  (:class:`swqp.qp.tasks.JointRecovery`).

The braking bound is consistent with the rate limit: a command allowed on one tick
can be slowed by :math:`a_{max}\Delta t` on the next and still be allowed. A
conflict arises only when a tick starts with a velocity the limits did not allow
(a measured velocity, or a state that was put in the band from outside); then the
rate limit stands, the joint brakes as hard as it allows, and it is ``pinned``.
"""

from __future__ import annotations

import numpy as np

from swqp._validation import plain
from swqp.qp import _kernels
from swqp.qp.problem import JointBox

_NONE = np.zeros(0)


def joint_box(
    q: np.ndarray,
    qdot_prev: np.ndarray,
    dt: float,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    margin_rad: float,
    jerk_max: np.ndarray | None = None,
    accel_prev: np.ndarray | None = None,
) -> JointBox:
    """The box ``lower <= qdot <= upper`` of every joint, rad/s (module docstring).

    Args:
        q: (nv,) joint positions, rad.
        qdot_prev: (nv,) the last command (or the measured velocity), rad/s.
        dt: period the command is held, s.
        q_min, q_max, v_max, a_max: (nv,) limits, rad, rad/s, rad/s^2.
        margin_rad: the position limits are kept this far inside, rad.
        jerk_max: (nv,) jerk limits, rad/s^3, or None for none.
        accel_prev: (nv,) the last tick's acceleration, rad/s^2 (with ``jerk_max``).
    """
    jerk = _NONE if jerk_max is None else jerk_max
    accel = _NONE if accel_prev is None else accel_prev
    if jerk_max is not None and accel_prev is None:
        accel = np.zeros_like(q)
    # a robot model may hand out read-only or Fortran-ordered arrays: the kernel gets
    # C-ordered writable ones (another layout would compile it again, in the tick)
    lower, upper, pinned, depth = _kernels.joint_box(
        plain(q), plain(qdot_prev), dt, plain(q_min), plain(q_max), plain(v_max), plain(a_max),
        margin_rad, plain(jerk), plain(accel), jerk_max is not None,
    )  # fmt: skip
    return JointBox(lower, upper, pinned, depth)
