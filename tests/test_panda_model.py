"""The Panda models against the Franka description they were written from.

``robots/panda/panda.xml`` (MuJoCo) is checked against ``panda.urdf`` and
``panda_collision.urdf`` of example-robot-data (Pinocchio), and both
:class:`~swqp.robots.RobotModel` back-ends against finite differences.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from swqp.errors import InvalidInputError, RobotModelError
from swqp.robots import Panda, RobotModel, UrdfRobot
from swqp.robots.urdf import example_robot_data_share

#: docs/design.md §7.1
Q_MIN = np.array([-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973])
Q_MAX = np.array([2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973])
LINKS = [f"panda_link{i}" for i in range(8)] + [
    "panda_hand",
    "panda_leftfinger",
    "panda_rightfinger",
]
FINGER_OPENING_M = 0.04


def _urdf_path(file: str) -> str:
    return str(
        example_robot_data_share() / "example-robot-data/robots/panda_description/urdf" / file
    )


@pytest.fixture(scope="module")
def panda() -> Panda:
    return Panda()


@pytest.fixture(scope="module")
def urdf_robot() -> UrdfRobot:
    return UrdfRobot.panda_from_example_robot_data()


@pytest.fixture(scope="module")
def urdf_pin() -> tuple[pin.Model, pin.Data]:
    """panda.urdf with the fingers locked at the opening used by panda.xml."""
    full = pin.buildModelFromUrdf(_urdf_path("panda.urdf"))
    q_ref = pin.neutral(full)
    lock = [full.getJointId(f"panda_finger_joint{i}") for i in (1, 2)]
    for jid in lock:
        q_ref[full.joints[jid].idx_q] = FINGER_OPENING_M
    model = pin.buildReducedModel(full, lock, q_ref)
    return model, model.createData()


def _random_q(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(Q_MIN, Q_MAX, size=(n, 7))


def test_both_backends_satisfy_protocol(panda: Panda, urdf_robot: UrdfRobot) -> None:
    for robot in (panda, urdf_robot):
        assert isinstance(robot, RobotModel)
        assert robot.nv == 7
        assert robot.name == "panda"
        assert robot.joint_names == tuple(f"panda_joint{i}" for i in range(1, 8))
        assert np.all(robot.q_min <= robot.q_nominal) and np.all(robot.q_nominal <= robot.q_max)
    for attr in ("q_min", "q_max", "v_max", "a_max", "q_nominal"):
        np.testing.assert_array_equal(getattr(panda, attr), getattr(urdf_robot, attr), err_msg=attr)


def test_mjcf_frames_match_urdf(panda: Panda, urdf_pin: tuple[pin.Model, pin.Data]) -> None:
    model, data = urdf_pin
    mj_model = panda.model
    mj_data = mujoco.MjData(mj_model)
    body_ids = [mj_model.body(n).id for n in LINKS]
    frame_ids = [model.getFrameId(n) for n in LINKS]
    tcp_site = mj_model.site("tcp").id
    tcp_frame = model.getFrameId("panda_hand_tcp")
    for q in _random_q(np.random.default_rng(1), 60):
        mj_data.qpos[:] = q
        mujoco.mj_kinematics(mj_model, mj_data)
        pin.framesForwardKinematics(model, data, q)
        for name, bid, fid in zip(LINKS, body_ids, frame_ids, strict=True):
            pose = data.oMf[fid]
            np.testing.assert_allclose(mj_data.xpos[bid], pose.translation, atol=1e-6, err_msg=name)
            np.testing.assert_allclose(
                mj_data.xmat[bid].reshape(3, 3), pose.rotation, atol=1e-6, err_msg=name
            )
        tcp = data.oMf[tcp_frame]
        np.testing.assert_allclose(mj_data.site_xpos[tcp_site], tcp.translation, atol=1e-6)
        np.testing.assert_allclose(
            mj_data.site_xmat[tcp_site].reshape(3, 3), tcp.rotation, atol=1e-6
        )


def test_ee_matches_urdf_tcp(panda: Panda, urdf_robot: UrdfRobot) -> None:
    for q in _random_q(np.random.default_rng(2), 20):
        panda.forward(q)
        urdf_robot.forward(q)
        np.testing.assert_allclose(panda.ee_position(), urdf_robot.ee_position(), atol=1e-6)
        np.testing.assert_allclose(panda.ee_rotation(), urdf_robot.ee_rotation(), atol=1e-6)
        np.testing.assert_allclose(panda.ee_jacobian(), urdf_robot.ee_jacobian(), atol=1e-6)


def test_joint_limits_are_the_franka_limits(panda: Panda) -> None:
    np.testing.assert_array_equal(panda.q_min, Q_MIN)
    np.testing.assert_array_equal(panda.q_max, Q_MAX)
    ranges = np.array([panda.model.joint(n).range for n in panda.joint_names])
    np.testing.assert_array_equal(ranges, np.column_stack((Q_MIN, Q_MAX)))
    np.testing.assert_array_equal(panda.v_max, [2.175] * 4 + [2.61] * 3)


def test_actuators_are_franka_torque_limits(panda: Panda) -> None:
    m = panda.model
    assert m.nu == 7
    np.testing.assert_array_equal(m.actuator_ctrlrange[:, 1], [87, 87, 87, 87, 12, 12, 12])
    np.testing.assert_array_equal(m.actuator_ctrlrange[:, 0], -m.actuator_ctrlrange[:, 1])
    for k, jname in enumerate(panda.joint_names):
        assert m.actuator_trnid[k, 0] == m.joint(jname).id
    np.testing.assert_array_equal(panda.q_nominal, [0, -0.785, 0, -2.356, 0, 1.571, 0.785])


def test_inertials_match_urdf(panda: Panda) -> None:
    m = panda.model
    links = ET.parse(_urdf_path("panda.urdf")).getroot().findall("link")
    checked = 0
    for link in links:
        inertial = link.find("inertial")
        mass = float(inertial.find("mass").get("value"))
        if mass == 0.0:  # panda_link8, panda_hand_tcp: frames folded into other bodies
            continue
        body = m.body(link.get("name"))
        assert body.mass[0] == pytest.approx(mass, abs=1e-12)
        com = np.array(inertial.find("origin").get("xyz").split(), dtype=float)
        np.testing.assert_allclose(body.ipos, com, atol=1e-12)
        i = inertial.find("inertia").attrib
        full = np.array(
            [
                [i["ixx"], i["ixy"], i["ixz"]],
                [i["ixy"], i["iyy"], i["iyz"]],
                [i["ixz"], i["iyz"], i["izz"]],
            ],
            dtype=float,
        )
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, body.iquat)
        rot = rot.reshape(3, 3)
        np.testing.assert_allclose(rot @ np.diag(body.inertia) @ rot.T, full, atol=1e-9)
        checked += 1
    assert checked == len(LINKS)


def test_every_link_has_a_collision_capsule(panda: Panda) -> None:
    bodies = {c.body for c in panda.capsules}
    assert bodies == set(LINKS)
    names = [c.name for c in panda.capsules]
    assert len(set(names)) == len(names)
    assert {"panda_link5_b", "panda_link7_b"} <= set(names)
    # collision geoms never collide in simulation: the arm must not self-collide
    group = panda.model.geom_group == 3
    assert np.all(panda.model.geom_contype[group] == 0)
    assert np.all(panda.model.geom_conaffinity[group] == 0)
    movable = dict(zip(names, panda.capsule_movable, strict=True))
    assert not movable["panda_link0"]
    assert all(v for k, v in movable.items() if k != "panda_link0")


def test_capsules_match_collision_urdf(panda: Panda, urdf_robot: UrdfRobot) -> None:
    assert [c.name for c in panda.capsules] == [c.name for c in urdf_robot.capsules]
    assert [c.body for c in panda.capsules] == [c.body for c in urdf_robot.capsules]
    np.testing.assert_allclose(panda.capsule_radii, urdf_robot.capsule_radii, atol=1e-12)
    np.testing.assert_array_equal(panda.capsule_movable, urdf_robot.capsule_movable)
    for q in _random_q(np.random.default_rng(3), 20):
        panda.forward(q)
        urdf_robot.forward(q)
        a0, a1 = panda.capsule_segments()
        b0, b1 = urdf_robot.capsule_segments()
        # a segment has no direction: compare the end points as unordered pairs
        same = np.maximum(np.abs(a0 - b0).max(1), np.abs(a1 - b1).max(1))
        swapped = np.maximum(np.abs(a0 - b1).max(1), np.abs(a1 - b0).max(1))
        assert np.all(np.minimum(same, swapped) < 1e-6)


def _check_jacobians_by_finite_differences(
    robot: RobotModel, frames: tuple[pin.Model, pin.Data], q: np.ndarray, h: float = 1e-6
) -> None:
    """ee_jacobian and point_jacobian against central differences of FK.

    The test points sit 5 cm off each capsule's axis, fixed in its link frame;
    the link frames come from the URDF (shown equal to the MJCF's above).
    """
    model, data = frames
    frame_ids = [model.getFrameId(c.body) for c in robot.capsules]
    local = np.array([0.5 * (c.p0 + c.p1) + 0.05 for c in robot.capsules])

    def attached_points(qq: np.ndarray) -> np.ndarray:
        pin.framesForwardKinematics(model, data, qq)
        return np.array([data.oMf[f].act(p) for f, p in zip(frame_ids, local, strict=True)])

    points = attached_points(q)
    robot.forward(q)
    jac_ee = robot.ee_jacobian()
    rot0 = robot.ee_rotation()
    jac_pts = np.array([robot.point_jacobian(i, points[i]) for i in range(len(points))])
    assert jac_ee.shape == (6, 7) and jac_pts.shape == (len(points), 3, 7)
    np.testing.assert_array_equal(jac_pts[~robot.capsule_movable], 0.0)

    for k in range(7):
        dq = np.zeros(7)
        dq[k] = h
        robot.forward(q + dq)
        pos_p, rot_p = robot.ee_position(), robot.ee_rotation()
        robot.forward(q - dq)
        pos_m, rot_m = robot.ee_position(), robot.ee_rotation()
        np.testing.assert_allclose((pos_p - pos_m) / (2 * h), jac_ee[:3, k], atol=1e-6)
        # angular velocity from dR/dq R^T = [w]x
        skew = (rot_p - rot_m) / (2 * h) @ rot0.T
        omega = np.array([skew[2, 1], skew[0, 2], skew[1, 0]])
        np.testing.assert_allclose(omega, jac_ee[3:, k], atol=1e-6)
        v_points = (attached_points(q + dq) - attached_points(q - dq)) / (2 * h)
        np.testing.assert_allclose(jac_pts[:, :, k], v_points, atol=1e-6)


@pytest.mark.parametrize("backend", ["panda", "urdf_robot"])
def test_jacobians_match_finite_differences(
    backend: str, urdf_pin: tuple[pin.Model, pin.Data], request: pytest.FixtureRequest
) -> None:
    robot = request.getfixturevalue(backend)
    for q in _random_q(np.random.default_rng(4), 5):
        _check_jacobians_by_finite_differences(robot, urdf_pin, q)


def test_point_jacobian_out_argument(panda: Panda) -> None:
    panda.forward(panda.q_nominal)
    point = panda.capsule_segments()[0][7]
    out = np.empty((3, 7))
    assert panda.point_jacobian(7, point, out=out) is out
    np.testing.assert_array_equal(out, panda.point_jacobian(7, point))


def test_invalid_input_is_rejected(panda: Panda, urdf_robot: UrdfRobot) -> None:
    for robot in (panda, urdf_robot):
        with pytest.raises(InvalidInputError):
            robot.forward(np.zeros(6))
        with pytest.raises(InvalidInputError):
            robot.forward(np.full(7, np.nan))
        with pytest.raises(InvalidInputError):
            robot.point_jacobian(len(robot.capsules), np.zeros(3))
        with pytest.raises(InvalidInputError):
            robot.point_jacobian(0, np.zeros(2))


def test_missing_model_file_is_a_clear_error(tmp_path) -> None:
    with pytest.raises(RobotModelError, match="not found"):
        Panda(model_path=tmp_path / "nope.xml")


def test_gravity_compensated_pd_reaches_target(panda: Panda) -> None:
    """Torque actuators within the Franka limits hold and move the arm."""
    m = panda.model
    d = mujoco.MjData(m)
    d.qpos[:] = panda.q_nominal
    target = np.array([0.4, -0.3, -0.5, -1.9, 0.6, 1.9, -0.3])
    kp = np.array([400.0, 400.0, 400.0, 400.0, 100.0, 100.0, 40.0])
    kd = np.array([40.0, 40.0, 40.0, 40.0, 10.0, 10.0, 4.0])
    mujoco.mj_forward(m, d)
    for _ in range(2000):  # 2 s at 1 kHz
        d.ctrl[:] = d.qfrc_bias + kp * (target - d.qpos) - kd * d.qvel
        mujoco.mj_step(m, d)
    assert np.all(np.isfinite(d.qpos))
    np.testing.assert_allclose(d.qpos, target, atol=1e-3)
