r"""Yoshikawa's manipulability of a serial arm's tool and its gradient in the joints,
from the tool's Jacobian alone (NEO's linear term, :mod:`swqp.peers.neo`).

T. Yoshikawa, "Manipulability of Robotic Mechanisms", IJRR 4(2), 1985: :math:`m =
\sqrt{\det J J^T}`. Its gradient goes through the kinematic Hessian
:math:`\partial J/\partial q_i`, which for revolute joints follows from J's columns (the
derivation is in :func:`manipulability_jacobian`).
"""

from __future__ import annotations

import math

import numpy as np


def manipulability_jacobian(jacobian: np.ndarray) -> tuple[float, np.ndarray]:
    r"""Yoshikawa's manipulability :math:`m = \sqrt{\det J J^T}` and its gradient
    :math:`J_m` (n,) for a serial chain of revolute joints (every swqp robot).

    The kinematic Hessian comes from J's own columns, :math:`J = [v_j; z_j]` (linear
    velocity of the tool point, joint axis): column j of :math:`H_i = \partial J/\partial
    q_i` has the angular part :math:`z_i \times z_j` for i < j (0 otherwise), and the linear
    part :math:`z_i \times v_j` for i <= j and :math:`z_j \times v_i` for i > j. Then
    :math:`\partial m/\partial q_i = m\,\mathrm{tr}((J J^T)^{-1} J H_i^T)` (from
    :math:`d \det A = \det A\,\mathrm{tr}(A^{-1} dA)`). Joint i turns every later axis,
    :math:`\partial z_j = z_i \times z_j`, and the lever of joint j rigidly when i <= j;
    when i > j it moves only the tool point, by :math:`v_i`.

    Args:
        jacobian: (6, n) world-frame Jacobian of the tool, rows linear then angular.

    Returns:
        (m, J_m); at a singularity (det <= 0) m = 0 and J_m = 0.
    """
    n = jacobian.shape[1]
    linear, axes = jacobian[:3].T, jacobian[3:].T  # (n, 3) each
    gram = jacobian @ jacobian.T
    det = float(np.linalg.det(gram))
    if not det > 0.0:
        return 0.0, np.zeros(n)
    m = math.sqrt(det)
    i, j = np.indices((n, n))
    z_v = np.cross(axes[:, None, :], linear[None, :, :])  # [i, j] = z_i x v_j
    z_z = np.cross(axes[:, None, :], axes[None, :, :])  # [i, j] = z_i x z_j
    hess_linear = np.where((i <= j)[..., None], z_v, z_v.transpose(1, 0, 2))
    hess_angular = np.where((i < j)[..., None], z_z, 0.0)
    hessian = np.concatenate([hess_linear, hess_angular], axis=2)  # [i, j, :] = column j of H_i
    weighted = np.linalg.solve(gram, jacobian)  # (J J^T)^-1 J, (6, n)
    return m, m * np.einsum("ijr,rj->i", hessian, weighted)
