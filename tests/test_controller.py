"""The whole-body QP controller on the Panda: hard constraints hold, targets are tracked."""

from __future__ import annotations

import numpy as np
import pytest

import swqp
from swqp import Controller, ControllerConfig, Sphere
from swqp.errors import InvalidInputError, InvalidObstacleError
from swqp.qp import make_backend, solve
from swqp.stagnation import Stagnation

DT = 0.01


@pytest.fixture(scope="module")
def panda():
    return swqp.Panda()


def clearance(robot, q, obstacles) -> float:
    """Min signed distance between the robot's capsules and the given obstacles, m."""
    robot.forward(q)
    p0, p1 = robot.capsule_segments()
    best = np.inf
    for obstacle in obstacles:
        d = obstacle.segment_distance(p0, p1).distance - robot.capsule_radii
        best = min(best, float(d.min()))
    return best


def test_random_states_meet_every_constraint(panda):
    rng = np.random.default_rng(0)
    cfg = ControllerConfig()
    for _ in range(25):
        ctrl = Controller(panda, mode="raw", config=cfg)
        q = rng.uniform(panda.q_min + 0.1, panda.q_max - 0.1)
        panda.forward(q)
        x = panda.ee_position()
        obstacles = [
            Sphere(x + rng.uniform(-0.4, 0.4, 3), rng.uniform(0.03, 0.12), rng.normal(0, 0.1, 3))
            for _ in range(4)
        ]
        goal = x + rng.uniform(-0.3, 0.3, 3)
        prev = np.zeros(7)
        for _ in range(3):
            cmd = ctrl.step(q, goal, obstacles, DT)
            assert np.all(np.isfinite(cmd.qdot))
            assert np.all(np.abs(cmd.qdot) <= panda.v_max + 1e-9)
            q_next = q + cmd.qdot * DT
            assert np.all(q_next >= panda.q_min) and np.all(q_next <= panda.q_max)
            assert np.all(np.abs(cmd.qdot - prev) <= panda.a_max * DT + 1e-9)
            if "solver_failure" not in cmd.flags:
                box, rows = ctrl.last_problem.residuals(cmd.qdot, cmd.slack)
                assert box <= 1e-9 and rows <= cfg.constraint_tolerance
            prev = cmd.qdot
            q = q_next


def _drive(panda, ctrl, q, velocity, obstacles_at, steps):
    """Integrate the command kinematically; return the trajectory of clearances and q."""
    clear, qs = [], []
    for k in range(steps):
        obstacles = obstacles_at(k * DT)
        cmd = ctrl.step(q, np.zeros(3) + 9.0, obstacles, DT, ee_velocity=velocity)
        q = q + cmd.qdot * DT
        clear.append(clearance(panda, q, obstacles))
        qs.append(q)
    return np.array(clear), np.array(qs), cmd


def test_link_driven_into_a_sphere_stops_outside_the_safety_distance(panda):
    cfg = ControllerConfig()
    ctrl = Controller(panda, mode="raw", config=cfg)
    q0 = panda.q_nominal.copy()
    panda.forward(q0)
    x = panda.ee_position()
    sphere = Sphere(x + np.array([0.0, 0.35, 0.0]), 0.08)
    clear, _, cmd = _drive(panda, ctrl, q0, np.array([0.0, 0.3, 0.0]), lambda t: [sphere], 300)
    # the hard constraint is on the inflated obstacle: link_clearance from the real one
    assert clear.min() >= cfg.link_clearance_m - 2e-3
    assert clear[0] > clear.min() + 0.05, "the arm did move toward the sphere"
    # straight on, the hand would have passed through the sphere's centre
    panda.forward(q0)
    p0, p1 = panda.capsule_segments()
    assert (sphere.segment_distance(p0, p1).distance - panda.capsule_radii).min() > 0.05


def test_approaching_sphere_pushes_the_arm_away(panda):
    cfg = ControllerConfig()
    ctrl = Controller(panda, mode="raw", config=cfg)
    q0 = panda.q_nominal.copy()
    panda.forward(q0)
    x = panda.ee_position()
    v = np.array([0.0, -0.1, 0.0])
    start = x + np.array([0.0, 0.45, 0.0])
    clear, _, _ = _drive(
        panda, ctrl, q0, np.zeros(3), lambda t: [Sphere(start + v * t, 0.08, v)], 250
    )
    assert clear.min() >= cfg.link_clearance_m - 2e-3


@pytest.mark.parametrize("speed", [0.1, 0.3])
def test_between_rebuilds_the_links_keep_clear_of_moving_obstacles(panda, speed):
    """reshape_rate_hz = 5 at 100 Hz: 19 of every 20 ticks reuse the last build's
    proxies. An approaching sphere (new objects every tick, as from a perception stack)
    leaves its old proxy; the link rows follow the sphere, so the clearance holds, and
    on the ticks without a rebuild they are those of link_constraints="obstacles"."""
    cfg = ControllerConfig(reshape_rate_hz=5.0)
    ctrl = Controller(panda, mode="starworld", config=cfg)
    on_members = Controller(panda, mode="starworld", config=ControllerConfig(
        link_constraints="obstacles"))  # fmt: skip
    q = panda.q_nominal.copy()
    panda.forward(q)
    v = np.array([0.0, -speed, 0.0])
    start = panda.ee_position() + np.array([0.0, 0.45, 0.0])
    clear, stale = [], 0
    for k in range(200):
        obstacles = [Sphere(start + v * (k * DT), 0.08, v)]
        cmd = ctrl.step(q, np.zeros(3) + 9.0, obstacles, DT, ee_velocity=np.zeros(3))
        if k % 20 and cmd.active_pairs:
            ref = on_members.step(q, np.zeros(3) + 9.0, obstacles, DT, ee_velocity=np.zeros(3))
            assert cmd.min_distance == pytest.approx(ref.min_distance, abs=1e-12), k
            assert cmd.active_pairs == ref.active_pairs, k
            stale += 1
        q = q + cmd.qdot * DT
        clear.append(clearance(panda, q, obstacles))
    assert stale > 20, "the sphere came near the arm between rebuilds"
    assert min(clear) >= cfg.link_clearance_m - 2e-3


def test_joint_limits_are_never_crossed(panda):
    ctrl = Controller(panda, mode="raw")
    q0 = panda.q_nominal.copy()
    _, qs, _ = _drive(panda, ctrl, q0, np.array([0.6, 0.0, -0.3]), lambda t: [], 500)
    assert np.all(qs >= panda.q_min) and np.all(qs <= panda.q_max)
    margin = ctrl.config.joint_margin_rad
    assert np.all(qs >= panda.q_min + margin - 1e-6) and np.all(qs <= panda.q_max - margin + 1e-6)


def test_free_space_velocity_is_tracked(panda):
    ctrl = Controller(panda, mode="raw")
    q = panda.q_nominal.copy()
    v = np.array([0.05, 0.1, -0.05])
    for _ in range(50):  # past the acceleration ramp
        cmd = ctrl.step(q, np.zeros(3), [], DT, ee_velocity=v)
        q = q + cmd.qdot * DT
    panda.forward(q)
    achieved = panda.ee_jacobian()[:3] @ cmd.qdot
    assert np.linalg.norm(achieved - v) < 0.01 * np.linalg.norm(v)


@pytest.mark.parametrize(
    ("q", "goal", "dt", "match"),
    [
        (np.full(7, np.nan), np.zeros(3), DT, "q contains NaN"),
        (np.zeros(6), np.zeros(3), DT, "q must have length 7"),
        (np.array([3.5, 0, 0, -1.5, 0, 1.5, 0]), np.zeros(3), DT, "outside the joint limits"),
        (None, np.array([0.5, np.inf, 0.3]), DT, "goal contains NaN or inf"),
        (None, np.zeros(2), DT, "goal must have length 3"),
        (None, np.zeros(3), 0.0, "dt must be"),
    ],
)
def test_bad_input_is_a_clear_error(panda, q, goal, dt, match):
    ctrl = Controller(panda, mode="raw")
    q = panda.q_nominal if q is None else q
    with pytest.raises(InvalidInputError, match=match):
        ctrl.step(q, goal, [], dt)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("margin_m", "0.1"),
        ("margin_m", True),
        ("margin_m", -0.1),
        ("damper_gain", 0.0),
        ("jerk_max", "a"),
        ("jerk_max", -1.0),
        ("settle_after_s", -1.0),
        ("stagnation_recovery", 1),
        ("solver", 3),
        ("link_constraints", "links"),
    ],
)
def test_bad_config_is_a_clear_error(field, value):
    with pytest.raises(swqp.InvalidInputError, match=field):
        ControllerConfig(**{field: value})


def test_bad_obstacles_are_clear_errors(panda):
    ctrl = Controller(panda, mode="raw")
    with pytest.raises(InvalidObstacleError, match="radius"):
        Sphere([0.5, 0.0, 0.5], -0.1)
    with pytest.raises(InvalidInputError, match="3-D"):
        ctrl.step(panda.q_nominal, np.zeros(3), [Sphere([0.5, 0.0], 0.1)], DT)
    with pytest.raises(InvalidInputError, match="not an swqp obstacle"):
        ctrl.step(panda.q_nominal, np.zeros(3), [(0.5, 0.0, 0.5)], DT)
    with pytest.raises(InvalidInputError, match="mode"):
        Controller(panda, mode="fancy")


@pytest.mark.parametrize("solver", ["daqp", "proxqp"])
def test_other_backends_solve_the_same_problems(panda, solver):
    rng = np.random.default_rng(5)
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    obstacles = [Sphere(x + rng.uniform(-0.3, 0.3, 3), 0.07) for _ in range(5)]
    goal = x + np.array([0.1, 0.25, -0.1])
    ref = Controller(panda, mode="raw")
    backend = make_backend(solver)
    solved = 0
    for _ in range(20):
        a = ref.step(q, goal, obstacles, DT)
        b = solve(ref.last_problem, backend)
        if b.ok:
            solved += 1
            box, rows = ref.last_problem.residuals(b.qdot, b.slack)
            assert box <= 1e-6 and rows <= 1e-4
            assert np.allclose(a.qdot, b.qdot, atol=1e-3)
        q = q + a.qdot * DT
    # daqp is an exact active-set method; proxqp may stop early at tight tolerances
    assert solved == 20 if solver == "daqp" else solved >= 15
    # and the controller runs on the back-end chosen by name
    cmd = Controller(panda, mode="raw", config=ControllerConfig(solver=solver)).step(
        panda.q_nominal, goal, obstacles, DT
    )
    assert np.all(np.isfinite(cmd.qdot))


def test_osqp_backend_solves_the_controllers_problems_as_daqp_does(panda):
    """``solver="osqp"`` (a persistent OSQP workspace, ADMM to 1e-6) gives DAQP's answers
    on the problems of a closed-loop motion. On a relaxed problem (an exact penalty,
    which ADMM converges on slowly) it gives DAQP's answer or reports a failure, never a
    different answer; a controller on it sends only commands inside the joint box."""
    rng = np.random.default_rng(8)
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    obstacles = [Sphere(x + rng.uniform(-0.3, 0.3, 3), 0.07) for _ in range(6)]
    goal = x + np.array([0.1, 0.3, -0.15])
    default = Controller(panda, mode="starworld")
    osqp = make_backend("osqp")
    daqp = make_backend("daqp")
    seen = {"optimal": 0, "relaxed": 0}
    for _ in range(30):
        cmd = default.step(q, goal, obstacles, DT)
        a = solve(default.last_problem, daqp)
        b = solve(default.last_problem, osqp)
        if a.status == "optimal":
            seen["optimal"] += 1
            assert b.status == "optimal"
            np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-4)
        else:
            seen["relaxed"] += 1
            assert b.status == a.status or not b.ok
            if b.ok:
                np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-4)
        q = q + cmd.qdot * DT
    assert min(seen.values()) > 0, seen
    ctrl = Controller(panda, mode="starworld", config=ControllerConfig(solver="osqp"))
    q = panda.q_nominal.copy()
    for _ in range(30):
        cmd = ctrl.step(q, goal, obstacles, DT)
        box = ctrl.last_problem.box
        assert np.all(cmd.qdot >= box.lower - 1e-9) and np.all(cmd.qdot <= box.upper + 1e-9)
        q = q + cmd.qdot * DT


def test_reset_starts_the_qp_as_a_fresh_controller_does(panda):
    """After reset, the QP does not start from the last motion's answer: the next motion's
    commands are a fresh controller's, bit for bit."""
    rng = np.random.default_rng(9)

    def motion(ctrl, seed_q, goal, obstacles, ticks):
        q, out = seed_q.copy(), []
        for _ in range(ticks):
            cmd = ctrl.step(q, goal, obstacles, DT)
            out.append(cmd.qdot)
            q = q + cmd.qdot * DT
        return np.array(out)

    used = Controller(panda, mode="starworld")
    for trial in range(4):
        q0 = rng.uniform(panda.q_min + 0.4, panda.q_max - 0.4)
        panda.forward(q0)
        x = panda.ee_position()
        obstacles = [Sphere(x + rng.uniform(-0.3, 0.3, 3), 0.06) for _ in range(5)]
        goal = x + rng.uniform(-0.2, 0.2, 3)
        used.reset()
        again = motion(used, q0, goal, obstacles, 8)
        fresh = motion(Controller(panda, mode="starworld"), q0, goal, obstacles, 8)
        assert np.array_equal(again, fresh), trial


def test_a_failing_solver_gives_a_braking_command(panda, monkeypatch):
    """When the back-end fails, the command brakes toward rest within the rate limit and
    the joint box, and the status says so."""
    ctrl = Controller(panda, mode="raw")
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    obstacles = [Sphere(x + np.array([0.0, 0.2, 0.0]), 0.1)]
    goal = x + np.array([0.0, 0.4, 0.0])
    for _ in range(20):  # get moving
        previous = ctrl.step(q, goal, obstacles, DT).qdot
        q = q + previous * DT
    assert np.abs(previous).max() > 0.05
    monkeypatch.setattr(ctrl._backend, "solve_qp", lambda *args: (None, "failed: test"))
    for _ in range(30):
        cmd = ctrl.step(q, goal, obstacles, DT)
        assert cmd.flags[0] == "solver_failure"
        assert np.all(np.isfinite(cmd.qdot))
        assert np.all(np.abs(cmd.qdot - previous) <= panda.a_max * DT + 1e-12)
        assert np.all(np.abs(cmd.qdot) <= np.abs(previous) + 1e-12), "it brakes"
        previous = cmd.qdot
        q = q + cmd.qdot * DT
    assert np.abs(previous).max() < 1e-12, "at rest after braking"


def test_batched_distance_rows_match_point_jacobians(panda):
    """The batched n^T J rows equal the per-point Jacobian rows, and finite differences."""
    from swqp.qp import distance_rows, pair_distances

    class PointOnly:  # hides capsule_jacobians: forces the per-point path
        def __init__(self, robot):
            self._robot = robot
            self.nv = robot.nv

        def point_jacobian(self, i, p):
            return self._robot.point_jacobian(i, p)

    rng = np.random.default_rng(7)
    for _ in range(10):
        q = rng.uniform(panda.q_min + 0.2, panda.q_max - 0.2)
        panda.forward(q)
        x = panda.ee_position()
        spheres = [
            Sphere(x + rng.uniform(-0.4, 0.4, 3), 0.15, rng.normal(0, 0.1, 3)) for _ in range(5)
        ]
        sets = [swqp.Proxy.exact(i, o, 0.0, 0.0, np.zeros((4, 3))) for i, o in enumerate(spheres)]
        segments = panda.capsule_segments()
        pairs = pair_distances(segments, panda.capsule_radii, panda.capsule_movable, sets, 0.1)
        fast = distance_rows(panda, segments, pairs, sets, -0.08, 0.15, 0.5, DT)
        slow = distance_rows(PointOnly(panda), segments, pairs, sets, -0.08, 0.15, 0.5, DT)
        assert np.allclose(fast.matrix, slow.matrix, atol=1e-12)
        assert np.allclose(fast.rhs, slow.rhs)
        # rows are distance rates: check against a finite difference of the distance
        dq = rng.normal(size=7) * 1e-6
        panda.forward(q + dq)
        moved = pair_distances(
            panda.capsule_segments(), panda.capsule_radii, panda.capsule_movable, sets, 1.0
        )
        for k in range(len(pairs)):
            same = np.flatnonzero(
                (moved.capsule == pairs.capsule[k]) & (moved.obstacle == pairs.obstacle[k])
            )
            rate = (moved.distance[same[0]] - pairs.distance[k]) / 1.0
            assert abs(rate - fast.matrix[k] @ dq) < 1e-9


def _kernel_signatures():
    """Number of compiled signatures of the numba kernels of swqp, by module and name."""
    from swqp._compile import kernel_modules

    return {
        (m.__name__, name): len(f.signatures)
        for m in kernel_modules()
        for name, f in vars(m).items()
        if hasattr(f, "signatures")
    }


def test_read_only_or_strided_inputs_compile_nothing_in_the_tick(panda):
    """A read-only q or goal (``np.frombuffer``, a ROS message) or a strided one (a
    column of a log) is taken as a copy: the compiled kernels were loaded for
    C-ordered writable arrays, and another layout would compile them again, for
    seconds, inside the tick. The commands are the same as with plain arrays."""
    goal = np.array([0.45, 0.25, 0.45])
    obstacles = [Sphere([0.45, 0.0, 0.45], 0.08), Sphere([0.5, 0.08, 0.45], 0.08)]
    q = panda.q_nominal.copy()
    read_only_q = np.frombuffer(q.tobytes())
    read_only_goal = np.frombuffer(goal.tobytes())
    column = np.zeros((7, 2))
    column[:, 1] = q
    velocity = np.zeros((3, 2))
    velocity[:, 0] = [0.05, 0.0, 0.0]
    for mode in ("raw", "starworld"):
        plain = Controller(panda, mode=mode)
        odd = Controller(panda, mode=mode)
        plain.step(q, goal, obstacles, 0.01)
        plain.step(q, goal, obstacles, 0.01, ee_velocity=velocity[:, 0].copy())
        plain.reset()
        before = _kernel_signatures()
        for q_in, goal_in in ((read_only_q, read_only_goal), (column[:, 1], goal)):
            want = plain.step(q, goal, obstacles, 0.01)
            got = odd.step(q_in, goal_in, obstacles, 0.01)
            assert np.array_equal(got.qdot, want.qdot)
        want = plain.step(q, goal, obstacles, 0.01, ee_velocity=velocity[:, 0].copy())
        got = odd.step(q, goal, obstacles, 0.01, ee_velocity=velocity[:, 0])
        assert np.array_equal(got.qdot, want.qdot)
        assert _kernel_signatures() == before


class _OddArrays:
    """A Panda whose model hands out read-only and Fortran-ordered arrays (as Eigen
    views or frozen constants would), everything else delegated."""

    def __init__(self, panda):
        self._panda = panda

    def __getattr__(self, name):
        value = getattr(self._panda, name)
        if name in ("q_min", "q_max", "v_max", "a_max", "q_nominal"):
            frozen = value.copy()
            frozen.setflags(write=False)
            return frozen
        return value

    def ee_position(self):
        return np.frombuffer(self._panda.ee_position().tobytes())

    def ee_rotation(self):
        return np.asfortranarray(self._panda.ee_rotation())

    def ee_jacobian(self):
        return np.asfortranarray(self._panda.ee_jacobian())

    def capsule_segments(self):
        p0, p1 = self._panda.capsule_segments()
        return np.asfortranarray(p0), np.asfortranarray(p1)

    def capsule_jacobians(self, capsules):
        return tuple(np.asfortranarray(a) for a in self._panda.capsule_jacobians(capsules))


def test_a_model_with_read_only_or_fortran_arrays_compiles_nothing(panda):
    """A robot model may hand out read-only or Fortran-ordered arrays; the controller
    passes them to its compiled kernels as C-ordered copies, so nothing compiles in the
    tick, and the commands are those of the plain model."""
    goal = np.array([0.45, 0.25, 0.45])
    obstacles = [Sphere([0.45, 0.0, 0.45], 0.08), Sphere([0.5, 0.08, 0.45], 0.08)]
    for mode in ("raw", "starworld"):
        plain = Controller(panda, mode=mode)
        plain.step(panda.q_nominal.copy(), goal, obstacles, 0.01)
        plain.reset()
        odd = Controller(_OddArrays(swqp.Panda()), mode=mode)
        before = _kernel_signatures()
        q = panda.q_nominal.copy()
        for _ in range(5):
            want = plain.step(q, goal, obstacles, 0.01)
            got = odd.step(q, goal, obstacles, 0.01)
            np.testing.assert_allclose(got.qdot, want.qdot, rtol=0.0, atol=1e-12)
            assert want.active_pairs > 0
            q = q + want.qdot * 0.01
        assert _kernel_signatures() == before


def _rotation(axis, angle):
    """Rodrigues: the rotation by ``angle`` about the unit ``axis``."""
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(angle) * k + (1 - np.cos(angle)) * (k @ k)


def _numba_blas_is_numpys() -> bool:
    """Whether numba's BLAS (scipy's) gives numpy's bits for the objective's products.

    They are two builds of OpenBLAS; where they agree (as here), the compiled objective
    is bit for bit the numpy one, elsewhere it may differ at rounding level."""
    from numba import njit

    @njit(cache=False)
    def products(a, n, m, v, w):
        return a.T @ a, a @ a.T, a.T @ v, n.T @ (w @ m), n @ (w @ m)

    rng = np.random.default_rng(5)
    a, n, m = rng.normal(size=(3, 7)), rng.normal(size=(7, 7)), rng.normal(size=(4, 7))
    v, w = rng.normal(size=3), rng.normal(size=4)
    expected = (a.T @ a, a @ a.T, a.T @ v, n.T @ (w @ m), n @ (w @ m))
    got = products(a, n, m, v, w)
    return all(np.array_equal(x, y) for x, y in zip(got, expected, strict=True))


def test_objective_tracks_the_target_and_keeps_the_posture_in_the_null_space(panda):
    """The objective's unconstrained minimiser moves the tool at v_des (up to the small
    damping), whatever the posture weight: the posture acts in the null space only."""
    from swqp.qp import (
        Damping,
        EndEffectorVelocity,
        Kinematics,
        NullSpacePosture,
        total_objective,
    )

    rng = np.random.default_rng(2)
    for _ in range(10):
        q = rng.uniform(panda.q_min + 0.3, panda.q_max - 0.3)
        panda.forward(q)
        kin = Kinematics.of(q, panda.ee_jacobian(), panda.ee_rotation())
        v = rng.normal(size=3) * 0.1
        for posture in (0.0, 0.1, 1.0):
            tasks = (
                EndEffectorVelocity(v, 1.0),
                NullSpacePosture(panda.q_nominal, posture, 1.0),
                Damping(1e-9),
            )
            objective = total_objective(kin, tasks)
            qdot = np.linalg.solve(objective.H, -objective.c)
            # the projector is damped (1e-6 m^2): a heavy posture leaks ~1e-6 m/s
            np.testing.assert_allclose(kin.jacobian[:3] @ qdot, v, atol=1e-5)


def test_urdf_robot_through_pinocchio_gives_the_same_commands(panda):
    """The controller is robot-agnostic: Pinocchio's URDF Panda matches the MJCF one."""
    urdf = swqp.UrdfRobot.panda_from_example_robot_data()
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    obstacles = [Sphere(x + np.array([0.05, 0.2, 0.0]), 0.06)]
    goal = x + np.array([0.0, 0.35, 0.0])
    a = Controller(panda, mode="raw")
    b = Controller(urdf, mode="raw")
    for _ in range(30):
        ca = a.step(q, goal, obstacles, DT)
        cb = b.step(q, goal, obstacles, DT)
        assert ca.active_pairs == cb.active_pairs
        assert np.allclose(ca.qdot, cb.qdot, atol=1e-5)
        q = q + ca.qdot * DT


def test_stagnation_is_reported_when_no_progress_is_possible(panda):
    """A goal behind a sphere that encloses it cannot be reached: the status says so."""
    cfg = ControllerConfig(stagnation_time_s=1.0)
    ctrl = Controller(panda, mode="raw", config=cfg)
    q = panda.q_nominal.copy()
    panda.forward(q)
    x = panda.ee_position()
    goal = x + np.array([0.0, 0.3, 0.0])
    cage = [Sphere(goal, 0.12)]  # the goal is inside the obstacle
    flags = []
    for _ in range(300):
        cmd = ctrl.step(q, goal, cage, DT)
        flags.append(cmd.flags)
        q = q + cmd.qdot * DT
    assert all("unreachable" in f for f in flags), "the goal is inside an obstacle"
    assert any("stagnation" in f for f in flags[-50:])
    assert not any("stagnation" in f for f in flags[:50]), "not while it still moves"


def test_stagnation_window_maximum_matches_a_scan_of_the_window():
    """The monotonic queue gives the decision of a scan over every sample of the window."""
    rng = np.random.default_rng(3)
    window, progress, dt = 0.5, 0.01, 0.01
    detector = Stagnation(window, progress)
    clock, samples = 0.0, []
    # noisy approach with plateaus and setbacks
    distance = 1.0 + np.cumsum(
        rng.choice([-0.004, 0.0, 0.003], size=600) + rng.normal(0, 1e-3, 600)
    )
    decisions = []
    for d in distance.tolist():
        clock += dt
        samples.append((clock, d))
        kept = [v for t, v in samples if clock - t <= window]
        expected = clock >= window and max(kept) - d < progress
        decisions.append(expected)
        assert detector.update(d, dt) == expected
    assert any(decisions) and not all(decisions)


def test_starworld_mode_bounds_the_field_by_the_reachable_workspace(panda):
    ctrl = Controller(panda, mode="starworld")
    raw = Controller(panda, mode="raw")
    q = np.array([0.0, 0.9, 0.0, -0.6, 0.0, 1.5, 0.785])  # stretched: EE 0.76 m from the shoulder
    panda.forward(q)
    x = panda.ee_position()
    far = x + np.array([0.5, 0.0, 0.0])  # out of reach
    outward = (x - panda.workspace_center) / np.linalg.norm(x - panda.workspace_center)
    bounded = ctrl.step(q, far, [], DT).ee_velocity
    free = raw.step(q, far, [], DT).ee_velocity
    assert np.all(np.isfinite(bounded))
    # near the boundary the field no longer drives the end-effector straight out
    assert bounded @ outward < 0.5 * (free @ outward)


def test_the_grown_sets_are_reused_only_for_the_same_obstacle_objects(panda):
    ctrl = Controller(panda, mode="raw")
    q = panda.q_nominal.copy()
    goal = np.array([0.5, 0.0, 0.5])
    still = Sphere([0.5, 0.3, 0.5], 0.05)
    first = ctrl.step(q, goal, [still], DT).obstacles
    again = ctrl.step(q, goal, [still], DT).obstacles
    assert again[0] is first[0]  # same object: its grown set is reused
    moved = still.moved_to(np.array([0.5, 0.35, 0.5]))
    after = ctrl.step(q, goal, [moved], DT).obstacles[0]
    assert after is not first[0] and after.obstacle is moved
    assert after.margin == ctrl.config.margin_m
    ctrl.reset()
    assert ctrl.step(q, goal, [still], DT).obstacles[0] is not first[0]
