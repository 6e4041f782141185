"""The gains of NEO (:mod:`swqp.peers.neo`), with the paper's values where it gives them."""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

from swqp.errors import InvalidInputError


@dataclass(frozen=True)
class NeoParams:
    r"""The gains of NEO (:mod:`swqp.peers.neo`). The distances come from the
    :class:`~swqp.ControllerConfig` the controller is given: :math:`d_s` =
    ``link_clearance_m``, :math:`d_i - d_s` = ``influence_distance_m``, :math:`\rho_s` =
    ``joint_margin_rad``, as for swqp's own rows.

    Attributes:
        servo_gain: k of the P-servo, 1/s (the paper leaves it to the user; swqp's
            ``attractor_gain``, so both methods ask for the same speed in free space).
        max_linear_speed_mps: cap on the servo's linear velocity, m/s (swqp's
            ``max_ee_speed_mps``).
        max_angular_speed_rps: cap on the servo's angular velocity, rad/s.
        joint_velocity_weight: :math:`\lambda_q` far from the goal (paper: 0.01).
        goal_joint_velocity_weight: :math:`\lambda_q` at the goal, reached linearly over
            the last ``weight_ramp_m`` of pose error; it damps the manipulability's
            null-space motion once the arm arrives.
        weight_ramp_m: pose error below which :math:`\lambda_q` grows, m (+ rad).
        min_error: floor of e in :math:`\lambda_\delta = 1/e`, m (+ rad): keeps Q finite.
        manipulability_gain: :math:`k_m`, weight of :math:`-J_m` in c (paper: 1).
        damper_gain_mps: :math:`\xi` of the velocity dampers, m/s (paper: 1).
        joint_damper_gain: :math:`\eta` of the joint dampers, rad/s (paper: 1).
        joint_influence_rad: :math:`\rho_i`, room to a limit below which its joint damper
            acts, rad (paper: 0.9).
        max_slack: :math:`\delta_{max}`, bound of each slack, m/s or rad/s (paper: 10).
    """

    servo_gain: float = 2.0
    max_linear_speed_mps: float = 0.25
    max_angular_speed_rps: float = 1.0
    joint_velocity_weight: float = 0.01
    goal_joint_velocity_weight: float = 1.0
    weight_ramp_m: float = 0.1
    min_error: float = 1e-3
    manipulability_gain: float = 1.0
    damper_gain_mps: float = 1.0
    joint_damper_gain: float = 1.0
    joint_influence_rad: float = 0.9
    max_slack: float = 10.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                raise InvalidInputError(f"NeoParams.{f.name} must be a number, got {value!r}")
            if not math.isfinite(value) or value < 0.0:
                raise InvalidInputError(f"NeoParams.{f.name} must be finite and >= 0, got {value}")
            if value == 0.0 and f.name != "manipulability_gain":
                raise InvalidInputError(f"NeoParams.{f.name} must be > 0, got {value}")

    def joint_weight(self, error: float) -> float:
        r""":math:`\lambda_q` at pose error ``error``: ``joint_velocity_weight`` beyond
        ``weight_ramp_m``, growing linearly to ``goal_joint_velocity_weight`` at 0."""
        near = max(0.0, 1.0 - error / self.weight_ramp_m)
        far, goal = self.joint_velocity_weight, self.goal_joint_velocity_weight
        return far + (goal - far) * near
