"""The paper's execution layer (swqp.ik_apf): DLS IK + null-space APF, per its section
"Franka Kinematics and Control"."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp.errors import InvalidInputError
from swqp.ik_apf import STATUS_DEGENERATE, STATUS_OK, ApfIk, ApfParams

DT = 0.025  # the paper's 40 Hz
MARGIN = 0.1  # the controller's inflation


@pytest.fixture(scope="module")
def panda() -> swqp.Panda:
    return swqp.Panda()


def _ee(robot: swqp.Panda, q: np.ndarray) -> np.ndarray:
    robot.forward(q)
    return robot.ee_position()


def _elbow(robot: swqp.Panda, q: np.ndarray) -> np.ndarray:
    robot.forward(q)
    p0, p1 = robot.capsule_segments()
    i = [c.name for c in robot.capsules].index("panda_link4")
    return 0.5 * (p0[i] + p1[i])


def _clearance(robot: swqp.Panda, q: np.ndarray, obstacle: swqp.Sphere) -> float:
    """Smallest distance from a movable link capsule to the (uninflated) obstacle, m."""
    robot.forward(q)
    p0, p1 = robot.capsule_segments()
    d = np.asarray(obstacle.segment_distance(p0, p1).distance) - robot.capsule_radii
    return float(np.min(d[robot.capsule_movable]))


def _integrate(ik, robot, q, velocity, sets, ticks, check=None):
    """Euler-integrate the command; ``velocity(x)`` gives the EE target."""
    for _ in range(ticks):
        qdot = ik.solve(q, velocity(_ee(robot, q)), sets, DT)
        assert np.all(np.isfinite(qdot))
        assert np.all(np.abs(qdot) <= robot.v_max + 1e-12)
        q = q + qdot * DT
        if check is not None:
            check(q)
    return q


def test_free_space_tracking(panda):
    ik = ApfIk(panda)
    q0 = panda.q_nominal.copy()
    x0 = _ee(panda, q0)
    v = np.array([0.0, 0.1, -0.05])  # m/s, for 1 s
    q = _integrate(ik, panda, q0, lambda x: v, [], ticks=40)
    x = _ee(panda, q)
    assert np.linalg.norm(x - (x0 + v * 40 * DT)) < 3e-3
    # a goal-attractor target converges (the paper's loop without obstacles)
    goal = x0 + np.array([0.1, -0.15, 0.1])

    def attractor(x):
        f = 2.0 * (goal - x)
        speed = np.linalg.norm(f)
        return f if speed <= 0.25 else f * 0.25 / speed

    q = _integrate(ik, panda, q, attractor, [], ticks=120)
    assert np.linalg.norm(_ee(panda, q) - goal) < 5e-3
    assert ik.last_step.status == STATUS_OK
    assert ik.last_step.ik_residual_m < 1e-3


def test_joint_clamping_beyond_reach(panda):
    ik = ApfIk(panda)
    touched = np.zeros(panda.nv, dtype=bool)

    def inside(q):
        assert np.all(q >= panda.q_min - 1e-12)
        assert np.all(q <= panda.q_max + 1e-12)
        touched[:] |= (q <= panda.q_min + 1e-9) | (q >= panda.q_max - 1e-9)

    # 0.25 m/s straight down for 5 s: 1.25 m, through the floor plane and past the
    # reach; the shoulder joint 2 ends on its limit
    v = np.array([0.0, 0.0, -0.25])
    q = _integrate(ik, panda, panda.q_nominal.copy(), lambda x: v, [], 200, inside)
    assert touched.any(), "the test should drive at least one joint onto its limit"
    assert np.all(ik.last_step.q_cmd >= panda.q_min) and np.all(ik.last_step.q_cmd <= panda.q_max)
    assert np.all(ik.last_step.q_ik >= panda.q_min) and np.all(ik.last_step.q_ik <= panda.q_max)
    assert np.all(np.isfinite(q))


def test_apf_pushes_elbow_away_and_keeps_end_effector(panda):
    q0 = panda.q_nominal.copy()
    x0 = _ee(panda, q0)
    direction = np.array([-1.0, 0.0, 1.0]) / np.sqrt(2.0)
    sphere = swqp.Sphere(_elbow(panda, q0) + 0.2 * direction, 0.05)
    sets = [sphere.inflated(MARGIN)]
    hold = lambda x: np.zeros(3)  # noqa: E731

    ik = ApfIk(panda)
    ik.solve(q0, np.zeros(3), sets, DT)
    assert ik.last_step.active_samples > 0
    assert ik.last_step.min_gamma < ApfParams().gamma_threshold
    q_with = _integrate(ik, panda, q0, hold, sets, ticks=80)
    q_without = _integrate(ApfIk(panda), panda, q0, hold, [], ticks=80)

    before = _clearance(panda, q0, sphere)
    assert _clearance(panda, q_without, sphere) == pytest.approx(before, abs=1e-6)
    assert _clearance(panda, q_with, sphere) > before + 0.02
    # the push is in the null space: the end effector stays where it was
    assert np.linalg.norm(_ee(panda, q_with) - x0) < 0.015


def test_null_space_step_is_capped_and_in_the_null_space(panda):
    rng = np.random.default_rng(3)
    cap = ApfParams().max_null_step_rad
    saturated = 0
    for _ in range(25):
        q = rng.uniform(panda.q_min + 0.2, panda.q_max - 0.2)
        panda.forward(q)
        p0, p1 = panda.capsule_segments()
        k = rng.integers(1, len(panda.capsules))
        center = 0.5 * (p0[k] + p1[k]) + rng.normal(scale=0.05, size=3)
        sets = [swqp.Sphere(center, 0.05).inflated(MARGIN)]
        ik = ApfIk(panda)
        for _ in range(5):
            ik.solve(q, rng.normal(scale=0.1, size=3), sets, DT)
            step = ik.last_step
            assert np.linalg.norm(step.dq_ns) <= cap + 1e-12
            assert np.linalg.norm(step.dq_smoothed) <= cap + 1e-12
            panda.forward(q)
            jac = panda.ee_jacobian()[:3]
            assert np.linalg.norm(jac @ step.dq_ns) < 1e-9
        saturated += np.linalg.norm(step.dq_ns) > cap - 1e-9
    assert saturated > 0, "some case must hit the cap for the test to mean anything"


def test_smoothing_is_exponential_with_alpha(panda):
    q0 = panda.q_nominal.copy()
    sphere = swqp.Sphere(_elbow(panda, q0) + np.array([-0.14, 0.0, 0.14]), 0.05)
    sets = [sphere.inflated(MARGIN)]
    alpha = ApfParams().smoothing_alpha
    ik = ApfIk(panda)
    # the same state every tick: a step in the correction at tick 1
    for k in range(1, 31):
        ik.solve(q0, np.zeros(3), sets, DT)
        step = ik.last_step
        assert np.linalg.norm(step.dq_ns) > 1e-4
        np.testing.assert_allclose(
            step.dq_smoothed, (1.0 - (1.0 - alpha) ** k) * step.dq_ns, atol=1e-12
        )
    # the obstacle goes away: the smoothed step decays with (1 - alpha)^k
    held = step.dq_smoothed.copy()
    for k in range(1, 11):
        ik.solve(q0, np.zeros(3), [], DT)
        assert np.allclose(ik.last_step.dq_ns, 0.0, atol=1e-12)  # q0 is the nominal posture
        np.testing.assert_allclose(ik.last_step.dq_smoothed, (1.0 - alpha) ** k * held, atol=1e-12)
    ik.reset()
    ik.solve(q0, np.zeros(3), [], DT)
    np.testing.assert_allclose(ik.last_step.dq_smoothed, 0.0, atol=1e-12)


def test_no_nan_at_singularity_and_with_obstacle_on_a_sample(panda):
    q = np.zeros(panda.nv)  # arm straight up: the position Jacobian is near singular
    q[3] = panda.q_max[3]  # joint 4 may not be 0; its limit closest to straight
    panda.forward(q)
    p0, p1 = panda.capsule_segments()
    i = [c.name for c in panda.capsules].index("panda_link5")
    on_sample = swqp.Sphere(0.5 * (p0[i] + p1[i]), 0.05)  # Γ = 0 at a link sample
    at_ee = swqp.Sphere(panda.ee_position(), 0.02)
    sets = [on_sample.inflated(MARGIN), at_ee.inflated(MARGIN)]
    ik = ApfIk(panda)
    for v in (np.zeros(3), np.array([0.0, 0.0, 0.25]), np.array([0.25, 0.0, 0.0])):
        qdot = ik.solve(q, v, sets, DT)
        assert np.all(np.isfinite(qdot))
        assert np.all(np.abs(qdot) <= panda.v_max + 1e-12)
        assert ik.last_step.status == STATUS_OK
        assert ik.last_step.min_gamma == pytest.approx(0.0, abs=1e-12)
    qdot = ik.solve(np.zeros(panda.nv), np.array([0.0, 0.0, 0.25]), [], DT)  # q4 = 0 exactly
    assert np.all(np.isfinite(qdot))


class _BrokenSet:
    """A set whose normal overflows: the correction becomes non-finite."""

    reference_point = np.zeros(3)
    velocity = np.zeros(3)

    def gamma(self, points):
        return np.full(len(points), 1.1)

    def normal(self, points):
        return np.full((len(points), 3), 1e308)

    def distance(self, points):
        return np.zeros(len(points))


def test_degenerate_state_falls_back_to_zero_velocity(panda):
    ik = ApfIk(panda)
    q0 = panda.q_nominal.copy()
    ik.solve(q0, np.array([0.1, 0.0, 0.0]), [], DT)
    state = ik.last_step.dq_smoothed.copy()
    qdot = ik.solve(q0, np.zeros(3), [_BrokenSet()], DT)
    np.testing.assert_array_equal(qdot, np.zeros(panda.nv))
    assert ik.last_step.status == STATUS_DEGENERATE
    np.testing.assert_array_equal(ik.last_step.dq_smoothed, state)
    np.testing.assert_allclose(_ee(panda, q0), _ee(panda, panda.q_nominal))
    with pytest.raises(InvalidInputError):
        ik.solve(np.full(panda.nv, np.nan), np.zeros(3), [], DT)
    with pytest.raises(InvalidInputError):
        ik.solve(q0, np.zeros(2), [], DT)
    with pytest.raises(InvalidInputError):
        ik.solve(q0, np.zeros(3), [], 0.0)


def test_solve_leaves_robot_state_at_q(panda):
    ik = ApfIk(panda)
    q = panda.q_nominal + 0.1
    x = _ee(panda, q)
    ik.solve(q, np.array([0.25, 0.0, 0.0]), [], DT)
    np.testing.assert_allclose(panda.ee_position(), x)


def test_params_are_validated():
    with pytest.raises(InvalidInputError):
        ApfParams(gamma_threshold=1.0)
    with pytest.raises(InvalidInputError):
        ApfParams(smoothing_alpha=0.0)
    with pytest.raises(InvalidInputError):
        ApfParams(sample_fractions=(0.5, 1.5))
    with pytest.raises(InvalidInputError):
        ApfParams(max_null_step_rad=-0.07)


def test_accepts_star_world_proxies(panda):
    from swqp.starworld import StarWorld  # noqa: PLC0415

    q0 = panda.q_nominal.copy()
    x0 = _ee(panda, q0)
    elbow = _elbow(panda, q0)
    spheres = [
        swqp.Sphere(elbow + np.array([-0.15, 0.0, 0.15]), 0.05),
        swqp.Sphere(elbow + np.array([-0.15, 0.15, 0.15]), 0.05),
    ]
    world = StarWorld.build(spheres, robot=x0, goal=x0, margin=MARGIN)
    assert len(world.proxies) == 1  # the two inflated spheres overlap: one proxy
    ik = ApfIk(panda)
    ik.solve(q0, np.zeros(3), world.proxies, DT)
    first = ik.last_step.min_gamma
    q = _integrate(ik, panda, q0, lambda x: np.zeros(3), world.proxies, ticks=80)
    assert ik.last_step.min_gamma > first + 0.1
    assert np.linalg.norm(_ee(panda, q) - x0) < 0.015
