"""Closed-loop simulation of a scenario in MuJoCo.

The world is the Panda model (``robots/panda/panda.xml``) plus, built with
:class:`mujoco.MjSpec`, a floor, a goal marker and one mocap body per obstacle
carrying visual-only geoms (``contype = conaffinity = 0``): the obstacle and,
fainter, its inflated shape. Nothing collides; obstacles are what the controller
avoids, as in the paper.

Timing. Physics runs at :data:`PHYSICS_TIMESTEP_S` (1 kHz). The controller runs
every ``n = round(physics_rate / control_rate)`` physics steps; it sees the
measured joint positions and the uninflated obstacles at their current position
and velocity (:meth:`swqp.Scenario.obstacles_at`). Between two ticks its joint
velocity command is integrated into a reference

    q_ref <- clip(q_ref + qdot_cmd dt, q_min, q_max),

and a computed-torque law tracks it:

    tau = M(q) (Kp (q_ref - q) + Kd (qdot_ref - qdot)) + qfrc_bias - qfrc_passive,

clipped to the actuators' ``ctrlrange`` (Franka effort limits). ``qfrc_bias`` is
gravity plus Coriolis, ``qfrc_passive`` the joints' viscous damping. Obstacles
(mocap bodies) are moved after every physics step to their motion model's
position at the new time.

The trial stops when the end-effector is within the scenario's tolerance of the
goal and has settled (speed below :data:`SETTLE_SPEED_MPS`), or at the timeout.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter, defaultdict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError, ViewerError
from swqp.geometry.base import Obstacle
from swqp.metrics import SimResult, capsule_clearance, summarize_timings
from swqp.scenario import Scenario

#: physics time step, s (the Franka's own control loop runs at 1 kHz)
PHYSICS_TIMESTEP_S = 0.001
#: the goal counts as reached for stopping once the end-effector is slower, m/s
SETTLE_SPEED_MPS = 0.01
#: viewers accepted by :func:`simulate`
VIEWERS = ("none", "passive", "video")

#: RGBA of obstacles and of their inflated shells
OBSTACLE_RGBA = (0.85, 0.25, 0.2, 0.55)
INFLATED_RGBA = (0.95, 0.6, 0.2, 0.12)
GOAL_RGBA = (0.1, 0.8, 0.2, 0.8)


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


class _ControllerLike(Protocol):
    def step(self, q: np.ndarray, goal: np.ndarray, obstacles: list, dt: float) -> Any: ...


# ----------------------------------------------------------------------- world
def _obstacle_geom(obstacle: Obstacle) -> tuple[int, list[float]]:
    """MuJoCo geom type and size of an obstacle's shape."""
    name = type(obstacle).__name__
    g = mujoco.mjtGeom
    if name == "Sphere":
        return g.mjGEOM_SPHERE, [obstacle.radius, 0.0, 0.0]
    if name == "Ellipsoid":
        return g.mjGEOM_ELLIPSOID, [float(a) for a in obstacle.axes]
    if name == "Box":
        return g.mjGEOM_BOX, [float(h) for h in obstacle.half_extents]
    if name == "Cylinder":
        return g.mjGEOM_CYLINDER, [obstacle.radius, obstacle.half_height, 0.0]
    if name == "Capsule":
        return g.mjGEOM_CAPSULE, [obstacle.radius, obstacle.half_length, 0.0]
    # any other convex shape: show its bounding sphere
    return g.mjGEOM_SPHERE, [obstacle.bounding_radius, 0.0, 0.0]


def _rotation_quat(obstacle: Obstacle) -> np.ndarray:
    quat = np.array([1.0, 0.0, 0.0, 0.0])
    rot = getattr(obstacle, "rotation", None)
    if rot is not None:
        mujoco.mju_mat2Quat(quat, np.asarray(rot, dtype=float).reshape(9))
    return quat


def build_world(
    scenario: Scenario, xml_path: str | Path, show_inflated: bool = True
) -> mujoco.MjModel:
    """Compile the Panda model with a floor, a goal marker and the scenario's obstacles.

    Obstacle ``i`` is the mocap body ``obstacle_{i}`` (geoms ``obstacle_{i}`` and,
    with ``show_inflated``, ``obstacle_{i}_inflated``), placed at t = 0.
    """
    spec = mujoco.MjSpec.from_file(str(xml_path))
    spec.option.timestep = PHYSICS_TIMESTEP_S
    world = spec.worldbody
    world.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.5, 1.5, 0.05],
        rgba=[0.55, 0.57, 0.6, 1.0],
        contype=0,
        conaffinity=0,
    )
    world.add_geom(
        name="goal",
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[0.015, 0.0, 0.0],
        pos=[float(v) for v in scenario.goal],
        rgba=list(GOAL_RGBA),
        contype=0,
        conaffinity=0,
    )
    for i, (obstacle, _) in enumerate(scenario.obstacles):
        body = world.add_body(
            name=f"obstacle_{i}",
            mocap=True,
            pos=[float(v) for v in obstacle.center],
            quat=_rotation_quat(obstacle).tolist(),
        )
        shapes = [(f"obstacle_{i}", obstacle, OBSTACLE_RGBA, 0)]
        if show_inflated and scenario.margin_m > 0:
            inflated = obstacle.inflated(scenario.margin_m)
            shapes.append((f"obstacle_{i}_inflated", inflated, INFLATED_RGBA, 1))
        for name, shape, rgba, group in shapes:
            gtype, size = _obstacle_geom(shape)
            body.add_geom(
                name=name,
                type=gtype,
                size=size,
                rgba=list(rgba),
                contype=0,
                conaffinity=0,
                group=group,
            )
    return spec.compile()


class _Arm:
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


# ---------------------------------------------------------------------- viewer
def _check_display() -> None:
    """Raise :class:`ViewerError` when no display is available for an on-screen viewer."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        raise ViewerError(
            'viewer="passive" needs a display, but neither DISPLAY nor WAYLAND_DISPLAY is '
            'set; run with viewer="none" (or --viewer none), or on a machine with a display'
        )


def _open_viewer(model: mujoco.MjModel, data: mujoco.MjData) -> Any:
    _check_display()
    try:
        import mujoco.viewer  # noqa: PLC0415  (needs GLFW; only imported on demand)

        return mujoco.viewer.launch_passive(model, data)
    except Exception as exc:  # noqa: BLE001  (any GLFW / OpenGL failure)
        raise ViewerError(
            f"could not open the MuJoCo passive viewer ({type(exc).__name__}: {exc}); "
            'run with viewer="none"'
        ) from exc


# ------------------------------------------------------------------ simulation
def simulate(
    scenario: Scenario,
    mode: str = "raw",
    viewer: str = "none",
    config: ControllerConfig | None = None,
    controller: _ControllerLike | None = None,
    record: bool = True,
    robot: Any | None = None,
    gains: TrackingGains | None = None,
    show_inflated: bool = True,
    ik: str = "qp",
    video_path: str | Path | None = None,
    video_options: Any | None = None,
) -> SimResult:
    """Run ``scenario`` in closed loop and measure it.

    Args:
        scenario: the task (start, goal, obstacles with motions, timeout, tolerance).
        mode: controller mode when the controller is built here: ``"raw"`` or
            ``"starworld"``.
        viewer: ``"none"``, ``"passive"`` (MuJoCo's passive viewer, synced to
            real time; needs a display) or ``"video"`` (an MP4 rendered offscreen,
            :mod:`swqp.video`; needs the extra ``swqp[video]``, no display).
        config: controller tunables. ``None``: :class:`ControllerConfig` defaults
            with the scenario's ``margin_m``, ``success_tol_m`` and (if set)
            ``control_rate_hz``. An explicit config is used as given.
        controller: an object with ``step(q, goal, obstacles, dt)`` returning a
            command with ``qdot`` (and optionally ``status``, ``timings``); when
            given, ``mode`` and ``config`` only label the result / set the rate
            (its own ``config.control_rate_hz`` is used if it has one), and its
            ``reset()`` is called first if it has one.
        record: keep the per-tick trajectory arrays in the result.
        robot: the :class:`swqp.Panda` to simulate and to build the controller
            with; default ``swqp.Panda()``. Metrics use a private copy.
        gains: joint tracking gains; default :class:`TrackingGains`.
        show_inflated: add faint geoms of the inflated obstacles (visual only).
        ik: execution layer of the controller built here: ``"qp"`` (the
            whole-body QP) or ``"apf"`` (the paper's IK + null-space APF).
        video_path: the MP4 of ``viewer="video"``; default
            ``out/<scenario>_<mode>.mp4`` under the working directory.
        video_options: a :class:`swqp.video.VideoOptions` (size, fps, camera, ...).

    Returns:
        the :class:`SimResult`.

    Raises:
        ViewerError: ``viewer="passive"`` without a display, or ``viewer="video"``
            without the extra or an OpenGL context (raised before simulating).
        InvalidInputError: unknown mode / viewer, or a start outside the joint limits.
    """
    if viewer not in VIEWERS:
        raise InvalidInputError(f"viewer must be one of {VIEWERS}, got {viewer!r}")
    if controller is None and mode not in ("raw", "starworld"):
        raise InvalidInputError(f"mode must be 'raw' or 'starworld', got {mode!r}")
    if viewer == "passive":
        _check_display()  # fail before any work

    from swqp.robots import Panda  # noqa: PLC0415  (keeps import of swqp.simulation light)

    if robot is None:
        robot = getattr(controller, "robot", None) or Panda()
    metrics_robot = Panda(robot.xml_path)
    if config is None:
        config = getattr(controller, "config", None)
    if config is None:
        overrides: dict[str, Any] = {
            "margin_m": scenario.margin_m,
            "goal_tolerance_m": scenario.success_tol_m,
        }
        if scenario.control_rate_hz is not None:
            overrides["control_rate_hz"] = scenario.control_rate_hz
        config = ControllerConfig(**overrides)
    if controller is None:
        from swqp.controller import Controller  # noqa: PLC0415

        controller = Controller(robot, mode=mode, config=config, ik=ik)
    else:
        mode = str(getattr(controller, "mode", mode))
        reset = getattr(controller, "reset", None)
        if callable(reset):
            reset()  # a controller may be reused across trials

    q_min = np.asarray(robot.q_min, dtype=float)
    q_max = np.asarray(robot.q_max, dtype=float)
    q0 = np.asarray(scenario.start_q, dtype=float)
    if q0.shape != q_min.shape:
        raise InvalidInputError(
            f"scenario start_q has {q0.shape[0]} joints, the robot has {q_min.shape[0]}"
        )
    if np.any(q0 < q_min) or np.any(q0 > q_max):
        raise InvalidInputError(f"scenario start_q {q0} is outside the joint limits")

    model = build_world(scenario, robot.xml_path, show_inflated=show_inflated)
    data = mujoco.MjData(model)
    arm = _Arm(model, tuple(robot.joint_names))
    tcp = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    if tcp < 0:
        raise InvalidInputError("the simulated model has no site 'tcp'")
    mocap_ids = [
        int(model.body_mocapid[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"obstacle_{i}")])
        for i in range(scenario.num_obstacles)
    ]
    moving = [
        (mocap_ids[i], motion)
        for i, (_, motion) in enumerate(scenario.obstacles)
        if not motion.is_static
    ]
    gains = gains or TrackingGains()
    kp, kd = gains.kp, gains.kd

    dt = model.opt.timestep
    physics_rate = 1.0 / dt
    substeps = max(1, round(physics_rate / config.control_rate_hz))
    dt_ctrl = substeps * dt
    num_ticks_max = math.ceil(scenario.timeout_s / dt_ctrl - 1e-9)

    data.qpos[arm.qpos] = q0
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    q_ref = q0.copy()
    qdot_cmd = np.zeros_like(q0)
    accel = np.zeros(model.nv)
    m_accel = np.zeros(model.nv)

    goal = scenario.goal
    tol = scenario.success_tol_m
    ts: list[float] = []
    qs: list[np.ndarray] = []
    ees: list[np.ndarray] = []
    clearances: list[float] = []
    centers: list[np.ndarray] = []
    timing_samples: dict[str, list[float]] = defaultdict(list)
    statuses: Counter[str] = Counter()
    time_to_goal: float | None = None
    min_clear = math.inf
    worst_limit = 0.0
    worst_tracking = 0.0
    length = 0.0
    ee_prev: np.ndarray | None = None
    x0 = data.site_xpos[tcp].copy()
    stop_reason = "timeout"
    ticks = 0

    handle = _open_viewer(model, data) if viewer == "passive" else None
    recorder = None
    if viewer == "video":
        from swqp.video import VideoRecorder  # noqa: PLC0415  (optional extra)

        recorder = VideoRecorder(
            model,
            video_path or Path("out") / f"{scenario.name}_{mode}.mp4",
            options=video_options,
            label=f"{scenario.name} ({mode})",
            start=x0,
            goal=goal,
            points=data.xpos[1:],  # arm at the start pose and obstacles
        )
    cmd: Any = None
    wall_start = time.perf_counter()
    try:
        tick = 0
        while True:
            t = float(data.time)
            q = data.qpos[arm.qpos].copy()
            ee = data.site_xpos[tcp].copy()
            obstacles = scenario.obstacles_at(t)

            metrics_robot.forward(q)
            p0, p1 = metrics_robot.capsule_segments()
            clearance = capsule_clearance(p0, p1, metrics_robot.capsule_radii, obstacles)
            min_clear = min(min_clear, clearance)
            if ee_prev is not None:
                length += float(np.linalg.norm(ee - ee_prev))
            speed = math.inf if ee_prev is None else float(np.linalg.norm(ee - ee_prev)) / dt_ctrl
            ee_prev = ee
            if record:
                ts.append(t)
                qs.append(q)
                ees.append(ee)
                clearances.append(clearance)
                centers.append(data.mocap_pos[mocap_ids].copy())
            if recorder is not None:
                recorder.on_tick(t, data, ee, getattr(cmd, "world", None))

            error = float(np.linalg.norm(ee - goal))
            if error < tol and time_to_goal is None:
                time_to_goal = t
            if error < tol and speed < SETTLE_SPEED_MPS:
                stop_reason = "goal_reached"
                break
            if tick >= num_ticks_max:
                break
            if handle is not None and not handle.is_running():
                stop_reason = "viewer_closed"
                break

            cmd = controller.step(np.clip(q, q_min, q_max), goal, obstacles, dt_ctrl)
            ticks += 1
            qdot_cmd = np.asarray(cmd.qdot, dtype=float)
            statuses[str(getattr(cmd, "status", "ok"))] += 1
            for stage, seconds in (getattr(cmd, "timings", None) or {}).items():
                timing_samples[stage].append(float(seconds))

            for _ in range(substeps):
                q_next = q_ref + qdot_cmd * dt
                q_ref = np.minimum(np.maximum(q_next, q_min), q_max)
                qdot_ref = np.where(q_next == q_ref, qdot_cmd, 0.0)
                err = q_ref - data.qpos[arm.qpos]
                worst_tracking = max(worst_tracking, float(np.abs(err).max()))
                accel[arm.dof] = kp * err + kd * (qdot_ref - data.qvel[arm.dof])
                mujoco.mj_mulM(model, data, m_accel, accel)
                tau = m_accel[arm.dof] + data.qfrc_bias[arm.dof] - data.qfrc_passive[arm.dof]
                data.ctrl[arm.act] = np.minimum(
                    np.maximum(tau / arm.gear, arm.ctrl_lo), arm.ctrl_hi
                )
                mujoco.mj_step(model, data)
                # obstacles are where their motion says at the new time
                for mid, motion in moving:
                    data.mocap_pos[mid] = motion.position(data.time)
                q_now = data.qpos[arm.qpos]
                excess = float(np.maximum(q_min - q_now, q_now - q_max).max())
                if excess > worst_limit:
                    worst_limit = excess
            tick += 1
            if handle is not None:
                handle.sync()
                lag = data.time - (time.perf_counter() - wall_start)
                if lag > 0:
                    time.sleep(lag)
    finally:
        if handle is not None:
            handle.close()
        if recorder is not None:
            recorder.close()
    wall_time = time.perf_counter() - wall_start

    final_error = float(np.linalg.norm(data.site_xpos[tcp] - goal))
    straight = float(np.linalg.norm(goal - x0))
    return SimResult(
        scenario=scenario.name,
        mode=mode,
        success=final_error < tol,
        stop_reason=stop_reason,
        final_error=final_error,
        path_length=length,
        straight_distance=straight,
        path_ratio=length / straight if straight > 0 else math.nan,
        time_to_goal=time_to_goal,
        sim_time=float(data.time),
        wall_time=wall_time,
        min_clearance=min_clear,
        joint_limit_violation=worst_limit,
        max_tracking_error=worst_tracking,
        timings=summarize_timings(timing_samples),
        statuses=dict(statuses),
        control_rate_hz=1.0 / dt_ctrl,
        physics_rate_hz=physics_rate,
        num_ticks=ticks,
        t=np.asarray(ts) if record else None,
        q=np.asarray(qs) if record else None,
        ee=np.asarray(ees) if record else None,
        clearance=np.asarray(clearances) if record else None,
        obstacle_centers=np.asarray(centers).reshape(len(centers), scenario.num_obstacles, 3)
        if record
        else None,
    )
