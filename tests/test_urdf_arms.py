"""Arms beyond the Panda: UR5, Kinova Jaco 2 and xArm 7 of example-robot-data as
:class:`swqp.UrdfRobot`, their fitted capsules, self-collision pairs and MuJoCo models."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

import swqp
from swqp.errors import RobotModelError
from swqp.robots.capsule_fit import capsule_excess
from swqp.robots.collision_pairs import capsule_pair_distances, read_srdf_disabled
from swqp.robots.library import ARMS, example_arm
from swqp.robots.urdf import example_robot_data_share

try:
    import coal as fcl
except ImportError:  # pragma: no cover
    import hppfcl as fcl  # type: ignore[no-redef]

ARM_NAMES = ("ur5", "kinova", "xarm7")


@pytest.fixture(scope="module")
def arms() -> dict[str, swqp.UrdfRobot]:
    return {name: example_arm(name) for name in ARM_NAMES}


def _random_q(robot: swqp.UrdfRobot, rng: np.random.Generator) -> np.ndarray:
    low = np.maximum(robot.q_min, -np.pi)
    high = np.minimum(robot.q_max, np.pi)
    return low + rng.random(robot.nv) * (high - low)


def test_the_ur5_of_the_issue_loads():
    """It stopped at once: base_link's collision geometry is a mesh (BVHModelOBBRSS)."""
    share = example_robot_data_share()
    urdf = share / "example-robot-data/robots/ur_description/urdf/ur5_robot.urdf"
    joints = [j for j in ARMS["ur5"].joints]
    robot = swqp.UrdfRobot(urdf, ee_frame="tool0", actuated_joints=joints,
                           a_max=np.full(6, 5.0), package_dirs=[share])  # fmt: skip
    assert {c.body for c in robot.capsules} >= {"base_link", "upper_arm_link", "wrist_3_link"}
    kinds = {fit.link: fit.kind for fit in robot.geometry_fits}
    assert kinds["upper_arm_link"] == "mesh" and kinds["ee_link"] == "box"


@pytest.mark.parametrize("name", ARM_NAMES)
def test_every_collision_mesh_vertex_is_inside_its_links_capsules(arms, name):
    """On every link, at random postures: the vertices as coal loaded them (assimp, not
    trimesh) against the capsules as the controller sees them (world frame)."""
    robot = arms[name]
    geom = robot.geometry_model
    data = robot.model.createData()
    geom_data = pin.GeometryData(geom)
    rng = np.random.default_rng(7)
    links = {c.body for c in robot.capsules}
    checked = set()
    for _ in range(3):
        q = _random_q(robot, rng)
        robot.forward(q)
        p0, p1 = robot.capsule_segments()
        pin.updateGeometryPlacements(robot.model, data, geom, geom_data,
                                     robot.pinocchio_configuration(q))  # fmt: skip
        for k, obj in enumerate(geom.geometryObjects):
            if not isinstance(obj.geometry, fcl.BVHModelBase):
                continue
            link = robot.model.frames[obj.parentFrame].name
            vertices = np.asarray(obj.geometry.vertices()) * obj.meshScale
            placement = geom_data.oMg[k]
            world = vertices @ placement.rotation.T + placement.translation
            mine = [i for i, c in enumerate(robot.capsules) if c.body == link]
            capsules = [
                swqp.robots.capsule_fit.FittedCapsule(p0[i], p1[i], robot.capsule_radii[i])
                for i in mine
            ]
            excess = capsule_excess(tuple(capsules), world)
            assert excess.max() <= 1e-9, f"{name} {link}: a vertex {excess.max():.2e} m outside"
            checked.add(link)
    assert checked == {link for link in links if any(
        f.kind == "mesh" for f in robot.geometry_fits if f.link == link)}  # fmt: skip
    assert len(checked) >= 6


@pytest.mark.parametrize("name", ARM_NAMES)
def test_volume_added_is_reported_per_collision_element(arms, name):
    robot = arms[name]
    assert len(robot.geometry_fits) == len(robot.geometry_model.geometryObjects)
    for fit in robot.geometry_fits:
        assert fit.capsule_volume >= fit.shape_volume > 0.0
        assert 0.0 <= fit.added_fraction < 5.0  # UR5's flat base disc: +381 %
    assert sum(f.capsules for f in robot.geometry_fits) == len(robot.capsules)


def test_continuous_joints_are_angles(arms):
    """The Kinova's joints 1, 4 and 6 are continuous: Pinocchio holds (cos, sin)."""
    robot = arms["kinova"]
    assert robot.model.nq == 9 and robot.nv == 6
    np.testing.assert_allclose(robot.q_min[[0, 3, 5]], -2 * np.pi)
    q = np.array([4.0, 2.0, 1.5, -3.0, 2.5, 0.3])
    pin_q = robot.pinocchio_configuration(q)
    np.testing.assert_allclose(pin_q[:2], [np.cos(4.0), np.sin(4.0)])
    # the end effector's Jacobian is the derivative in the angles
    robot.forward(q)
    jac = robot.ee_jacobian()[:3]
    h = 1e-6
    for k in range(6):
        dq = np.zeros(6)
        dq[k] = h
        robot.forward(q + dq)
        plus = robot.ee_position()
        robot.forward(q - dq)
        minus = robot.ee_position()
        np.testing.assert_allclose((plus - minus) / (2 * h), jac[:, k], atol=1e-6)


@pytest.mark.parametrize("name", ARM_NAMES)
def test_self_collision_pairs_follow_the_rules(arms, name):
    robot = arms[name]
    pairs = robot.self_collision_pairs
    assert pairs.shape[1] == 2 and len(pairs) > 0
    model = robot.model
    joint = {c.body: model.frames[model.getFrameId(c.body)].parentJoint for c in robot.capsules}
    srdf = read_srdf_disabled(robot.srdf_path) if robot.srdf_path is not None else frozenset()
    for i, j in pairs.tolist():
        a, b = robot.capsules[i].body, robot.capsules[j].body
        ja, jb = joint[a], joint[b]
        assert ja != jb and model.parents[ja] != jb and model.parents[jb] != ja
        assert frozenset((a, b)) not in srdf
    robot.forward(robot.q_nominal)
    gaps = capsule_pair_distances(robot.capsule_segments(), robot.capsule_radii, pairs)
    assert gaps.min() >= swqp.ControllerConfig().self_clearance_m


def test_panda_backends_have_the_same_self_collision_pairs():
    np.testing.assert_array_equal(
        swqp.Panda().self_collision_pairs, example_arm("panda").self_collision_pairs
    )


def test_unknown_arm_and_unreadable_geometry_are_clear_errors(tmp_path):
    with pytest.raises(RobotModelError, match="unknown arm"):
        example_arm("nope")
    urdf = tmp_path / "bad.urdf"
    urdf.write_text(
        '<robot name="r"><link name="a"><collision><geometry><mesh filename="missing.stl"/>'
        '</geometry></collision></link><joint name="j" type="revolute"><parent link="a"/>'
        '<child link="b"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="1" '
        'effort="1"/></joint><link name="b"/></robot>'
    )
    with pytest.raises(RobotModelError):
        swqp.UrdfRobot(urdf, ee_frame="b", actuated_joints=["j"], a_max=np.ones(1))


# -------------------------------------------------------------------------- MuJoCo
@pytest.mark.parametrize("name", (*ARM_NAMES, "panda"))
def test_mujoco_model_matches_the_kinematics(arms, name):
    """MuJoCo's compile of the URDF: the tcp site and the capsule geoms where
    Pinocchio puts them (to the 6 digits MJCF files are written with), locked joints
    removed, one motor per joint, DAE meshes converted."""
    robot = arms[name] if name in arms else example_arm(name)
    model = mujoco.MjModel.from_xml_path(str(robot.xml_path))
    data = mujoco.MjData(model)
    assert model.nq == robot.nv and model.nu == robot.nv
    np.testing.assert_allclose(model.jnt_range[:, 0], robot.q_min, atol=1e-5)
    assert np.all(model.geom_contype == 0) and np.all(model.geom_conaffinity == 0)
    tcp = model.site("tcp").id
    rng = np.random.default_rng(3)
    for _ in range(4):
        q = _random_q(robot, rng)
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        robot.forward(q)
        np.testing.assert_allclose(data.site_xpos[tcp], robot.ee_position(), atol=5e-6)
        np.testing.assert_allclose(data.site_xmat[tcp].reshape(3, 3), robot.ee_rotation(),
                                   atol=1e-5)  # fmt: skip
        p0, p1 = robot.capsule_segments()
        for i, capsule in enumerate(robot.capsules):
            gid = model.geom(f"capsule_{capsule.name}").id
            np.testing.assert_allclose(data.geom_xpos[gid], 0.5 * (p0[i] + p1[i]), atol=5e-6)
    if name == "kinova":  # every link's COLLADA mesh, read from an STL copy
        import xml.etree.ElementTree as ET  # noqa: PLC0415

        files = [m.get("file") for m in ET.parse(robot.xml_path).getroot().iter("mesh")]
        assert len(files) >= 7 and all(f.endswith(".stl") and "/meshes/" in f for f in files)


def test_simulate_runs_a_urdf_arm_and_holds_its_limits(arms):
    robot = arms["ur5"]
    robot.forward(robot.q_nominal)
    x = robot.ee_position()
    scenario = swqp.Scenario(
        name="ur5-short", description="a short reach past a sphere",
        start_q=robot.q_nominal, goal=x + np.array([0.0, 0.2, -0.05]),
        obstacles=(swqp.Sphere(x + np.array([0.12, 0.1, 0.0]), 0.04),), timeout_s=1.5,
    )  # fmt: skip
    result = swqp.simulate(scenario, mode="raw", robot=robot,
                           config=scenario.controller_config(tool_length_m=0.0))  # fmt: skip
    assert result.num_ticks == 150
    assert result.joint_limit_violation == 0.0
    assert result.max_tracking_error < 0.02
    assert np.linalg.norm(result.ee[-1] - scenario.goal) < 0.5 * np.linalg.norm(
        result.ee[0] - scenario.goal
    )
    assert result.min_clearance > 0.0


# ---------------------------------------------------------------- Panda two ways
def _panda_folded(robot: swqp.UrdfRobot) -> np.ndarray:
    """A Panda posture with a self-collision pair 2-5 cm apart."""
    rng = np.random.default_rng(5)
    for _ in range(20000):
        q = robot.q_min + rng.random(robot.nv) * (robot.q_max - robot.q_min)
        robot.forward(q)
        gaps = capsule_pair_distances(
            robot.capsule_segments(), robot.capsule_radii, robot.self_collision_pairs
        )
        if 0.02 < gaps.min() < 0.05:
            return q
    raise AssertionError("no folded Panda posture")


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_panda_through_the_urdf_and_the_mjcf_gives_the_same_commands(mode):
    """Same states in, commands within 1e-6 rad/s out: with obstacle rows (a sphere and
    a box in reach) from the home posture, with self-collision rows from a folded one."""
    mjcf, urdf = swqp.Panda(), example_arm("panda")
    rows, self_rows = 0, 0
    for start in (mjcf.q_nominal.copy(), _panda_folded(urdf)):
        a = swqp.Controller(mjcf, mode=mode)
        b = swqp.Controller(urdf, mode=mode)
        q = start
        mjcf.forward(q)
        x = mjcf.ee_position()
        obstacles = [
            swqp.Sphere(x + np.array([0.05, 0.2, 0.0]), 0.06),
            swqp.Box(x + np.array([0.0, -0.25, -0.1]), [0.05, 0.04, 0.08]),
        ]
        goal = x + np.array([0.0, 0.35, 0.0])
        for _ in range(30):
            ca = a.step(q, goal, obstacles, 0.01)
            cb = b.step(q, goal, obstacles, 0.01)
            assert ca.active_pairs == cb.active_pairs
            np.testing.assert_allclose(ca.qdot, cb.qdot, atol=1e-6)
            # the same rows (a capsule whose ends are swapped gives its end rows in
            # another order)
            ra, rb = a.last_problem.rows, b.last_problem.rows
            np.testing.assert_allclose(np.sort(ra.distance), np.sort(rb.distance), atol=1e-9)
            rows += ca.active_pairs
            self_rows += int((ra.obstacle < 0).sum())
            q = q + ca.qdot * 0.01
    assert rows > 0 and self_rows > 0
