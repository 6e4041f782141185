"""Joint limits as a box on the joint velocity (DESIGN 3.4).

Three limits are intersected per joint:

* position, with a margin, turned into a velocity bound two ways: the distance
  left may be closed by at most ``gain`` per step, and the speed toward a limit
  never exceeds the speed from which the joint can still brake in time,
  ``sqrt(2 a_max d)``;
* the Franka velocity limits ``|qdot| <= v_max``;
* the acceleration limits relative to the previous command,
  ``|qdot - qdot_prev| <= a_max dt``.

``qdot = 0`` satisfies the first two whenever ``q`` is inside its limits with
margin; with the braking bound the previous command is itself always within
reach of a feasible box, so a conflict only arises when the state starts in
the margin band or the previous command came from elsewhere. Then the
acceleration bound gives way and the joint is flagged.
"""

from __future__ import annotations

import numpy as np

from swqp._kernels import joint_box
from swqp._validation import plain
from swqp.qp.problem import JointBounds

#: the box in one compiled pass (False: the numpy expression below, the reference the
#: tests compare against)
_COMPILED = True


def joint_velocity_bounds(
    q: np.ndarray,
    qdot_prev: np.ndarray,
    dt: float,
    q_min: np.ndarray,
    q_max: np.ndarray,
    v_max: np.ndarray,
    a_max: np.ndarray,
    margin_rad: float,
    gain: float,
) -> JointBounds:
    """Box ``lower <= qdot <= upper`` of every joint, rad/s.

    Args:
        q, qdot_prev: (nv,) current position, rad, and previous command, rad/s.
        dt: control period, s.
        q_min, q_max, v_max, a_max: (nv,) limits, rad, rad/s, rad/s^2.
        margin_rad: the position limits are kept this far inside, rad.
        gain: fraction in (0, 1] of the distance to a limit closed per step.
    """
    if _COMPILED:  # the same maths joint by joint, compiled (the same bits)
        lower = np.empty(q.shape[0])
        upper = np.empty(q.shape[0])
        relaxed = np.empty(q.shape[0], dtype=bool)
        arrays = [plain(a) for a in (q, qdot_prev, q_min, q_max, v_max, a_max)]  # as compiled
        q, qdot_prev, q_min, q_max, v_max, a_max = arrays
        joint_box(
            q, qdot_prev, dt, q_min, q_max, v_max, a_max, margin_rad, gain, lower, upper, relaxed
        )
        return JointBounds(lower, upper, relaxed)
    # Both sides at once, as speeds toward the limit: row 0 the upper limit, row 1
    # the lower one negated (negation is exact, so this is the one-sided maths).
    room = np.empty((2, q.shape[0]))
    np.subtract(q_max - margin_rad, q, out=room[0])
    np.subtract(q, q_min + margin_rad, out=room[1])
    brake = np.sqrt(2.0 * a_max * np.maximum(room, 0.0))
    closing = gain * room / dt
    toward = np.minimum(closing, brake)
    inside = room < 0.0
    if inside.any():
        # inside the margin band the bound pushes back out, never faster than v_max
        toward = np.where(inside, np.maximum(closing, -v_max), toward)
    hard = np.minimum(toward, v_max)
    hard_upper = hard[0]
    hard_lower = -hard[1]
    lower = np.maximum(hard_lower, qdot_prev - a_max * dt)
    upper = np.minimum(hard_upper, qdot_prev + a_max * dt)
    relaxed = lower > upper
    if relaxed.any():
        # acceleration gives way: move as close to the previous command as the
        # hard box allows
        nearest = np.clip(qdot_prev, hard_lower, hard_upper)
        lower = np.where(relaxed, np.minimum(nearest, hard_upper), lower)
        upper = np.where(relaxed, np.maximum(nearest, hard_lower), upper)
    return JointBounds(lower, upper, relaxed)
