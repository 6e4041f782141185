r"""The seed paper's execution layer: damped IK plus null-space APF (paper, "Franka
Kinematics and Control" and "Null-Space Arm-Body Avoidance").

swqp replaces this layer by the whole-body QP (docs/design.md §1.1 and §5); it is kept as a
faithful baseline, so that the QP can be compared with what the paper did. Per
control tick, for the current joints :math:`q` and the modulated end-effector
velocity :math:`\dot x_{mod}`:

1. IK target :math:`x_{target} = x + \dot x_{mod}\,\Delta t`; joint target
   :math:`q_{IK} = \mathrm{IK}(x_{target}, q)`: damped least squares on the
   end-effector position, seeded at :math:`q`, joints clamped to their limits
   inside the iteration (the paper: PyBullet's ``calculateInverseKinematics``
   with joint limits).
2. Repulsion: every link capsule is sampled at three fractions of its segment;
   each sample :math:`p` with :math:`\Gamma(p) < \Gamma_0 = 1.6` for a set adds
   :math:`J_p^\top n(p)\, m(\Gamma)` (Jacobian transpose of a push along the set's
   outward normal) to :math:`\Delta q_{corr}`, with the magnitude

   .. math:: m(\Gamma) = k_{apf}\,\frac{\Gamma_0 - \Gamma}{\Gamma_0 - 1},

   zero at :math:`\Gamma_0`, :math:`k_{apf}` at the boundary, growing further
   inside (bounded: :math:`k_{apf}\,\Gamma_0/(\Gamma_0 - 1)` at the reference point).
3. Posture: :math:`\Delta q_{corr} \mathrel{+}= k_{post}\,(q_{nominal} - q)`.
4. Null space of the end-effector position Jacobian :math:`J` (3 x nv):
   :math:`\Delta q_{ns} = N\,\Delta q_{corr}`, :math:`N = I - J^\dagger J`, then
   the whole vector is scaled so that :math:`\|\Delta q_{ns}\| \le 0.07` rad
   (scaling, not per-joint clipping, keeps it in the null space).
5. Exponential smoothing, :math:`\alpha = 0.10`:
   :math:`s_k = \alpha\,\Delta q_{ns} + (1 - \alpha)\,s_{k-1}`. A convex
   combination of steps of norm <= 0.07 rad, so :math:`\|s_k\| \le 0.07` rad too.
6. :math:`q_{cmd} = \mathrm{clip}(q_{IK} + s_k, q_{min}, q_{max})`.

The paper sends :math:`q_{cmd}` to PyBullet position control at 40 Hz. Here the
command is the joint velocity :math:`(q_{cmd} - q)/\Delta t`, clipped per joint to
the robot's velocity limits so that a simulator receives a bounded command. That
clip is the only addition: there are no hard collision constraints, no
acceleration limits and no joint-limit margin (the paper had none).

The paper's constants are per control tick at 40 Hz (:math:`\Delta t` = 25 ms).
They are used per tick unchanged at any other rate: at 100 Hz the 0.07 rad cap
allows 7 rad/s of null-space motion (the velocity clip then binds) and the
smoothing time constant shrinks from 0.24 s to 0.095 s.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from swqp._validation import as_positive, as_vector
from swqp.errors import InvalidInputError
from swqp.robots.base import RobotModel

#: statuses of an :class:`ApfStep`
STATUS_OK = "ok"
STATUS_DEGENERATE = "degenerate"


@dataclass(frozen=True)
class ApfParams:
    """Constants of :class:`ApfIk`. Defaults are the paper's where it gives them.

    Attributes:
        gamma_threshold: :math:`\\Gamma_0`; a link sample with Γ below it is
            repelled (paper: 1.6).
        sample_fractions: fractions along each capsule segment where the link is
            sampled (paper: three fractions of the segment between consecutive
            joint origins, values not given). The capsule ends and middle: the
            capsules of :meth:`RobotModel.capsule_segments` cover the link body,
            so its ends are the link's extreme points.
        max_null_step_rad: cap on the norm of the null-space step per tick, rad
            (paper: 0.07).
        smoothing_alpha: weight α of the newest null-space step in the
            exponential moving average, in (0, 1] (paper: 0.10).
        dls_damping_m: damping λ of the IK step
            :math:`\\Delta q = J^\\top (J J^\\top + \\lambda^2 I)^{-1} e`, m (paper:
            not given; PyBullet's DLS is damped too). 0.05 m barely shortens a
            step where the singular values of J (0.3-0.9 m) are normal and bounds
            it near a singularity.
        ik_iterations: maximum DLS iterations per tick (paper: not given;
            PyBullet's ``calculateInverseKinematics`` defaults to 20).
        ik_tolerance_m: the iterations stop once the position error is below
            this, m (PyBullet's ``residualThreshold`` default 1e-4).
        apf_gain: :math:`k_{apf}`, joint step per metre of lever arm at the
            boundary Γ = 1, rad/m (paper: not given). 1.0 makes a sample at the
            boundary alone saturate the 0.07 rad cap for lever arms > 7 cm.
        posture_gain: :math:`k_{post}`, fraction of the posture error
            :math:`q_{nominal} - q` added to the correction per tick (paper: not
            given). 0.05 keeps posture well below repulsion inside the band.
        pinv_rcond: singular values of J below ``pinv_rcond`` times the largest
            are treated as zero in :math:`J^\\dagger` (a rank-deficient J then has a
            larger null space instead of a huge pseudo-inverse).
    """

    gamma_threshold: float = 1.6
    sample_fractions: tuple[float, ...] = (0.0, 0.5, 1.0)
    max_null_step_rad: float = 0.07
    smoothing_alpha: float = 0.10
    dls_damping_m: float = 0.05
    ik_iterations: int = 20
    ik_tolerance_m: float = 1e-4
    apf_gain: float = 1.0
    posture_gain: float = 0.05
    pinv_rcond: float = 1e-6

    def __post_init__(self) -> None:
        if not np.isfinite(self.gamma_threshold) or self.gamma_threshold <= 1.0:
            raise InvalidInputError(
                f"ApfParams.gamma_threshold must be > 1, got {self.gamma_threshold!r}"
            )
        fractions = np.asarray(self.sample_fractions, dtype=float)
        if fractions.ndim != 1 or fractions.size == 0 or np.any((fractions < 0) | (fractions > 1)):
            raise InvalidInputError(
                f"ApfParams.sample_fractions must be a non-empty list in [0, 1], "
                f"got {self.sample_fractions!r}"
            )
        if not 0.0 < self.smoothing_alpha <= 1.0:
            raise InvalidInputError(
                f"ApfParams.smoothing_alpha must be in (0, 1], got {self.smoothing_alpha!r}"
            )
        if self.ik_iterations < 1:
            raise InvalidInputError(
                f"ApfParams.ik_iterations must be >= 1, got {self.ik_iterations!r}"
            )
        positive = {
            "max_null_step_rad": self.max_null_step_rad,
            "dls_damping_m": self.dls_damping_m,
            "ik_tolerance_m": self.ik_tolerance_m,
            "pinv_rcond": self.pinv_rcond,
        }
        for name, value in positive.items():
            if not np.isfinite(value) or value <= 0:
                raise InvalidInputError(f"ApfParams.{name} must be > 0, got {value!r}")
        for name in ("apf_gain", "posture_gain"):
            value = getattr(self, name)
            if not np.isfinite(value) or value < 0:
                raise InvalidInputError(f"ApfParams.{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class ApfStep:
    """What one :meth:`ApfIk.solve` computed, for inspection and tests.

    Attributes:
        status: ``"ok"``, or ``"degenerate"`` (a non-finite intermediate value;
            ``qdot`` is zero and the smoothing state is left unchanged).
        q_ik: (nv,) IK joint target, rad.
        ik_residual_m: end-effector position error left at ``q_ik``, m.
        dq_corr: (nv,) repulsion plus posture correction before projection, rad.
        dq_ns: (nv,) projected and scaled null-space step of this tick, rad.
        dq_smoothed: (nv,) the smoothed null-space step that was applied, rad.
        q_cmd: (nv,) joint target sent, rad.
        qdot: (nv,) the returned joint velocity, rad/s.
        min_gamma: smallest Γ over link samples and sets (``inf`` without sets).
        active_samples: number of (sample, set) pairs with Γ < Γ_0.
    """

    status: str
    q_ik: np.ndarray
    ik_residual_m: float
    dq_corr: np.ndarray
    dq_ns: np.ndarray
    dq_smoothed: np.ndarray
    q_cmd: np.ndarray
    qdot: np.ndarray
    min_gamma: float
    active_samples: int


class ApfIk:
    """The paper's execution layer: damped least-squares IK toward
    :math:`x + \\dot x\\,\\Delta t` seeded from the current joints, joint clamping,
    null-space APF repulsion for link samples with Γ < 1.6, null-space step scaled
    to <= 0.07 rad, posture term toward ``q_nominal``, exponential smoothing
    α = 0.10 (module docstring for the formulas).

    Not a safety layer: nothing keeps the links out of the sets, and the only
    limit enforced besides the joint position clamp is a per-joint clip of the
    returned velocity to ``robot.v_max`` (the paper commanded positions).

    Args:
        robot: kinematics and limits; :meth:`solve` moves its state (it calls
            ``robot.forward``) and leaves it at the ``q`` it was given.
        params: constants; :class:`ApfParams` defaults if ``None``.
    """

    def __init__(self, robot: RobotModel, params: ApfParams | None = None) -> None:
        self.robot = robot
        self.params = params or ApfParams()
        self._fractions = np.asarray(self.params.sample_fractions, dtype=float)
        self._movable = np.flatnonzero(np.asarray(robot.capsule_movable, dtype=bool))
        self.last_step: ApfStep | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the smoothing state (the moving average restarts from zero)."""
        self._smoothed = np.zeros(self.robot.nv)
        self.last_step = None

    # ------------------------------------------------------------------ pieces
    def _samples(self) -> tuple[np.ndarray, np.ndarray]:
        """Link samples (k, 3) of the current state and the capsule index of each."""
        p0, p1 = self.robot.capsule_segments()
        idx = self._movable
        a, b = p0[idx], p1[idx]
        f = self._fractions[:, None, None]
        points = (a[None] + f * (b - a)[None]).reshape(-1, 3)
        capsule = np.tile(idx, self._fractions.size)
        return points, capsule

    def _repulsion(self, sets: Sequence) -> tuple[np.ndarray, float, int]:
        """Jacobian-transpose repulsion (nv,), min Γ and active-pair count at the current state."""
        params = self.params
        robot = self.robot
        points, capsule = self._samples()
        g0 = params.gamma_threshold
        dq = np.zeros(robot.nv)
        min_gamma = np.inf
        active = 0
        for s in sets:
            gamma = np.asarray(s.gamma(points), dtype=float)
            finite = np.isfinite(gamma)
            if np.any(finite):
                min_gamma = min(min_gamma, float(np.min(gamma[finite])))
            hit = np.flatnonzero(finite & (gamma < g0))
            if hit.size == 0:
                continue
            normals = np.asarray(s.normal(points[hit]), dtype=float)
            magnitude = params.apf_gain * (g0 - gamma[hit]) / (g0 - 1.0)
            for k, i in enumerate(hit):
                n = normals[k]
                if not np.all(np.isfinite(n)):
                    continue  # no direction to push along; skip the sample
                jac = robot.point_jacobian(int(capsule[i]), points[i])
                dq += magnitude[k] * (jac.T @ n)
                active += 1
        return dq, min_gamma, active

    def _inverse_kinematics(
        self, q: np.ndarray, x_target: np.ndarray, jac: np.ndarray
    ) -> tuple[np.ndarray, float]:
        """Position-only DLS seeded at ``q``, clamped to the joint limits each iteration.

        ``jac`` is the (3, nv) Jacobian at ``q`` (already computed by the caller).
        Returns the joint target and the position error left there, m.
        """
        robot = self.robot
        params = self.params
        damping = params.dls_damping_m**2 * np.eye(3)
        q_it = q.copy()
        error = x_target - robot.ee_position()
        for it in range(params.ik_iterations):
            if float(np.linalg.norm(error)) < params.ik_tolerance_m:
                break
            if it > 0:
                jac = robot.ee_jacobian()[:3]
            step = jac.T @ np.linalg.solve(jac @ jac.T + damping, error)
            q_it = np.clip(q_it + step, robot.q_min, robot.q_max)
            robot.forward(q_it)
            error = x_target - robot.ee_position()
        return q_it, float(np.linalg.norm(error))

    def _null_space(self, jac: np.ndarray) -> np.ndarray:
        """:math:`N = I - J^\\dagger J` of the (3, nv) end-effector position Jacobian."""
        pinv = np.linalg.pinv(jac, rcond=self.params.pinv_rcond)
        return np.eye(jac.shape[1]) - pinv @ jac

    # -------------------------------------------------------------------- solve
    def solve(self, q: np.ndarray, v_des: np.ndarray, sets: Sequence, dt: float) -> np.ndarray:
        """One control tick.

        Args:
            q: (nv,) measured joint positions, rad.
            v_des: (3,) end-effector velocity target (the modulated velocity), m/s.
            sets: the inflated obstacles or star-world proxies, objects with
                ``gamma(points)`` and ``normal(points)`` (their velocity is not
                used: the paper's APF is static).
            dt: control period, s.

        Returns:
            (nv,) joint velocity :math:`(q_{cmd} - q)/\\Delta t`, rad/s, each joint
            clipped to ``robot.v_max``; zeros on a degenerate state. Always finite.

        Raises:
            InvalidInputError: ``q`` or ``v_des`` has the wrong length or a
                non-finite entry, or ``dt`` is not > 0.
        """
        robot = self.robot
        params = self.params
        q = as_vector(q, "q", robot.nv)
        v_des = as_vector(v_des, "v_des", 3)
        dt = as_positive(dt, "dt")
        zero = np.zeros(robot.nv)
        try:
            with np.errstate(all="ignore"):
                robot.forward(q)
                x = robot.ee_position()
                jac = robot.ee_jacobian()[:3]
                null = self._null_space(jac)
                repulsion, min_gamma, active = self._repulsion(sets)
                q_ik, residual = self._inverse_kinematics(q, x + v_des * dt, jac)
                dq_corr = repulsion + params.posture_gain * (robot.q_nominal - q)
                dq_ns = null @ dq_corr
                norm = float(np.linalg.norm(dq_ns))
                if norm > params.max_null_step_rad:
                    dq_ns *= params.max_null_step_rad / norm
                alpha = params.smoothing_alpha
                smoothed = alpha * dq_ns + (1.0 - alpha) * self._smoothed
                q_cmd = np.clip(q_ik + smoothed, robot.q_min, robot.q_max)
                qdot = np.clip((q_cmd - q) / dt, -robot.v_max, robot.v_max)
            finite = all(
                np.all(np.isfinite(a)) for a in (q_ik, dq_corr, dq_ns, smoothed, q_cmd, qdot)
            )
        except np.linalg.LinAlgError:
            finite = False
        finally:
            robot.forward(q)
        if not finite:
            self.last_step = ApfStep(
                status=STATUS_DEGENERATE,
                q_ik=q.copy(),
                ik_residual_m=float("nan"),
                dq_corr=zero.copy(),
                dq_ns=zero.copy(),
                dq_smoothed=self._smoothed.copy(),
                q_cmd=q.copy(),
                qdot=zero.copy(),
                min_gamma=float("nan"),
                active_samples=0,
            )
            return zero
        self._smoothed = smoothed
        self.last_step = ApfStep(
            status=STATUS_OK,
            q_ik=q_ik,
            ik_residual_m=residual,
            dq_corr=dq_corr,
            dq_ns=dq_ns,
            dq_smoothed=smoothed.copy(),
            q_cmd=q_cmd,
            qdot=qdot,
            min_gamma=min_gamma,
            active_samples=active,
        )
        return qdot.copy()
