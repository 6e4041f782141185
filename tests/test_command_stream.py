"""The command stream a real arm would accept: rate-limited, calm when stuck, strict on input.

Each test reproduces a fault seen on main before the safety issue (docs/reliability.md
lists them with the behaviour checked here).
"""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.errors import InvalidInputError, InvalidObstacleError

DT = 0.01


@pytest.fixture(scope="module")
def panda() -> swqp.Panda:
    return swqp.Panda()


def _names(robot) -> list[str]:
    return [c.name for c in robot.capsules]


def link_distances(robot, q, obstacles) -> np.ndarray:
    """(c,) each capsule's signed distance to the nearest obstacle, m (an independent
    evaluation: the shapes' own segment distances, capsule by capsule)."""
    robot.forward(q)
    p0, p1 = robot.capsule_segments()
    out = np.full(len(robot.capsules), np.inf)
    for k in range(len(robot.capsules)):
        for o in obstacles:
            d = float(o.segment_distance(p0[k : k + 1], p1[k : k + 1]).distance[0])
            out[k] = min(out[k], d - robot.capsule_radii[k])
    return out


def forearm_under_table(robot, gap_m: float, joint4: float = -2.8):
    """A start with the forearm (link5) ``gap_m`` under a table top, and the table.

    The table's near edge is at the forearm's end, so the elbow (link4) lies along
    that edge: the case in which a row at one end of a capsule let the other end in.
    """
    q = robot.q_nominal.copy()
    q[1], q[3], q[5] = 0.2, joint4, 2.5
    robot.forward(q)
    p0, p1 = robot.capsule_segments()
    i = _names(robot).index("panda_link5")
    top = max(p0[i][2], p1[i][2]) + robot.capsule_radii[i]
    x0 = max(p0[i][0], p1[i][0])
    table = swqp.Box([x0 + 0.45, 0.0, top + gap_m + 0.02], [0.45, 0.6, 0.02])
    return q, table


def rollout(ctrl, q, goal, obstacles, ticks, dt=DT):
    """Integrate the commands kinematically; (qs, commands)."""
    qs, cmds = [], []
    for _ in range(ticks):
        cmd = ctrl.step(q, goal, obstacles, dt)
        q = q + cmd.qdot * dt
        qs.append(q)
        cmds.append(cmd)
    return np.array(qs), cmds


# ------------------------------------------------------------ a link near a box
@pytest.mark.parametrize("mode", ["raw", "starworld"])
@pytest.mark.parametrize("gap", [0.003, -0.004])
def test_a_link_inside_its_safety_distance_never_goes_deeper(panda, mode, gap):
    """The forearm starts 3 mm under (or 4 mm into) a table top, inside the 2 cm link
    clearance. Kinematically, no link ever comes nearer the table than at the start,
    and the clearance is recovered, or held, never traded away."""
    q0, table = forearm_under_table(panda, gap)
    start = link_distances(panda, q0, [table]).min()
    assert start < 0.02
    goal = table.center + np.array([-0.1, 0.0, 0.3])  # above the table
    ctrl = swqp.Controller(panda, mode=mode)
    qs, cmds = rollout(ctrl, q0, goal, [table], 300)
    worst = min(link_distances(panda, q, [table]).min() for q in qs)
    assert worst >= start - 2e-4, (start, worst)
    assert "clearance_breach" in cmds[0].flags
    if gap > 0:
        assert link_distances(panda, qs[-1], [table]).min() >= 0.02 - 5e-4, "recovered"


def test_rows_that_are_met_move_the_real_distance(panda):
    """The elbow lies along the table's edge at 1.8 cm: a command meeting its row (planned
    +7 mm/s at the witness) used to swing the other end of the capsule in, and the real
    distance stayed at 1.8 cm with the status ``ok``. With a row at each end of the
    capsule it leaves the safety distance within a second and stays out."""
    q0, table = forearm_under_table(panda, 0.003)
    ctrl = swqp.Controller(panda, mode="raw")
    goal = table.center + np.array([-0.1, 0.0, 0.3])
    qs, cmds = rollout(ctrl, q0, goal, [table], 300)
    distances = np.array([link_distances(panda, q, [table]).min() for q in qs])
    assert distances[150:].min() >= 0.02 - 5e-4
    # while below the clearance, the status says so
    for d, cmd in zip(distances[:-1], cmds[1:], strict=True):
        if d < 0.02 - 1e-3:
            assert "clearance_breach" in cmd.flags


@pytest.mark.parametrize("mode", ["raw", "starworld"])
def test_under_the_table_in_mujoco_no_link_goes_deeper(mode):
    panda = swqp.Panda()
    q0, table = forearm_under_table(panda, 0.003)
    start = link_distances(panda, q0, [table]).min()
    goal = table.center + np.array([-0.1, 0.0, 0.3])
    scenario = swqp.Scenario(
        name="under_table", description="", start_q=q0, goal=goal, obstacles=[table],
        timeout_s=2.0,
    )  # fmt: skip
    result = swqp.simulate(scenario, mode=mode, viewer="none")
    assert result.min_clearance >= start - 5e-4
    assert result.max_joint_speed_ratio <= 1.05


def test_a_joint_at_its_limit_starts_gently_and_the_status_shows_every_flag(panda):
    """Joint 6 exactly at its limit, the forearm 2.7 mm under a table: the first command
    moves no joint faster than a_max * dt (it was 2.175 rad/s from rest), and the status
    holds the joint-limit recovery next to the distance flags."""
    q0, table = forearm_under_table(panda, 0.0027)
    q0[5] = panda.q_max[5]
    goal = table.center + np.array([-0.1, 0.0, 0.3])
    for dt in (0.01, 0.001):
        ctrl = swqp.Controller(panda, mode="raw")
        cmd = ctrl.step(q0, goal, [table], dt)
        assert np.all(np.abs(cmd.qdot) <= panda.a_max * dt + 1e-12)
        assert "joint_limit_recovery" in cmd.flags and "clearance_breach" in cmd.flags
        assert cmd.status == "+".join(cmd.flags)
        assert cmd.flags == tuple(sorted(cmd.flags, key=swqp.command.SEVERITY.index))
    scenario = swqp.Scenario(
        name="at_limit", description="", start_q=q0, goal=goal, obstacles=[table],
        timeout_s=1.0,
    )  # fmt: skip
    result = swqp.simulate(scenario, mode="raw", viewer="none")
    assert result.max_joint_speed_ratio <= 1.05  # 2.5 before
    assert result.min_clearance >= link_distances(panda, q0, [table]).min() - 5e-4


@pytest.mark.parametrize("past", [0.0, 0.02, 0.05, 1.05e-3])
@pytest.mark.parametrize("dt", [0.01, 0.001])
def test_near_a_joint_limit_the_first_command_is_rate_limited(panda, past, dt):
    """Within 0.05 rad of a limit (or up to 1e-3 rad past it), from rest."""
    q = panda.q_nominal.copy()
    q[3] = panda.q_min[3] + 0.05 - past if past < 1e-3 or past > 2e-3 else panda.q_min[3] - 1e-3
    ctrl = swqp.Controller(panda, mode="raw")
    prev = np.zeros(7)
    for _ in range(20):
        cmd = ctrl.step(q, panda.ee_position() + 0.1, [], dt)
        assert np.all(np.abs(cmd.qdot - prev) <= panda.a_max * dt + 1e-12)
        assert q[3] + cmd.qdot[3] * dt >= min(q[3], panda.q_min[3] + 0.05) - 1e-12
        prev = cmd.qdot
        q = q + cmd.qdot * dt


def test_jerk_limit_is_held_when_configured(panda):
    jerk = 200.0
    ctrl = swqp.Controller(panda, mode="raw", config=swqp.ControllerConfig(jerk_max=jerk))
    q = panda.q_nominal.copy()
    panda.forward(q)
    goal = panda.ee_position() + np.array([0.2, 0.2, -0.1])
    qs, cmds = rollout(ctrl, q, goal, [], 200)
    qdot = np.array([np.zeros(7)] + [c.qdot for c in cmds])
    accel = np.diff(qdot, axis=0) / DT
    assert np.abs(accel).max() <= panda.a_max.max() + 1e-9
    assert np.abs(np.diff(np.vstack([np.zeros(7), accel]), axis=0)).max() <= jerk * DT + 1e-6


# ---------------------------------------------------------- calm when stuck
@pytest.mark.parametrize("mode", ["raw", "starworld"])
@pytest.mark.parametrize("ik", ["qp", "apf"])
@pytest.mark.parametrize("goal", [[1.5, 0.0, 0.5], [5.0, 0.0, 0.5]])
def test_an_unreachable_goal_makes_the_arm_settle(panda, mode, ik, goal):
    """Goal beyond the reach: flagged ``unreachable`` from the first tick; the joint speeds
    fall below 0.05 rad/s within 3 s and stay there (1,175 of 1,500 ticks above 1 rad/s
    before, in raw mode)."""
    ctrl = swqp.Controller(panda, mode=mode, ik=ik)
    obstacles = [swqp.Sphere([0.3, 0.3, 0.3], 0.05)]
    _, cmds = rollout(ctrl, panda.q_nominal.copy(), np.array(goal), obstacles, 500)
    speeds = np.array([np.abs(c.qdot).max() for c in cmds])
    assert all("unreachable" in c.flags for c in cmds)
    assert speeds[300:].max() <= 0.05
    assert speeds.max() <= 1.0


def test_a_goal_inside_an_obstacle_is_unreachable_and_the_arm_wakes_for_a_new_goal(panda):
    ctrl = swqp.Controller(panda, mode="raw")
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    box = swqp.Box(x + np.array([0.0, 0.3, 0.0]), [0.08, 0.08, 0.08])
    qs, cmds = rollout(ctrl, q, box.center, [box], 300)
    assert all("unreachable" in c.flags for c in cmds)
    assert np.abs(cmds[-1].qdot).max() <= 0.05
    # a reachable goal: it moves again, and gets there
    goal = x + np.array([0.0, -0.2, 0.0])
    qs, cmds = rollout(ctrl, qs[-1], goal, [box], 600)
    assert "unreachable" not in cmds[-1].flags
    assert "goal_reached" in cmds[-1].flags


def test_a_lasting_stagnation_settles_and_a_moved_obstacle_wakes_the_arm(panda):
    """A goal behind a wall the field cannot get around: after ``settle_after_s`` of
    stagnation the arm comes to rest; once the wall moves away it moves again."""
    cfg = swqp.ControllerConfig(stagnation_time_s=1.0, settle_after_s=2.0)
    ctrl = swqp.Controller(panda, mode="raw", config=cfg)
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    goal = x + np.array([0.0, 0.45, 0.0])
    wall = swqp.Box(x + np.array([0.0, 0.22, 0.0]), [0.6, 0.03, 0.6])
    qs, cmds = rollout(ctrl, q, goal, [wall], 800)
    assert "stagnation" in cmds[-1].flags
    assert max(np.abs(c.qdot).max() for c in cmds[-100:]) <= 0.05
    moved = wall.moved_to(wall.center + np.array([0.0, 0.0, 1.5]))
    qs, cmds = rollout(ctrl, qs[-1], goal, [moved], 600)
    assert max(np.abs(c.qdot).max() for c in cmds[:200]) > 0.1, "it moves again"


# ------------------------------------------------------------- strict input
@pytest.mark.parametrize(
    ("make", "match"),
    [
        (lambda: swqp.Sphere([0, 0, 0], True), "real number"),
        (lambda: swqp.Sphere([0, 0, 0], "0.1"), "real number"),
        (lambda: swqp.Sphere([0, 0, 0], 0.1 + 0j), "real number"),
        (lambda: swqp.Sphere([0, 0, 0], 1e3), "at most"),
        (lambda: swqp.Sphere([0, 0, 1e160], 0.1), "within"),
        (lambda: swqp.Sphere([0, 0, 0], 0.1, velocity=[0, 0, 1e160]), "within"),
        (lambda: swqp.Sphere([True, 0, 0], 0.1), "real numbers"),
        (lambda: swqp.Sphere([0.5, 0.0, False], 0.1), "real numbers"),
        (lambda: swqp.Box([0, 0, 0], ["a", 1, 1]), "real numbers"),
        (lambda: swqp.Box([0, 0, 0], [0.1, 0.1, 0.1], rotation=np.eye(3) * 1j), "real numbers"),
        (lambda: swqp.Cylinder([0, 0, 0], 0.1, False), "real number"),
    ],
)
def test_obstacles_take_real_numbers_only(make, match):
    with pytest.raises(InvalidObstacleError, match=match):
        make()


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"dt": "0.01"}, "dt"),
        ({"dt": True}, "dt"),
        ({"dt": 2.0}, "dt"),
        ({"q": np.zeros(7, dtype=complex)}, "q"),
        ({"q": [True] * 7}, "q"),
        ({"goal": [0.4, 0.0, 1e9]}, "goal"),
        ({"goal": "0.4 0 0.4"}, "goal"),
        ({"obstacles": "sphere"}, "obstacles"),
        ({"ee_velocity": [0.0, 0.0, 1e6]}, "ee_velocity"),
        ({"qdot_measured": [np.nan] * 7}, "qdot_measured"),
        ({"qdot_measured": [0.0] * 6}, "qdot_measured"),
    ],
)
def test_step_refuses_loose_types_and_magnitudes(panda, kwargs, match):
    ctrl = swqp.Controller(panda, mode="raw")
    args = {"q": panda.q_nominal.copy(), "goal": [0.4, 0.0, 0.4], "obstacles": [], "dt": DT}
    args.update(kwargs)
    with pytest.raises(InvalidInputError, match=match):
        ctrl.step(**args)


def test_an_unexpected_error_in_a_tick_is_answered_with_a_brake(panda, monkeypatch):
    """Nothing but swqp's own exceptions leave step: a fault inside the tick (here a
    numpy error from the modulation) gives a braking command within the rate limit."""
    ctrl = swqp.Controller(panda, mode="raw")
    q = panda.q_nominal.copy()
    panda.forward(q)
    goal = panda.ee_position() + np.array([0.0, 0.3, 0.0])
    qs, cmds = rollout(ctrl, q, goal, [], 30)
    previous = cmds[-1].qdot

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("singular")

    monkeypatch.setattr(swqp.controller, "modulate", broken)
    cmd = ctrl.step(qs[-1], goal, [], DT)
    assert cmd.flags == ("internal_error", "solver_failure")
    assert isinstance(ctrl.last_error, np.linalg.LinAlgError)
    assert np.all(np.abs(cmd.qdot - previous) <= panda.a_max * DT + 1e-12)
    assert np.all(np.abs(cmd.qdot) <= np.abs(previous))


def test_the_measured_velocity_starts_the_rate_limit(panda):
    ctrl = swqp.Controller(panda, mode="raw")
    measured = np.full(7, 0.5)
    cmd = ctrl.step(panda.q_nominal.copy(), [0.4, 0.0, 0.4], [], DT, qdot_measured=measured)
    assert np.all(np.abs(cmd.qdot - measured) <= panda.a_max * DT + 1e-12)
    ctrl.reset()
    cmd = ctrl.step(panda.q_nominal.copy(), [0.4, 0.0, 0.4], [], DT)
    assert np.all(np.abs(cmd.qdot) <= panda.a_max * DT + 1e-12), "after reset, from rest"
