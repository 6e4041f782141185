"""Closed-loop simulation of a scenario in MuJoCo.

The world is the robot's MJCF (``robot.xml_path``: ``robots/panda/panda.xml`` for
:class:`swqp.Panda`; for a :class:`swqp.UrdfRobot`, MuJoCo's compile of its URDF with
motors and a ``tcp`` site, :mod:`swqp.robots.mjcf`) plus, built with
:class:`mujoco.MjSpec`, a floor, a goal marker and one mocap body per obstacle
carrying visual-only geoms (``contype = conaffinity = 0``): the obstacle and,
fainter, its inflated shape. Nothing collides; obstacles are what the controller
avoids, as in the paper.

Timing. Physics runs at :data:`swqp.sim_world.PHYSICS_TIMESTEP_S` (1 kHz). The controller runs
every ``n = round(physics_rate / control_rate)`` physics steps (a control rate
above the physics rate, or with a period longer than the trial, is an error); it
sees the measured joint positions and the uninflated obstacles at their current
position and velocity (:meth:`swqp.Scenario.obstacles_at`). Between two ticks its joint
velocity command is integrated into a reference

    q_ref(t) = clip(q_ref(t_k) + qdot_cmd (t - t_k), q_min, q_max),

which a computed-torque law tracks:

    tau = M(q) (Kp (q_ref - q) + Kd (qdot_ref - qdot)) + qfrc_bias - qfrc_passive,

limited to the motors' ``ctrlrange`` (Franka effort limits). ``qfrc_bias`` is
gravity plus Coriolis, ``qfrc_passive`` the joints' viscous damping. Two ways of
evaluating it (``simulate(tracking=...)``, see :data:`TRACKING_LAWS`):

* ``"actuators"`` (default): the law is part of the MuJoCo world
  (:func:`swqp.tracking.add_tracking_actuators`), so the physics between two ticks runs without
  Python work per step. Gravity and damping are compensated by MuJoCo at every
  step; ``M``, the Coriolis torque and the reference (held at its mean over the
  period, with the period's mean velocity as feed-forward) are set once per tick.
* ``"computed_torque"``: the law in numpy at every physics step, exactly as written.

Obstacles (mocap bodies, visual only) are placed at their motion model's
position at every tick; the metrics use the motion models, not the mocaps.
Joint-limit violation is measured at every physics step (running extremes of
``qpos``), the tracking error ``|q_ref - q|`` at every tick.

The trial stops when the tool is within the scenario's success tolerances of the goal
(:meth:`swqp.Scenario.reached`: the position's and, for a pose goal, the rotation's)
and has settled (speed below :data:`SETTLE_SPEED_MPS`), or at the timeout; it succeeds
when it ends within them. These tolerances are the trial's: the controller's
``goal_tolerance_m`` is its config's and does not stop it.
"""

from __future__ import annotations

import math
import os
import time
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any, Protocol

import mujoco
import numpy as np

from swqp.config import ControllerConfig
from swqp.errors import InvalidInputError, ViewerError
from swqp.metrics import CapsuleClearance, SimResult, summarize_timings
from swqp.scenario import Scenario
from swqp.sim_world import build_world
from swqp.tracking import ArmIndices, TendonTracking, TrackingGains

#: the goal counts as reached for stopping once the end-effector is slower, m/s
SETTLE_SPEED_MPS = 0.01
#: viewers accepted by :func:`simulate`
VIEWERS = ("none", "passive", "video")
#: joint tracking laws accepted by :func:`simulate` (module docstring); the first is the default
TRACKING_LAWS = ("actuators", "computed_torque")


class _ControllerLike(Protocol):
    def step(self, q: np.ndarray, goal: np.ndarray, obstacles: list, dt: float) -> Any: ...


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
    tracking: str = TRACKING_LAWS[0],
    guide_wait: bool = True,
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
            with the scenario's ``margin_m`` and (if set) ``control_rate_hz``
            (:meth:`swqp.Scenario.controller_config`). An explicit config is used as given.
        controller: an object with ``step(q, goal, obstacles, dt)`` returning a
            command with ``qdot`` (and optionally ``status``, ``timings``); when
            given, ``mode`` and ``config`` only label the result / set the rate
            (its own ``config.control_rate_hz`` is used if it has one), and its
            ``reset()`` is called first if it has one.
        record: keep the per-tick trajectory arrays in the result.
        robot: the robot to simulate and to build the controller with: a
            :class:`swqp.Panda` (default ``swqp.Panda()``) or a :class:`swqp.UrdfRobot`.
            Metrics use a private copy (``robot.copy()`` when it has one).
        gains: joint tracking gains; default :class:`swqp.tracking.TrackingGains`.
        show_inflated: add faint geoms of the inflated obstacles (visual only).
        ik: execution layer of the controller built here: ``"qp"`` (the
            whole-body QP) or ``"apf"`` (the paper's IK + null-space APF).
        video_path: the MP4 of ``viewer="video"``; default
            ``out/<scenario>_<mode>.mp4`` under the working directory.
        video_options: a :class:`swqp.video.VideoOptions` (size, fps, camera, ...).
        tracking: how the joint tracking law is evaluated (module docstring):
            ``"actuators"`` (built into the MuJoCo world, fast) or
            ``"computed_torque"`` (numpy at every physics step).
        guide_wait: with a global guide (``ControllerConfig.guide``), the simulated
            clock stands still while a plan is made, so that a run is repeatable
            (the plan's wall time is in ``SimResult.guide``); ``False``: the arm
            keeps moving reactively meanwhile, as on a real robot.

    Returns:
        the :class:`SimResult`.

    Raises:
        ViewerError: ``viewer="passive"`` without a display, or ``viewer="video"``
            without the extra or an OpenGL context (raised before simulating).
        InvalidInputError: unknown mode / viewer / tracking, a control rate above
            the physics rate or with a period longer than the trial, or a start
            outside the joint limits.
    """
    if viewer not in VIEWERS:
        raise InvalidInputError(f"viewer must be one of {VIEWERS}, got {viewer!r}")
    if tracking not in TRACKING_LAWS:
        raise InvalidInputError(f"tracking must be one of {TRACKING_LAWS}, got {tracking!r}")
    if controller is None and mode not in ("raw", "starworld"):
        raise InvalidInputError(f"mode must be 'raw' or 'starworld', got {mode!r}")
    if viewer == "passive":
        _check_display()  # fail before any work

    from swqp.robots import Panda  # noqa: PLC0415  (keeps import of swqp.simulation light)

    if robot is None:
        robot = getattr(controller, "robot", None) or Panda()
    copy = getattr(robot, "copy", None)
    metrics_robot = copy() if callable(copy) else Panda(robot.xml_path)
    if config is None:
        config = getattr(controller, "config", None)
    if config is None:
        config = scenario.controller_config()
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
    inverse_v_max = 1.0 / np.asarray(robot.v_max, dtype=float)
    q0 = np.asarray(scenario.start_q, dtype=float)
    if q0.shape != q_min.shape:
        raise InvalidInputError(
            f"scenario start_q has {q0.shape[0]} joints, the robot has {q_min.shape[0]}"
        )
    if np.any(q0 < q_min) or np.any(q0 > q_max):
        raise InvalidInputError(f"scenario start_q {q0} is outside the joint limits")

    gains = gains or TrackingGains()
    model = build_world(
        scenario,
        robot.xml_path,
        show_inflated=show_inflated,
        tracking_gains=gains if tracking == "actuators" else None,
    )
    data = mujoco.MjData(model)
    arm = ArmIndices(model, tuple(robot.joint_names))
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
    kp, kd = gains.kp, gains.kd

    dt = model.opt.timestep
    physics_rate = 1.0 / dt
    if config.control_rate_hz > physics_rate:
        raise InvalidInputError(
            f"control rate {config.control_rate_hz:g} Hz is above the physics rate of "
            f"{physics_rate:g} Hz: the controller cannot tick more often than the physics "
            f"steps; use at most {physics_rate:g} Hz"
        )
    substeps = round(physics_rate / config.control_rate_hz)
    dt_ctrl = substeps * dt
    if dt_ctrl > scenario.timeout_s:  # also keeps q_steps below from being absurdly large
        raise InvalidInputError(
            f"control rate {config.control_rate_hz:g} Hz is too low for a trial of "
            f"{scenario.timeout_s:g} s: its period, {dt_ctrl:g} s, is longer than the trial; "
            f"use at least {1.0 / scenario.timeout_s:g} Hz"
        )
    num_ticks_max = math.ceil(scenario.timeout_s / dt_ctrl - 1e-9)

    data.qpos[arm.qpos] = q0
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)
    q_ref = q0.copy()
    qdot_cmd = np.zeros_like(q0)
    accel = np.zeros(model.nv)
    m_accel = np.zeros(model.nv)
    tendons = TendonTracking(model, arm, gains, substeps) if tracking == "actuators" else None
    # obstacles that never move are the same values at every tick
    fixed = None if scenario.is_dynamic else scenario.obstacles_at(0.0)
    fixed_clearance = CapsuleClearance(fixed) if fixed is not None else None
    # running extremes of the joint positions over every physics step
    q_low, q_high = q0.copy(), q0.copy()
    q_steps = np.empty((substeps, q0.size))  # the joint positions of one period's steps
    speed_steps = np.empty(substeps)  # the worst |qdot| / v_max of each of its steps
    worst_speed = 0.0
    contiguous = np.array_equal(arm.qpos, np.arange(arm.qpos[0], arm.qpos[0] + arm.qpos.size))
    arm_qpos = slice(int(arm.qpos[0]), int(arm.qpos[-1]) + 1) if contiguous else arm.qpos

    goal = scenario.goal
    # a pose goal's rotation goes to the controller (a controller without pose goals
    # is called as before)
    pose = {} if scenario.goal_rotation is None else {"orientation": scenario.goal_rotation}
    rotation_goal = scenario.goal_rotation
    ts: list[float] = []
    qs: list[np.ndarray] = []
    ees: list[np.ndarray] = []
    clearances: list[float] = []
    centers: list[np.ndarray] = []
    timing_samples: dict[str, list[float]] = defaultdict(list)
    statuses: Counter[str] = Counter()
    time_to_goal: float | None = None
    min_clear = math.inf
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
    guide = getattr(controller, "guide", None)
    wall_start = time.perf_counter()
    try:
        tick = 0
        while True:
            t = float(data.time)
            q = data.qpos[arm.qpos].copy()
            ee = data.site_xpos[tcp].copy()
            obstacles = list(fixed) if fixed is not None else scenario.obstacles_at(t)
            worst_tracking = max(worst_tracking, float(np.abs(q_ref - q).max()))

            metrics_robot.forward(q)
            p0, p1 = metrics_robot.capsule_segments()
            meter = fixed_clearance or CapsuleClearance(obstacles)
            clearance = meter(p0, p1, metrics_robot.capsule_radii)
            min_clear = min(min_clear, clearance)
            step = math.inf if ee_prev is None else float(np.linalg.norm(ee - ee_prev))
            if ee_prev is not None:
                length += step
            speed = step / dt_ctrl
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
            turn = None if rotation_goal is None else _angle(rotation_goal, data.site_xmat[tcp])
            reached = scenario.reached(error, turn)
            if reached and time_to_goal is None:
                time_to_goal = t
            if reached and speed < SETTLE_SPEED_MPS:
                stop_reason = "goal_reached"
                break
            if tick >= num_ticks_max:
                break
            if handle is not None and not handle.is_running():
                stop_reason = "viewer_closed"
                break

            cmd = controller.step(np.clip(q, q_min, q_max), goal, obstacles, dt_ctrl, **pose)
            ticks += 1
            if guide is not None and guide_wait and guide.pending:
                guide.wait()
            qdot_cmd = np.asarray(cmd.qdot, dtype=float)
            statuses[str(getattr(cmd, "status", "ok"))] += 1
            for stage, seconds in (getattr(cmd, "timings", None) or {}).items():
                timing_samples[stage].append(float(seconds))

            if tendons is not None:
                q_ref = tendons.command(model, data, arm, q_ref, qdot_cmd, q_min, q_max)
                for k in range(substeps):
                    mujoco.mj_step(model, data)
                    q_steps[k] = data.qpos[arm_qpos]
                    speed_steps[k] = np.abs(data.qvel[arm.dof] * inverse_v_max).max()
            else:
                for k in range(substeps):
                    q_next = q_ref + qdot_cmd * dt
                    q_ref = np.minimum(np.maximum(q_next, q_min), q_max)
                    qdot_ref = np.where(q_next == q_ref, qdot_cmd, 0.0)
                    err = q_ref - data.qpos[arm.qpos]
                    accel[arm.dof] = kp * err + kd * (qdot_ref - data.qvel[arm.dof])
                    mujoco.mj_mulM(model, data, m_accel, accel)
                    tau = m_accel[arm.dof] + data.qfrc_bias[arm.dof] - data.qfrc_passive[arm.dof]
                    data.ctrl[arm.act] = np.minimum(
                        np.maximum(tau / arm.gear, arm.ctrl_lo), arm.ctrl_hi
                    )
                    mujoco.mj_step(model, data)
                    q_steps[k] = data.qpos[arm_qpos]
                    speed_steps[k] = np.abs(data.qvel[arm.dof] * inverse_v_max).max()
            worst_speed = max(worst_speed, float(speed_steps.max()))
            np.minimum(q_low, np.minimum.reduce(q_steps, axis=0), out=q_low)
            np.maximum(q_high, np.maximum.reduce(q_steps, axis=0), out=q_high)
            # obstacles (visual only) are where their motion says at the new tick
            for mid, motion in moving:
                data.mocap_pos[mid] = motion.position(data.time)
            # mj_step leaves positions (site_xpos, xpos) at the state before its last
            # integration: bring them to the tick for the metrics, viewer and video
            mujoco.mj_kinematics(model, data)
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
    worst_limit = max(0.0, float(np.max(q_min - q_low)), float(np.max(q_high - q_max)))

    final_error = float(np.linalg.norm(data.site_xpos[tcp] - goal))
    turn = None if rotation_goal is None else _angle(rotation_goal, data.site_xmat[tcp])
    straight = float(np.linalg.norm(goal - x0))
    return SimResult(
        scenario=scenario.name,
        mode=mode,
        success=scenario.reached(final_error, turn),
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
        max_joint_speed_ratio=worst_speed,
        timings=summarize_timings(timing_samples),
        statuses=dict(statuses),
        control_rate_hz=1.0 / dt_ctrl,
        physics_rate_hz=physics_rate,
        num_ticks=ticks,
        final_orientation_error=turn,
        success_tol_m=scenario.success_tol_m,
        success_tol_rad=None if rotation_goal is None else scenario.success_tol_rad,
        t=np.asarray(ts) if record else None,
        q=np.asarray(qs) if record else None,
        ee=np.asarray(ees) if record else None,
        clearance=np.asarray(clearances) if record else None,
        obstacle_centers=np.asarray(centers).reshape(len(centers), scenario.num_obstacles, 3)
        if record
        else None,
    )


def _angle(rotation_goal: np.ndarray, xmat: np.ndarray) -> float:
    """The angle of ``R_goal^T R``, rad, with ``R`` a site's row-major ``xmat`` (9,)."""
    cos = 0.5 * (float(np.trace(rotation_goal.T @ xmat.reshape(3, 3))) - 1.0)
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))
