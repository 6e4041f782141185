"""The MuJoCo simulator and the trial metrics, driven by simple stand-in controllers.

End-to-end goal-reaching tests with :class:`swqp.Controller` live elsewhere; here the
controller is a joint-space law whose outcome is known in advance.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field

import mujoco
import numpy as np
import pytest

import swqp
from swqp.errors import ViewerError
from swqp.metrics import StageTiming, capsule_clearance, joint_limit_violation, path_length
from swqp.motion import SinusoidalMotion, WaypointMotion
from swqp.scenario import Scenario, load_scenario
from swqp.sim_world import build_world
from swqp.simulation import TRACKING_LAWS, simulate
from swqp.tracking import ArmIndices, TendonTracking, TrackingGains

Q_HOME = np.array([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])


@dataclass
class _Cmd:
    qdot: np.ndarray
    status: str = "ok"
    timings: dict = field(default_factory=dict)


class JointP:
    """Stand-in controller: rate- and acceleration-limited P control toward ``target``."""

    def __init__(self, target, gain=2.0, v_max=0.5, a_max=5.0) -> None:
        self.target = np.asarray(target, dtype=float)
        self.gain, self.v_max, self.a_max = gain, v_max, a_max
        self.prev = np.zeros(7)
        self.seen: list[tuple[np.ndarray, list]] = []

    def step(self, q, goal, obstacles, dt):
        self.seen.append((np.array(q), list(obstacles)))
        v = np.clip(self.gain * (self.target - q), -self.v_max, self.v_max)
        v = np.clip(v, self.prev - self.a_max * dt, self.prev + self.a_max * dt)
        self.prev = v
        return _Cmd(
            v, "ok" if len(self.seen) % 2 else "other", {"total": 1e-3 * (len(self.seen) % 3)}
        )


class ConstantVelocity:
    """Stand-in controller: a constant joint velocity."""

    def __init__(self, qdot) -> None:
        self.qdot = np.asarray(qdot, dtype=float)

    def step(self, q, goal, obstacles, dt):
        return _Cmd(self.qdot.copy())


@pytest.fixture(scope="module")
def panda() -> swqp.Panda:
    return swqp.Panda()


def _scenario(goal=(0.9, 0.9, 0.9), obstacles=(), timeout_s=1.0, q0=Q_HOME) -> Scenario:
    return Scenario("unit", "", q0, goal, list(obstacles), timeout_s=timeout_s)


@pytest.mark.parametrize("tracking", TRACKING_LAWS)
def test_the_arm_tracks_the_commanded_joint_motion(tracking: str) -> None:
    target = Q_HOME + np.array([0.4, 0.3, -0.3, 0.4, 0.5, -0.3, 0.5])
    ctrl = JointP(target)
    res = simulate(_scenario(timeout_s=4.0), controller=ctrl, tracking=tracking)
    assert res.stop_reason == "timeout"
    assert res.max_tracking_error < 5e-3  # rad
    assert np.max(np.abs(res.q[-1] - target)) < 2e-3
    assert res.joint_limit_violation == 0.0
    # the controller was called at 100 Hz with the measured state
    assert res.num_ticks == 400 and res.control_rate_hz == pytest.approx(100.0)
    assert np.allclose(res.t[1] - res.t[0], 0.01)
    assert np.allclose(ctrl.seen[100][0], res.q[100])


def test_both_tracking_laws_give_the_same_motion(panda: swqp.Panda) -> None:
    target = Q_HOME + np.array([0.4, 0.3, -0.3, 0.4, 0.5, -0.3, 0.5])
    runs = {
        law: simulate(_scenario(timeout_s=3.0), controller=JointP(target), tracking=law)
        for law in TRACKING_LAWS
    }
    a, b = runs["actuators"], runs["computed_torque"]
    assert np.max(np.abs(a.q - b.q)) < 2e-3  # rad, while joints move up to 0.5 rad
    assert np.max(np.linalg.norm(a.ee - b.ee, axis=1)) < 2e-3  # m
    # the recorded end-effector is the tcp of the recorded joint positions
    for k in (0, 57, len(a.t) - 1):
        panda.forward(a.q[k])
        assert np.allclose(a.ee[k], panda.ee_position(), atol=1e-9)


def test_tracking_actuators_apply_the_computed_torque_law(panda: swqp.Panda) -> None:
    gains = TrackingGains()
    model = build_world(_scenario(), panda.xml_path, tracking_gains=gains)
    data = mujoco.MjData(model)
    arm = ArmIndices(model, tuple(panda.joint_names))
    effort = model.actuator_ctrlrange[arm.act, 1]
    rng = np.random.default_rng(3)
    tendons = TendonTracking(model, arm, gains, substeps=10)
    mass = np.zeros((model.nv, model.nv))
    for error_rad in (1e-4, 0.5):  # tracking, then far off: the effort limits clamp
        data.qpos[arm.qpos] = panda.q_min + rng.random(7) * (panda.q_max - panda.q_min)
        data.qvel[arm.dof] = 0.2 * rng.normal(size=7)
        mujoco.mj_forward(model, data)
        q_ref = data.qpos[arm.qpos] + error_rad * rng.normal(size=7)
        qdot_cmd = 0.3 * rng.normal(size=7)
        q_end = tendons.command(model, data, arm, q_ref, qdot_cmd, panda.q_min, panda.q_max)
        mujoco.mj_forward(model, data)
        mujoco.mj_fullM(model, data, mass)
        # the reference's mean over the period (no limit reached) and its velocity
        assert np.allclose(q_end, np.clip(q_ref + 0.01 * qdot_cmd, panda.q_min, panda.q_max))
        q_mid = np.clip(q_ref + 0.005 * qdot_cmd, panda.q_min, panda.q_max)
        qdot_ref = (q_end - q_ref) / 0.01
        tau = (
            mass @ (gains.kp * (q_mid - data.qpos) + gains.kd * (qdot_ref - data.qvel))
            + data.qfrc_bias  # gravity and Coriolis
            - data.qfrc_damper  # the joints' viscous damping
        )
        assert np.allclose(data.qfrc_actuator, np.clip(tau, -effort, effort), atol=1e-6)
        assert np.all(np.abs(data.qfrc_actuator) <= effort + 1e-9)
    assert np.any(np.abs(tau) > effort)  # the clamp was exercised
    # the motors keep panda.xml's effort limits; nothing else changed in the model
    assert np.allclose(model.jnt_actfrcrange[: len(effort), 1], effort)
    plain = build_world(_scenario(), panda.xml_path)
    assert plain.ntendon == 0 and plain.nu == 7 and not np.any(plain.body_gravcomp)


def test_path_length_of_a_joint_one_rotation_is_the_arc(panda: swqp.Panda) -> None:
    omega = 0.3  # rad/s about the base axis: the tcp runs on a horizontal circle
    res = simulate(_scenario(timeout_s=2.0), controller=ConstantVelocity([omega, 0, 0, 0, 0, 0, 0]))
    panda.forward(Q_HOME)
    radius = float(np.linalg.norm(panda.ee_position()[:2]))
    swept = res.q[-1, 0] - Q_HOME[0]
    assert swept == pytest.approx(omega * 2.0, rel=0.02)
    assert res.path_length == pytest.approx(radius * swept, rel=2e-3)
    assert res.path_length == pytest.approx(path_length(res.ee))
    straight = np.linalg.norm(res.ee[0] - np.array([0.9, 0.9, 0.9]))
    assert res.straight_distance == pytest.approx(straight)
    assert res.path_ratio == pytest.approx(res.path_length / straight)


def test_clearance_against_a_sphere_at_a_known_distance(panda: swqp.Panda) -> None:
    panda.forward(Q_HOME)
    p0, p1 = panda.capsule_segments()
    radii = panda.capsule_radii
    # a sphere straight below the tcp: brute force over points of every capsule
    center = panda.ee_position() - np.array([0.0, 0.0, 0.25])
    r = 0.05
    s = np.linspace(0.0, 1.0, 2001)[None, :, None]
    pts = p0[:, None, :] + s * (p1 - p0)[:, None, :]
    expected = float(np.min(np.linalg.norm(pts - center, axis=2).min(axis=1) - radii) - r)
    sphere = swqp.Sphere(center, r)
    hold = ConstantVelocity(np.zeros(7))
    res = simulate(_scenario(obstacles=[sphere], timeout_s=0.3), controller=hold)
    assert res.min_clearance == pytest.approx(expected, abs=2e-3)  # the arm holds still
    assert capsule_clearance(p0, p1, radii, [sphere]) == pytest.approx(expected, abs=1e-6)
    # a sphere swallowing the hand gives a negative clearance
    inside = swqp.Sphere(panda.ee_position(), 0.1)
    res = simulate(
        _scenario(obstacles=[inside], timeout_s=0.1), controller=ConstantVelocity(np.zeros(7))
    )
    assert res.min_clearance < -0.05


def test_mocap_obstacles_follow_their_motion_and_the_controller_sees_them() -> None:
    a = swqp.Sphere([0.6, 0.3, 0.5], 0.05)
    b = swqp.Sphere([0.6, -0.3, 0.5], 0.04)
    ma = SinusoidalMotion(a.center, [0.0, 0.0, 0.1], 0.5, 0.3)
    mb = WaypointMotion([b.center, [0.6, -0.3, 0.8]], 0.2)
    ctrl = JointP(Q_HOME)
    res = simulate(_scenario(obstacles=[(a, ma), (b, mb)], timeout_s=2.0), controller=ctrl)
    expected = np.array([[ma.position(t), mb.position(t)] for t in res.t])
    assert np.allclose(res.obstacle_centers, expected, atol=1e-9)
    k = 137
    seen = ctrl.seen[k][1]
    assert np.allclose(seen[0].center, ma.position(res.t[k]))
    assert np.allclose(seen[0].velocity, ma.velocity(res.t[k]))
    assert np.allclose(seen[1].velocity, mb.velocity(res.t[k]))
    assert seen[0].radius == a.radius  # uninflated


def test_world_has_visual_only_obstacles_and_a_floor() -> None:
    sc = load_scenario("corridor")
    model = build_world(sc, swqp.Panda().xml_path)
    assert model.nmocap == sc.num_obstacles
    assert model.opt.timestep == pytest.approx(0.001)
    for i in range(sc.num_obstacles):
        for name in (f"obstacle_{i}", f"obstacle_{i}_inflated"):
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)
            assert gid >= 0 and model.geom_contype[gid] == 0 and model.geom_conaffinity[gid] == 0
        gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"obstacle_{i}_inflated")
        assert model.geom_size[gid, 0] == pytest.approx(sc.obstacles[i][0].radius + 0.1)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor") >= 0


def test_other_shapes_get_matching_geoms() -> None:
    rot = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    obstacles = [
        swqp.Ellipsoid([0.5, 0, 0.5], [0.1, 0.05, 0.07], rotation=rot),
        swqp.Box([0.5, 0.3, 0.5], [0.1, 0.05, 0.07]),
        swqp.Cylinder([0.5, -0.3, 0.5], 0.05, 0.1),
    ]
    model = build_world(_scenario(obstacles=obstacles), swqp.Panda().xml_path)
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_0")
    assert model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_ELLIPSOID
    assert np.allclose(model.geom_size[gid], [0.1, 0.05, 0.07])
    body = model.geom_bodyid[gid]
    assert np.allclose(
        np.abs(model.body_quat[body]), [math.cos(math.pi / 4), 0, 0, math.sin(math.pi / 4)]
    )
    gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "obstacle_2")
    assert model.geom_type[gid] == mujoco.mjtGeom.mjGEOM_CYLINDER


def test_stops_when_the_goal_is_reached_and_settled(panda: swqp.Panda) -> None:
    target = Q_HOME + np.array([0.3, 0.2, 0.0, 0.3, 0.0, -0.1, 0.0])
    panda.forward(target)
    goal = panda.ee_position().copy()
    res = simulate(_scenario(goal=goal, timeout_s=10.0), controller=JointP(target))
    assert res.success and res.stop_reason == "goal_reached"
    assert res.final_error < 0.02
    assert res.time_to_goal is not None and 0.0 < res.time_to_goal <= res.sim_time < 10.0
    first = int(np.argmax(np.linalg.norm(res.ee - goal, axis=1) < 0.02))
    assert res.time_to_goal == pytest.approx(res.t[first])


def test_timings_statuses_and_json(panda: swqp.Panda) -> None:
    res = simulate(_scenario(timeout_s=0.5), controller=JointP(Q_HOME), record=False)
    assert res.t is None and res.q is None
    assert res.statuses == {"ok": 25, "other": 25}
    timing = res.timings["total"]
    samples = [1e-3 * (k % 3) for k in range(1, 51)]
    assert timing == StageTiming.from_samples(samples)
    assert timing.median == pytest.approx(1e-3) and timing.p99 == pytest.approx(2e-3)
    text = json.dumps(res.to_dict())
    assert '"success": false' in text and '"q"' not in text
    full = json.loads(
        json.dumps(
            simulate(_scenario(timeout_s=0.05), controller=JointP(Q_HOME)).to_dict(arrays=True)
        )
    )
    assert len(full["q"]) == 6 and full["min_clearance"] is None  # no obstacles: inf -> null


@pytest.mark.parametrize("tracking", TRACKING_LAWS)
def test_joint_limit_push_is_clipped(panda: swqp.Panda, tracking: str) -> None:
    q0 = Q_HOME.copy()
    q0[3] = panda.q_max[3] - 0.05
    res = simulate(
        _scenario(q0=q0, timeout_s=1.0),
        controller=ConstantVelocity([0, 0, 0, 0.5, 0, 0, 0]),
        tracking=tracking,
    )
    assert res.q[-1, 3] == pytest.approx(panda.q_max[3], abs=2e-3)
    assert 0.0 <= res.joint_limit_violation < 2e-3
    # measured at every physics step: at least what the control ticks saw
    at_ticks = joint_limit_violation(res.q, panda.q_min, panda.q_max)
    assert 0.0 < at_ticks <= res.joint_limit_violation


def test_joint_limit_violation_metric() -> None:
    lo, hi = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    assert joint_limit_violation([[0.0, 0.0], [1.2, -1.05]], lo, hi) == pytest.approx(0.2)
    assert joint_limit_violation([0.5, 0.5], lo, hi) == 0.0


def test_passive_viewer_without_display_raises_before_simulating(monkeypatch) -> None:
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)

    class Exploding:
        def step(self, *args):
            raise AssertionError("the controller must not run")

    with pytest.raises(ViewerError, match="display"):
        simulate(_scenario(), viewer="passive", controller=Exploding())


def test_bad_mode_and_viewer_are_rejected() -> None:
    with pytest.raises(swqp.InvalidInputError, match="viewer"):
        simulate(_scenario(), viewer="fancy")
    with pytest.raises(swqp.InvalidInputError, match="mode"):
        simulate(_scenario(), mode="magic")
    with pytest.raises(swqp.InvalidInputError, match="tracking"):
        simulate(_scenario(), tracking="pid")


def test_capsule_clearance_culling_matches_brute_force():
    """The bounding-ball culling of capsule_clearance never changes the minimum."""
    from swqp.metrics import capsule_clearance

    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.uniform(-0.5, 0.5, (12, 3))
        b = a + rng.normal(0, 0.1, (12, 3))
        radii = rng.uniform(0.01, 0.09, 12)
        shapes = [
            swqp.Box(rng.uniform(-0.6, 0.6, 3), rng.uniform(0.02, 0.2, 3)),
            swqp.Ellipsoid(rng.uniform(-0.6, 0.6, 3), rng.uniform(0.02, 0.2, 3)),
            swqp.Cylinder(rng.uniform(-0.6, 0.6, 3), 0.05, 0.1),
            swqp.Sphere(rng.uniform(-0.6, 0.6, 3), 0.08),
        ]
        brute = min(float(np.min(s.segment_distance(a, b).distance - radii)) for s in shapes)
        assert capsule_clearance(a, b, radii, shapes) == pytest.approx(brute, abs=1e-9)
