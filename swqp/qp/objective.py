r"""The QP objective: end-effector tracking, orientation hold, posture, damping (DESIGN 3.4).

.. math::

    \\|J_v \\dot q - v_{des}\\|^2 w_t + \\|J_\\omega \\dot q - \\omega_{des}\\|^2 w_o
    + \\|\\dot q - k_p (q_{nom} - q)\\|^2 w_p + \\lambda \\|\\dot q\\|^2

written as ``1/2 qdot^T H qdot + c^T qdot`` (constant dropped).
"""

from __future__ import annotations

import math

import numpy as np
from scipy.linalg.lapack import dgesv as _gesv

from swqp import _kernels
from swqp._validation import plain
from swqp.qp.problem import DistanceRows, Objective

#: the tick's objective in one compiled pass (False: the numpy functions below one by
#: one, the reference that the tests compare against)
_COMPILED = True


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """World-frame rotation vector taking ``current`` to ``target`` (both 3x3), rad.

    It is log(R_t R_c^T), the angular velocity that closes the error in 1 s.
    """
    rel = target @ current.T
    # scalar math: np.clip / np.arccos on a float cost ~10 us more
    cos = min(max(0.5 * (float(rel.trace()) - 1.0), -1.0), 1.0)
    angle = math.acos(cos)
    axis = np.array([rel[2, 1] - rel[1, 2], rel[0, 2] - rel[2, 0], rel[1, 0] - rel[0, 1]])
    sin = math.sin(angle)
    if sin > 1e-6:
        return axis * (angle / (2.0 * sin))
    if angle < 1e-3:  # small angle: log ~ vee(R - R^T)/2
        return 0.5 * axis
    # angle close to pi: axis from the diagonal of (R + I)/2
    diag = np.sqrt(np.maximum((np.diag(rel) + 1.0) / 2.0, 0.0))
    i = int(np.argmax(diag))
    vec = (rel[:, i] + rel[i, :]) / (4.0 * diag[i])
    vec[i] = diag[i]
    return angle * vec / np.linalg.norm(vec)


def null_space_projector(jv: np.ndarray) -> np.ndarray:
    """Damped projector N = I - J^T (J J^T + eps I)^-1 J onto the null space of ``jv`` (3, nv)."""
    nv = jv.shape[1]
    gram = jv @ jv.T
    gram.flat[::4] += 1e-6  # + eps I
    # LAPACK gesv straight from scipy: np.linalg.solve costs ~10 us more per call
    solved, info = _gesv(gram, jv)[2:]
    if info != 0:  # pragma: no cover - J J^T + eps I is positive definite
        solved = np.linalg.solve(gram, jv)
    out = jv.T @ solved
    out *= -1.0
    out.flat[:: nv + 1] += 1.0
    return out


def tracking_objective(
    jacobian: np.ndarray,
    v_des: np.ndarray,
    omega_des: np.ndarray,
    q: np.ndarray,
    q_nominal: np.ndarray,
    tracking_weight: float,
    orientation_weight: float,
    posture_weight: float,
    posture_gain: float,
    damping_weight: float,
    null: np.ndarray | None = None,
) -> Objective:
    """Objective of the velocity QP.

    Args:
        jacobian: (6, nv) end-effector Jacobian, linear rows first.
        v_des: (3,) end-effector linear velocity target, m/s.
        omega_des: (3,) angular velocity target, rad/s (ignored when its weight is 0).
        q, q_nominal: (nv,) current and nominal postures, rad.
        tracking_weight, orientation_weight, posture_weight, damping_weight: weights.
        posture_gain: k_p, 1/s.
        null: the null-space projector of ``jacobian[:3]``, if already computed.
    """
    jv = jacobian[:3]
    jw = jacobian[3:]
    nv = q.shape[0]
    H = tracking_weight * (jv.T @ jv)
    g = tracking_weight * (jv.T @ v_des)
    if orientation_weight > 0.0:
        H = H + orientation_weight * (jw.T @ jw)
        g = g + orientation_weight * (jw.T @ omega_des)
    if null is None:
        null = null_space_projector(jv)
    ntn = null.T @ null
    H = H + posture_weight * ntn
    H.flat[:: nv + 1] += damping_weight  # + damping_weight I
    g = g + posture_weight * posture_gain * (ntn @ (q_nominal - q))
    H *= 2.0
    g *= -2.0
    return Objective(H, g)


def body_repulsion(
    objective: Objective,
    null: np.ndarray,
    rows: DistanceRows,
    safety_m: float,
    influence_m: float,
    weight: float,
) -> Objective:
    r"""Add a soft reward for moving links away from nearby obstacles.

    The hard dampers only stop a link at the safety distance; a link pressed
    there can pin the arm while the end-effector target pulls elsewhere (a
    local minimum of the arm, not of the DS). This linear term -- the paper's
    null-space APF, as a secondary QP objective -- rewards each pair's distance
    rate with a weight growing linearly from 0 at the influence distance to
    ``weight`` at the safety distance, projected into the null space N of the
    end-effector task so that it never pulls the end-effector off its target:

    .. math:: c \leftarrow c - w N^T \sum_k \phi_k D_k^T, \quad
              \phi_k = \mathrm{clip}(1 - (d_k - d_s)/d_i, 0, 1)

    Args:
        objective: the tracking objective.
        null: (nv, nv) null-space projector of the end-effector task
            (:func:`null_space_projector`).
        rows: the distance rows of the same tick.
        safety_m, influence_m: d_s and d_i of the dampers, m.
        weight: w, in objective units per (m/s).
    """
    phi = np.minimum(np.maximum(1.0 - (rows.distance - safety_m) / influence_m, 0.0), 1.0)
    return Objective(objective.H, objective.c - weight * (null.T @ (phi @ rows.matrix)))


def tick_objective(
    target: np.ndarray,
    rotation: np.ndarray,
    jacobian: np.ndarray,
    v_des: np.ndarray,
    q: np.ndarray,
    q_nominal: np.ndarray,
    rows: DistanceRows,
    weights: np.ndarray,
) -> Objective:
    """The controller's objective of one tick: tracking, orientation hold toward
    ``target``, posture and damping, plus the body repulsion of ``rows``.

    It is :func:`tracking_objective` with ``omega_des = k_o``
    :func:`rotation_error` ``(target, rotation)`` and the projector of
    :func:`null_space_projector`, then :func:`body_repulsion` (when its weight is
    positive and there are rows), computed in one compiled pass with the same bits.

    Args:
        target, rotation: (3, 3) orientation to hold and current orientation.
        jacobian: (6, nv) end-effector Jacobian, linear rows first.
        v_des: (3,) end-effector linear velocity target, m/s.
        q, q_nominal: (nv,) current and nominal postures, rad.
        rows: the distance rows of the tick.
        weights: (9,) orientation gain k_o, tracking, orientation and posture
            weights, posture gain, damping weight, body-repulsion weight, and the
            dampers' safety and influence distances, m.
    """
    jv = jacobian[:3]
    if _COMPILED:
        # the arrays as the kernel is compiled for (plain: e.g. a Fortran-ordered Jacobian)
        args = [plain(a) for a in (target, rotation, jv, jacobian[3:], v_des, q, q_nominal)]
        H, c, ok = _kernels.tick_objective(*args, weights, rows.distance, rows.matrix)
        if ok:
            return Objective(H, c)
    k_o, w_t, w_o, w_p, k_p, w_d, w_b, safety, influence = weights.tolist()
    null = null_space_projector(jv)
    objective = tracking_objective(
        jacobian, v_des, k_o * rotation_error(target, rotation), q, q_nominal,
        w_t, w_o, w_p, k_p, w_d, null,
    )  # fmt: skip
    if w_b > 0.0 and rows.count:
        objective = body_repulsion(objective, null, rows, safety, influence, w_b)
    return objective
