"""The joint tracking law of a simulation: computed torque on the reference that the
velocity commands integrate into, built into MuJoCo actuators (:func:`add_tracking_actuators`,
set once per tick by :class:`TendonTracking`) or evaluated per physics step by
:func:`swqp.simulation.simulate` (see its module docstring)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from swqp.errors import InvalidInputError

#: name prefix of the tendons and actuators added by :func:`add_tracking_actuators`
TRACKING_PREFIX = "tracking_"


@dataclass(frozen=True)
class TrackingGains:
    """Gains of the joint tracking law, as a critically damped second-order system.

    Attributes:
        natural_frequency_hz: f_n; Kp = (2 pi f_n)^2 in 1/s^2.
        damping_ratio: zeta; Kd = 2 zeta (2 pi f_n) in 1/s.
    """

    natural_frequency_hz: float = 10.0
    damping_ratio: float = 1.0

    @property
    def kp(self) -> float:
        """Position gain, 1/s^2 (multiplied by the mass matrix)."""
        return (2.0 * math.pi * self.natural_frequency_hz) ** 2

    @property
    def kd(self) -> float:
        """Velocity gain, 1/s (multiplied by the mass matrix)."""
        return 2.0 * self.damping_ratio * 2.0 * math.pi * self.natural_frequency_hz


def add_tracking_actuators(spec: mujoco.MjSpec, gains: TrackingGains) -> None:
    """Build the computed-torque tracking law into a robot's spec (``tracking="actuators"``).

    The arm joints are those of the spec's joint motors (one each, as in
    ``panda.xml``). The law's terms become MuJoCo elements:

    * gravity, g(q): ``gravcomp = 1`` on every body, routed through the actuators
      (joint ``actgravcomp``), evaluated by MuJoCo at every step;
    * viscous damping: each motor gets the velocity bias ``+d qdot`` that cancels
      its joint's ``-d qdot`` (``d`` = the joint's linear damping);
    * ``M (Kp (c - q) - Kd qdot)``: with the Cholesky factor ``M = L L^T``
      (columns ``l_k``), ``M = sum_k l_k l_k^T``, so one fixed tendon per column
      (length ``l_k^T q``, joints k..n-1) driven by a position actuator
      ``f_k = Kp (ctrl_k - l_k^T q) - Kd l_k^T qdot`` gives the generalized force
      ``sum_k l_k f_k = M (Kp (c - q) - Kd qdot)`` for ``ctrl = L^T c``. The gains
      are the scalars of :class:`TrackingGains` (so the stiffness is ``Kp M(q)``,
      as in the computed-torque law, not a per-joint constant); ``L`` and ``ctrl``
      are written every tick (:class:`TendonTracking`); the velocity term is
      implicit in MuJoCo's ``implicitfast`` integrator;
    * Coriolis: a feed-forward torque per tick, the motors' ``ctrl``;
    * effort limits: each joint's total actuator force (PD, feed-forward, damping
      cancellation and gravity) is clamped to ``actuatorfrcrange`` = the motor's
      ``ctrlrange`` times its gear, as the computed-torque law clips its torque.

    Tendon and actuator ``k`` are named ``tracking_{k}`` (:data:`TRACKING_PREFIX`).
    """
    motors = [a for a in spec.actuators if a.trntype == mujoco.mjtTrn.mjTRN_JOINT]
    joints = [spec.joint(motor.target) for motor in motors]
    for body in spec.bodies:
        if body.name != "world":
            body.gravcomp = 1.0
    for motor, joint in zip(motors, joints, strict=True):
        joint.actgravcomp = 1
        joint.actfrclimited = mujoco.mjtLimited.mjLIMITED_TRUE
        joint.actfrcrange = [float(v) * float(motor.gear[0]) for v in motor.ctrlrange]
        # the bias acts in actuator units on the actuator velocity: d / gear^2
        motor.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        damping = float(joint.damping[0]) / float(motor.gear[0]) ** 2
        motor.biasprm = [0.0, 0.0, damping] + [0.0] * 7
    kp, kd = gains.kp, gains.kd
    for k in range(len(joints)):
        tendon = spec.add_tendon(name=f"{TRACKING_PREFIX}{k}")
        for j in range(k, len(joints)):
            tendon.wrap_joint(joints[j].name, 1.0 if j == k else 0.0)
        spec.add_actuator(
            name=f"{TRACKING_PREFIX}{k}",
            trntype=mujoco.mjtTrn.mjTRN_TENDON,
            target=tendon.name,
            gaintype=mujoco.mjtGain.mjGAIN_FIXED,
            gainprm=[kp] + [0.0] * 9,
            biastype=mujoco.mjtBias.mjBIAS_AFFINE,
            biasprm=[0.0, -kp, -kd] + [0.0] * 7,
        )


class ArmIndices:
    """Indices of the 7 arm joints and their motors in a compiled world."""

    def __init__(self, model: mujoco.MjModel, joint_names: tuple[str, ...]) -> None:
        self.qpos = np.empty(len(joint_names), dtype=int)
        self.dof = np.empty(len(joint_names), dtype=int)
        self.act = np.empty(len(joint_names), dtype=int)
        for k, name in enumerate(joint_names):
            jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if jid < 0:
                raise InvalidInputError(f"the simulated model has no joint {name!r}")
            self.qpos[k] = model.jnt_qposadr[jid]
            self.dof[k] = model.jnt_dofadr[jid]
            acts = np.flatnonzero(
                (model.actuator_trntype == mujoco.mjtTrn.mjTRN_JOINT)
                & (model.actuator_trnid[:, 0] == jid)
            )
            if acts.size != 1:
                raise InvalidInputError(
                    f"joint {name!r} needs exactly one motor, found {acts.size}"
                )
            self.act[k] = acts[0]
        self.gear = model.actuator_gear[self.act, 0].copy()
        self.ctrl_lo = model.actuator_ctrlrange[self.act, 0].copy()
        self.ctrl_hi = model.actuator_ctrlrange[self.act, 1].copy()
        limited = model.actuator_ctrllimited[self.act].astype(bool)
        self.ctrl_lo[~limited] = -np.inf
        self.ctrl_hi[~limited] = np.inf


class TendonTracking:
    """Per-tick inputs of the tracking actuators of :func:`add_tracking_actuators`."""

    def __init__(self, model: mujoco.MjModel, arm: ArmIndices, gains: TrackingGains, substeps: int):
        n = arm.dof.size
        self.act = np.empty(n, dtype=int)
        wraps, rows, cols = [], [], []
        dof_index = {int(d): i for i, d in enumerate(arm.dof)}
        for k in range(n):
            name = f"{TRACKING_PREFIX}{k}"
            tendon = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, name)
            self.act[k] = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name)
            if tendon < 0 or self.act[k] < 0:
                raise InvalidInputError(f"the simulated model has no tracking tendon {name!r}")
            start = model.tendon_adr[tendon]
            for w in range(start, start + model.tendon_num[tendon]):
                wraps.append(w)
                rows.append(dof_index[int(model.jnt_dofadr[model.wrap_objid[w]])])
                cols.append(k)
        self.wraps, self.rows, self.cols = np.array(wraps), np.array(rows), np.array(cols)
        self.dof_grid = np.ix_(arm.dof, arm.dof)
        self.kd_over_kp = gains.kd / gains.kp
        self.period = substeps * model.opt.timestep
        # mid-points of the physics steps of one control period, s
        self.offsets = ((np.arange(substeps) + 0.5) * model.opt.timestep)[:, None]
        self.mass = np.zeros((model.nv, model.nv))

    def command(
        self,
        model: mujoco.MjModel,
        data: mujoco.MjData,
        arm: ArmIndices,
        q_ref: np.ndarray,
        qdot_cmd: np.ndarray,
        q_min: np.ndarray,
        q_max: np.ndarray,
    ) -> np.ndarray:
        """Set the law for the next period from the tick's ``q_ref``; return its end value."""
        mujoco.mj_fullM(model, data, self.mass)
        chol = np.linalg.cholesky(self.mass[self.dof_grid])
        model.wrap_prm[self.wraps] = chol[self.rows, self.cols]
        # the clipped ramp's mean over the period, and its mean velocity as feed-forward
        q_free = q_ref + self.period * qdot_cmd
        q_end = np.minimum(np.maximum(q_free, q_min), q_max)
        if np.array_equal(q_end, q_free):  # no limit reached: the mean is the mid-point
            q_mean = 0.5 * (q_ref + q_end)
        else:
            ramp = q_ref + self.offsets * qdot_cmd
            q_mean = np.minimum(np.maximum(ramp, q_min), q_max).mean(axis=0)
        target = q_mean + self.kd_over_kp * (q_end - q_ref) / self.period
        data.ctrl[self.act] = chol.T @ target
        coriolis = data.qfrc_bias[arm.dof] - data.qfrc_gravcomp[arm.dof]
        data.ctrl[arm.act] = np.minimum(np.maximum(coriolis / arm.gear, arm.ctrl_lo), arm.ctrl_hi)
        return q_end
