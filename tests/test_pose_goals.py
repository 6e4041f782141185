"""Pose goals and work-cell goals: the orientation is tracked in the null space of the
position, goal-aware inflation lets the end effector arrive next to a surface, and the
work-cell families generate valid pick problems."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

import swqp
from swqp._validation import as_rotation
from swqp.campaign import workcell_families
from swqp.campaign.generators import generate_instance
from swqp.metrics import capsule_clearance
from swqp.qp.tasks import rotation_error


@pytest.fixture(scope="module")
def panda():
    return swqp.Panda()


def _rollout(ctrl, robot, q, goal, obstacles, ticks, **kw):
    """Kinematic closed loop; (q, commands, least link clearance to the real obstacles)."""
    least = np.inf
    cmds = []
    for _ in range(ticks):
        cmd = ctrl.step(q, goal, obstacles, 0.01, **kw)
        q = q + cmd.qdot * 0.01
        cmds.append(cmd)
        if obstacles:
            robot.forward(q)
            p0, p1 = robot.capsule_segments()
            mov = robot.capsule_movable
            least = min(
                least, capsule_clearance(p0[mov], p1[mov], robot.capsule_radii[mov], obstacles)
            )
    return q, cmds, least


@pytest.mark.parametrize("seed", range(5))
def test_a_quaternion_is_the_rotation_scipy_gives(seed):
    wxyz = np.random.default_rng(seed).normal(size=4)
    want = Rotation.from_quat([*wxyz[1:], wxyz[0]]).as_matrix()
    np.testing.assert_allclose(as_rotation(wxyz, 3), want, atol=1e-12)
    np.testing.assert_allclose(as_rotation(-wxyz, 3), want, atol=1e-12)  # q and -q


def test_the_position_is_reached_exactly_and_the_orientation_approaches_its_goal(panda):
    panda.forward(panda.q_nominal)
    start_rot, x0 = panda.ee_rotation(), panda.ee_position()
    goal = x0 + np.array([0.05, 0.1, -0.05])
    target = Rotation.from_rotvec([0.0, 0.0, 0.8]).as_matrix() @ start_rot
    free = swqp.Controller(panda)
    q_free, _, _ = _rollout(free, panda, panda.q_nominal.copy(), goal, [], 600)
    posed = swqp.Controller(panda)
    q, cmds, _ = _rollout(posed, panda, panda.q_nominal.copy(), goal, [], 600, orientation=target)
    panda.forward(q)
    before = np.linalg.norm(rotation_error(target, start_rot))
    after = np.linalg.norm(rotation_error(target, panda.ee_rotation()))
    assert np.linalg.norm(panda.ee_position() - goal) < 0.005  # the primary task
    # the rotation arrives: the posture keeps to the twist's null space, not the position's
    assert after < 0.02 * before
    panda.forward(q_free)
    assert np.linalg.norm(rotation_error(target, panda.ee_rotation())) > 0.5 * before
    assert all(np.all(np.isfinite(c.qdot)) for c in cmds)


def test_with_a_pose_goal_the_posture_moves_neither_the_tool_nor_its_rotation(panda):
    from swqp.qp import Kinematics, NullSpacePosture
    from swqp.qp.tasks import twist_null_space_projector

    rng = np.random.default_rng(4)
    for _ in range(10):
        q = rng.uniform(panda.q_min + 0.3, panda.q_max - 0.3)
        panda.forward(q)
        kin = Kinematics.of(q, panda.ee_jacobian(), panda.ee_rotation())
        null = twist_null_space_projector(kin.jacobian)
        # J N = eps (J J^T + eps I)^-1 J: the damping eps = 1e-6 leaks at most eps / sigma_min
        leak = 1e-6 / np.linalg.svd(kin.jacobian, compute_uv=False).min()
        assert np.linalg.norm(kin.jacobian @ null, 2) <= 1.01 * leak
        posture = NullSpacePosture(panda.q_nominal, 1.0, 1.0, pose=True).objective(kin)
        # its gradient H qdot + c has no component that turns or moves the tool (H = 2 N^T N)
        assert np.linalg.norm(kin.jacobian @ posture.H, 2) <= 2.02 * leak
        assert np.linalg.norm(kin.jacobian @ posture.c) <= 2.02 * leak * 10.0


def test_a_turn_the_wrist_cannot_make_the_short_way_is_taken_the_long_way(panda):
    from swqp.qp.tasks import long_way_round

    margin = 0.05
    lo, hi = panda.q_min + margin, panda.q_max - margin
    for wrist, long_way in ((2.0, True), (-1.0, False)):
        q = panda.q_nominal.copy()
        q[6] = wrist
        turned = q.copy()
        turned[6] += 2.5  # the flange 2.5 rad on: past the limit from 2.0, not from -1.0
        panda.forward(turned)
        goal = panda.ee_rotation()
        panda.forward(q)
        error = rotation_error(goal, panda.ee_rotation())
        assert np.linalg.norm(error) == pytest.approx(2.5, abs=1e-6)
        assert long_way_round(panda.ee_jacobian(), q, error, lo, hi) is long_way
    # a turn below two thirds of a half turn is always taken the short way
    assert not long_way_round(panda.ee_jacobian(), q, 0.3 * error, lo, hi)


def test_a_pose_goal_behind_the_wrists_limit_is_reached_the_long_way_round(panda):
    # free space; the goal pose from a configuration inside the limits, whose rotation
    # the short way would run joint 7 into its upper limit (the tool then stalls 11 cm
    # and 0.53 rad off, both joints 2 and 7 at their limits)
    q_goal = np.array([0.93, -0.8, 1.47, -1.48, -0.81, 1.66, -1.91])
    panda.forward(q_goal)
    goal, target = panda.ee_position().copy(), panda.ee_rotation().copy()
    ctrl = swqp.Controller(panda)
    q, cmds, _ = _rollout(ctrl, panda, panda.q_nominal.copy(), goal, [], 1200, orientation=target)
    panda.forward(q)
    assert np.linalg.norm(panda.ee_position() - goal) < 0.01
    assert np.linalg.norm(rotation_error(target, panda.ee_rotation())) < 0.1
    assert np.all(q >= panda.q_min) and np.all(q <= panda.q_max)
    assert cmds[-1].status == "goal_reached"


def test_a_pose_goal_is_reached_only_with_its_rotation(panda):
    panda.forward(panda.q_nominal)
    goal, start = panda.ee_position().copy(), panda.ee_rotation()
    off = Rotation.from_rotvec([0.0, 0.0, 0.5]).as_matrix() @ start
    frozen = swqp.ControllerConfig(goal_orientation_weight=0.0)  # the tool does not turn
    for orientation, reached in ((None, True), (start, True), (off, False)):
        ctrl = swqp.Controller(panda, config=frozen)
        kw = {} if orientation is None else {"orientation": orientation}
        _, cmds, _ = _rollout(ctrl, panda, panda.q_nominal.copy(), goal, [], 300, **kw)
        assert all(("goal_reached" in c.flags) is reached for c in cmds)
        assert "stagnation" not in cmds[-1].flags  # at the position, the rotation off


def test_the_goal_rotation_share_is_full_near_the_goal_and_fades_smoothly_to_zero():
    cfg = swqp.ControllerConfig(goal_orientation_near_m=0.1, goal_orientation_far_m=0.3)
    d = np.linspace(0.0, 0.5, 501)
    share = np.array([cfg.goal_rotation_share(x) for x in d])
    assert np.all(share[d <= 0.1] == 1.0) and np.all(share[d >= 0.3] == 0.0)
    assert np.all(np.diff(share) <= 0.0)  # monotone
    assert np.abs(np.diff(share)).max() < 0.01  # continuous (15 / (2 * 200) per step)
    assert cfg.goal_rotation_share(0.2) == pytest.approx(0.5)
    always = swqp.ControllerConfig(goal_orientation_far_m=None)
    assert always.goal_rotation_share(5.0) == 1.0
    with pytest.raises(swqp.InvalidInputError, match="goal_orientation_far_m"):
        swqp.ControllerConfig(goal_orientation_near_m=0.2, goal_orientation_far_m=0.2)
    with pytest.raises(swqp.InvalidInputError, match="goal_orientation_near_m"):
        swqp.ControllerConfig(goal_orientation_near_m=-0.1)


def test_far_from_its_goal_a_pose_goal_steers_as_a_position_goal_and_near_it_turns_the_tool(
    panda,
):
    panda.forward(panda.q_nominal)
    x0, start_rot = panda.ee_position(), panda.ee_rotation()
    target = Rotation.from_rotvec([0.0, 0.0, 1.5]).as_matrix() @ start_rot
    for offset, far in ((0.4, True), (0.05, False)):
        goal = x0 + np.array([offset, 0.0, 0.0])
        posed, plain_goal = swqp.Controller(panda), swqp.Controller(panda)
        a = posed.step(panda.q_nominal, goal, [], 0.01, orientation=target).qdot
        b = plain_goal.step(panda.q_nominal, goal, [], 0.01).qdot
        if far:  # the rotation is free on the way: the same command as without it
            np.testing.assert_allclose(a, b, atol=1e-12)
        else:  # the tool turns toward the goal rotation
            panda.forward(panda.q_nominal)
            omega = panda.ee_jacobian()[3:] @ a
            assert omega @ rotation_error(target, start_rot) > 0.0
            assert np.linalg.norm(a - b) > 1e-3
    tracked = swqp.Controller(panda, config=swqp.ControllerConfig(goal_orientation_far_m=None))
    goal = x0 + np.array([0.4, 0.0, 0.0])
    a = tracked.step(panda.q_nominal, goal, [], 0.01, orientation=target).qdot
    b = swqp.Controller(panda).step(panda.q_nominal, goal, [], 0.01).qdot
    assert np.linalg.norm(a - b) > 1e-3  # with far = None the rotation is tracked everywhere


def test_from_under_a_table_the_arm_comes_out_and_reaches_the_pick_pose_unguided(tmp_path):
    """``table_under`` seeds 0-7 run to the end on a process pool, reactive only: the
    rotation free on the way out (it pinned the wrist at its joint limits when tracked
    from the start), every goal pose reached, no collision, no joint-limit violation."""
    from swqp.campaign.runner import run_campaign  # noqa: PLC0415

    result = run_campaign(tmp_path / "under.jsonl", ["table_under"], 8, ["starworld+qp"],
                          workers=2, progress=False)  # fmt: skip
    assert len(result.rows) == 8
    for row in result.rows:
        assert row["status"] == "ok", row.get("error")
        assert row["success"], (row["seed"], row["final_error"], row["final_orientation_error"])
        assert not row["collision"] and row["joint_limit_violation"] <= 1e-6


def test_a_4x4_goal_is_the_position_and_the_orientation(panda):
    target = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    pose = np.eye(4)
    pose[:3, :3], pose[:3, 3] = target, [0.4, 0.2, 0.4]
    a, b = swqp.Controller(panda), swqp.Controller(panda)
    q = panda.q_nominal.copy()
    wxyz = Rotation.from_matrix(target).as_quat()[[3, 0, 1, 2]]
    for _ in range(5):
        ca = a.step(q, pose, [], 0.01)
        cb = b.step(q, pose[:3, 3], [], 0.01, orientation=wxyz)
        np.testing.assert_allclose(ca.qdot, cb.qdot, atol=1e-9)
        q = q + ca.qdot * 0.01


@pytest.mark.parametrize(
    ("goal", "orientation", "match"),
    [
        (np.eye(4) * 2.0, None, "last row"),
        (np.eye(4), np.eye(3), "once"),
        (np.array([0.4, 0.0, 0.4]), np.diag([1.0, 1.0, -1.0]), "proper rotation"),
        (np.array([0.4, 0.0, 0.4]), np.zeros(4), "quaternion"),
        (np.array([0.4, 0.0, 0.4]), [True, False, False, False], "orientation"),
        (np.array([0.4, 0.0, 0.4]), np.ones((2, 2)), "orientation"),
    ],
)
def test_a_bad_pose_goal_is_refused_with_a_clear_error(panda, goal, orientation, match):
    with pytest.raises(swqp.InvalidInputError, match=match):
        swqp.Controller(panda).step(panda.q_nominal, goal, [], 0.01, orientation=orientation)


def _table_pick() -> tuple[list, np.ndarray]:
    top = swqp.Box([0.55, 0.0, 0.20], [0.25, 0.4, 0.02], name="table top")
    can = swqp.Cylinder([0.55, 0.1, 0.29], 0.04, 0.07, name="can")
    other = swqp.Box([0.5, -0.15, 0.27], [0.04, 0.04, 0.05], name="box")
    return [top, can, other], np.array([0.55, 0.1, 0.29 + 0.07 + 0.07])


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_goal_aware_inflation_lets_the_hand_arrive_over_an_object_and_keeps_the_links_clear(
    panda, mode
):
    obstacles, goal = _table_pick()
    down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    ctrl = swqp.Controller(panda, mode=mode)
    q, cmds, least = _rollout(ctrl, panda, panda.q_nominal.copy(), goal, obstacles, 800,
                              orientation=down)  # fmt: skip
    panda.forward(q)
    assert np.linalg.norm(panda.ee_position() - goal) < 0.02
    assert least > 0.02 - 2e-3  # the link clearance from the real shapes holds
    if mode == "starworld":
        assert any(c.world is not None and c.world.goal_reduced for c in cmds)
    off = swqp.Controller(panda, mode=mode, config=swqp.ControllerConfig(goal_room_m=None))
    q_off, _, _ = _rollout(off, panda, panda.q_nominal.copy(), goal, obstacles, 800,
                           orientation=down)  # fmt: skip
    panda.forward(q_off)
    assert np.linalg.norm(panda.ee_position() - goal) > 0.03  # the inflation holds it off


@pytest.mark.parametrize("family", workcell_families.WORKCELL_FAMILIES)
def test_work_cell_instances_are_deterministic_and_keep_their_rules(panda, family):
    for seed in range(3):
        inst = generate_instance(family, seed, panda)
        again = generate_instance(family, seed, panda)
        sc = inst.scenario
        assert np.array_equal(sc.goal, again.scenario.goal)
        assert np.array_equal(sc.goal_rotation, again.scenario.goal_rotation)
        real = [o for o, _ in sc.obstacles]
        panda.forward(sc.start_q)
        p0, p1 = panda.capsule_segments()
        assert capsule_clearance(p0, p1, panda.capsule_radii, real) >= 0.03
        assert min(o.signed_distance(sc.goal[None])[0] for o in real) >= 0.05
        rot = sc.goal_rotation
        np.testing.assert_allclose(rot.T @ rot, np.eye(3), atol=1e-9)
        assert abs(rot[2, 1]) < 1e-9  # the fingers close horizontally


@pytest.mark.parametrize("family", ["shelf", "table_under"])
def test_work_cell_goal_poses_have_a_collision_free_arm_pose(panda, family):
    from swqp.ik import solve_ik  # noqa: PLC0415

    sc = generate_instance(family, 1, panda).scenario
    static = [o for o, m in sc.obstacles if m.is_static]
    rng = np.random.default_rng(5)
    low, high = panda.q_min + 0.05, panda.q_max - 0.05
    best = -np.inf  # an IK search of its own, seeded differently from the generator's
    for k in range(60):
        q = solve_ik(panda, panda.q_nominal if k == 0 else rng.uniform(low, high), sc.goal,
                     sc.goal_rotation, low, high)  # fmt: skip
        if q is not None:
            panda.forward(q)
            p0, p1 = panda.capsule_segments()
            best = max(best, capsule_clearance(p0, p1, panda.capsule_radii, static))
    assert best >= 0.0  # some arm pose takes the goal pose without touching the furniture


def test_table_under_starts_under_the_top_and_shelf_sweep_crosses_the_front(panda):
    sc = generate_instance("table_under", 0, panda).scenario
    top = sc.obstacles[0][0]
    panda.forward(sc.start_q)
    x = panda.ee_position()
    assert x[2] < top.center[2] - top.half_extents[2]  # below the top's underside
    assert top.contains(np.array([[x[0], x[1], top.center[2]]]))[0]  # within its footprint
    sweep = generate_instance("shelf_sweep", 0, panda).scenario
    ball, motion = sweep.obstacles[-1]
    assert not motion.is_static
    ends = np.array([motion.position(t) for t in np.linspace(0.0, 1.0 / motion.frequency_hz, 50)])
    shelf = [o for o, m in sweep.obstacles if m.is_static]
    lateral = motion.amplitude / np.linalg.norm(motion.amplitude)
    span = [max(float(o.support(lateral[None] * s)[0]) for o in shelf) for s in (1.0, -1.0)]
    assert (ends @ lateral).max() > span[0] and -(ends @ lateral).min() > span[1]


def test_a_scenario_takes_a_goal_rotation_from_a_file(tmp_path):
    path = tmp_path / "pose.toml"
    path.write_text(
        "start_q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]\n"
        "goal = [0.45, 0.1, 0.4]\ngoal_rotation = [0.0, 1.0, 0.0, 0.0]\n",
        encoding="utf-8",
    )
    sc = swqp.load_scenario(path)
    np.testing.assert_allclose(sc.goal_rotation, np.diag([1.0, -1.0, -1.0]), atol=1e-12)
    path.write_text(path.read_text().replace("[0.0, 1.0, 0.0, 0.0]", "[0.0, 0.0]"))
    with pytest.raises(swqp.ScenarioError, match="goal_rotation"):
        swqp.load_scenario(path)


def test_the_shelf_example_reads_its_scene_and_runs_a_pick(capsys):
    import runpy

    example = runpy.run_path(str(Path(__file__).resolve().parents[1] / "examples" / "shelf.py"))
    assert example["main"](["--object", "object_3", "--timeout", "2"]) == 0
    out = capsys.readouterr().out
    assert "object_3:" in out and "scenario        shelf-object_3 (starworld)" in out
    assert example["main"](["--object", "nothing"]) == 1
    # a pick no arm pose takes with the links clear is skipped with the campaign's reason
    assert example["main"](["--object", "object_0", "--timeout", "2"]) == 0
    out = capsys.readouterr().out
    assert "object_0: skipped, no arm pose takes its pre-grasp with every link 2 cm clear" in out
    assert "picked 0 of 0 objects (1 skipped)" in out


def _can_on_a_table() -> tuple[list, np.ndarray]:
    top = swqp.Box([0.55, 0.0, 0.20], [0.25, 0.4, 0.02], name="table")
    can = swqp.Cylinder([0.5, 0.1, 0.29], 0.03, 0.07, name="can")
    return [top, can], np.array([0.5, 0.1, 0.365])  # 5 mm above the can's top


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_a_grasp_target_lets_the_hand_reach_it_while_every_other_link_keeps_clear(panda, mode):
    obstacles, goal = _can_on_a_table()
    down = np.diag([1.0, -1.0, -1.0])
    grasp, movable = panda.grasp_capsules, panda.capsule_movable
    assert [c.name for c, g in zip(panda.capsules, grasp, strict=True) if g] == [
        "panda_hand", "panda_leftfinger", "panda_rightfinger"
    ]  # fmt: skip
    finals = {}
    for target in (None, "can"):
        ctrl = swqp.Controller(panda, mode=mode)
        q, hand, others = panda.q_nominal.copy(), np.inf, np.inf
        for _ in range(600):
            cmd = ctrl.step(q, goal, obstacles, 0.01, orientation=down, target=target)
            q = q + cmd.qdot * 0.01
            panda.forward(q)
            p0, p1 = panda.capsule_segments()
            r = panda.capsule_radii
            hand = min(hand, capsule_clearance(p0[grasp], p1[grasp], r[grasp], obstacles[1:]))
            rest = movable & ~grasp
            others = min(
                others,
                capsule_clearance(p0[rest], p1[rest], r[rest], obstacles),
                capsule_clearance(p0[movable], p1[movable], r[movable], obstacles[:1]),
            )
        panda.forward(q)
        finals[target] = np.linalg.norm(panda.ee_position() - goal)
        assert others > 0.02 - 2e-3  # every other link (and the hand from the table)
        assert hand >= 0.0 if target else hand > 0.02 - 2e-3
    assert finals["can"] < 0.005 < 0.015 < finals[None]


@pytest.mark.parametrize(
    ("target", "match"),
    [("cup", "no obstacle of that name"), (swqp.Sphere([0, 0, 0], 0.1), "one of the obstacles"),
     (3, "an obstacle or an obstacle's name")],
)  # fmt: skip
def test_a_bad_grasp_target_is_a_clear_error(panda, target, match):
    obstacles, goal = _can_on_a_table()
    with pytest.raises(swqp.InvalidInputError, match=match):
        swqp.Controller(panda).step(panda.q_nominal, goal, obstacles, 0.01, target=target)
    twins = [*obstacles, swqp.Sphere([0.2, 0.4, 0.5], 0.05, name="can")]
    with pytest.raises(swqp.InvalidInputError, match="2 obstacles of that name"):
        swqp.Controller(panda).step(panda.q_nominal, goal, twins, 0.01, target="can")


def test_a_pose_goals_orientation_error_is_measured_and_reported(panda):
    from swqp.campaign.stats import format_orientations

    wall = swqp.load_scenario("wall").with_(timeout_s=0.5)
    assert swqp.simulate(wall, record=False).final_orientation_error is None
    down = np.diag([1.0, -1.0, -1.0])
    result = swqp.simulate(wall.with_(goal_rotation=down))
    panda.forward(wall.start_q)
    start = np.linalg.norm(rotation_error(down, panda.ee_rotation()))
    panda.forward(result.q[-1])
    end = np.linalg.norm(rotation_error(down, panda.ee_rotation()))
    assert abs(result.final_orientation_error - end) < 0.02  # the last recorded tick's
    assert result.final_orientation_error < 0.7 * start  # the pose goal is tracked
    assert result.to_dict()["final_orientation_error"] == result.final_orientation_error
    rows = [
        {"family": "shelf", "method": "raw+qp", "success": True, "final_orientation_error": e}
        for e in (0.05, 0.08, 0.3)
    ] + [{"family": "shelf", "method": "raw+qp", "success": False, "final_orientation_error": 1.0}]
    text = format_orientations(rows)  # rows without their tolerances: success was the position's
    assert "position and orientation reached 2/4, position alone 1" in text
    assert "median 0.080" in text
    assert format_orientations([{"family": "wall", "method": "raw+qp"}]) == "no pose goals"
