"""The control step's fast paths agree with the reference computations they replace.

* :func:`swqp.modulation.modulate` runs on compiled kernels
  (:mod:`swqp._modulation_kernels`); with them switched off (``_COMPILED = False``) the
  numpy path must give the same command (to the last bits that BLAS may round
  differently).
* :meth:`Proxy.segment_distance` (the compiled kernel, and its numpy reference) must
  be the exact minimum over the segment of the piecewise-linear face envelope, found
  here by brute force over all face pairs.
* :meth:`Panda.capsule_jacobians` (preallocated per-body buffers) must match
  MuJoCo's point Jacobians, and hand out new arrays.
* :class:`OsqpWorkspace` (rows of a longer previous problem reset lazily) must solve
  each problem as a fresh workspace does.
* :func:`distance_rows` skips the obstacle-velocity term only for static sets.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_starworld_scenes import random_scene

import swqp
import swqp.modulation as modulation
from swqp.modulation import ModulationParams, WorkspaceBoundary, modulate
from swqp.qp import DistanceRows, JointBox, Objective, QpProblem, make_backend, solve
from swqp.qp.distance import distance_rows, pair_distances
from swqp.starworld import StarWorld
from swqp.starworld.hull import HullPack

SETTINGS = settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


# ------------------------------------------------------------------ modulation
def _modulation_scene(seed: int) -> tuple[np.ndarray, np.ndarray, list, WorkspaceBoundary | None]:
    """1-8 obstacles within their cut-off of x (some moving, some not spheres)."""
    rng = np.random.default_rng(seed)
    x = rng.uniform(-0.5, 0.5, 3)
    goal = x + rng.normal(scale=0.4, size=3)
    obstacles = []
    for _ in range(int(rng.integers(1, 9))):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        r = rng.uniform(0.05, 0.2)
        center = x + u * r * rng.uniform(1.05, 3.0)
        velocity = rng.normal(scale=0.2, size=3) if rng.uniform() < 0.4 else None
        if rng.uniform() < 0.15:  # a flat disc with x above its rim: n.r below its floor
            axes = np.array([r, r, 0.01 * r])
            center = x - np.array([0.9 * r, 0.0, rng.uniform(2.0, 4.0) * axes[2]])
            obstacles.append(swqp.Ellipsoid(center, axes, velocity=velocity))
        elif rng.uniform() < 0.3:  # not a sphere: a normal that is not the reference direction
            obstacles.append(
                swqp.Ellipsoid(center, r * rng.uniform(0.6, 1.0, 3), velocity=velocity)
            )
        else:
            obstacles.append(swqp.Sphere(center, r, velocity=velocity))
    boundary = None
    if rng.uniform() < 0.5:  # x in the outer part of the ball, where the boundary acts
        boundary = WorkspaceBoundary(x + rng.normal(scale=0.1, size=3), radius=0.5)
    return x, goal, obstacles, boundary


@SETTINGS
@given(
    seed=st.integers(0, 2**31 - 1),
    combination=st.sampled_from(["directional", "matrix"]),
    tail_effect=st.booleans(),
    reactivity=st.sampled_from([1.0, 2.0]),
    weight_power=st.sampled_from([2.0, 3.0]),
)
def test_few_set_modulation_matches_the_array_maths(
    seed: int,
    combination: str,
    tail_effect: bool,
    reactivity: float,
    weight_power: float,
) -> None:
    x, goal, obstacles, boundary = _modulation_scene(seed)
    params = ModulationParams(
        combination=combination,
        tail_effect=tail_effect,
        reactivity=reactivity,
        weight_power=weight_power,
    )
    fast = modulate(x, goal, obstacles, params, boundary=boundary)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(modulation, "_COMPILED", False)  # every call takes the array path
        reference = modulate(x, goal, obstacles, params, boundary=boundary)
    assert fast.is_modulated
    np.testing.assert_allclose(fast.velocity, reference.velocity, rtol=0.0, atol=1e-13)
    np.testing.assert_allclose(fast.weights, reference.weights, rtol=0.0, atol=1e-13)
    assert fast.nominal_weight == pytest.approx(reference.nominal_weight, abs=1e-13)
    assert fast.boundary_weight == pytest.approx(reference.boundary_weight, abs=1e-13)


# ------------------------------------------------------------ segment distance
def _envelope_minimum(alpha: np.ndarray, beta: np.ndarray) -> float:
    """min over t in [0, 1] of max_j (alpha_j + beta_j t), exactly (any two lines).

    A 1-D LP's optimum is fixed by at most two constraints, so it is the largest,
    over all pairs of lines, of the minimum over [0, 1] of the pair's maximum, which
    is attained at 0, at 1 or where the two lines cross.
    """
    ai, aj = alpha[:, None], alpha[None, :]
    bi, bj = beta[:, None], beta[None, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        cross = np.clip(np.nan_to_num((aj - ai) / (bi - bj), nan=0.0), 0.0, 1.0)
    best = np.full(cross.shape, np.inf)
    for t in (np.zeros_like(cross), np.ones_like(cross), cross):
        best = np.minimum(best, np.maximum(ai + bi * t, aj + bj * t))
    return float(best.max())


def _kink_gradient(faces: np.ndarray, slopes: np.ndarray, n: np.ndarray) -> np.ndarray | None:
    """The gradient ``g = mu a_i + (1 - mu) a_j`` of two active faces with opposite
    slopes (``mu`` cancelling them) whose direction is the unit normal ``n``; None
    when ``n`` is an active face of a pair whose ``g`` is shorter than
    KINK_MIN_NORM (the kernel's fallback). Fails the test when neither."""
    from swqp._kernels import KINK_MIN_NORM  # noqa: PLC0415

    short = False
    for i in np.flatnonzero(slopes < 0.0):
        for j in np.flatnonzero(slopes >= 0.0):
            mu = slopes[j] / (slopes[j] - slopes[i])
            g = mu * faces[i] + (1.0 - mu) * faces[j]
            norm = float(np.sqrt(g @ g))
            if norm >= KINK_MIN_NORM and np.abs(g / norm - n).max() <= 1e-9:
                return g
            short |= norm < KINK_MIN_NORM
    assert short and np.abs(faces - n).sum(axis=1).min() <= 1e-12, "no kink gives n"
    return None


@pytest.mark.parametrize("compiled", [True, False], ids=["kernel", "numpy"])
@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1))
def test_proxy_segment_distance_is_the_envelope_minimum(
    dim: int, compiled: bool, seed: int
) -> None:
    """Both implementations (the compiled kernel and the numpy reference). The normal
    is the direction of the bound's gradient for a motion of the witness point: a face
    active there, or at an interior minimum the combination of two active faces
    without slope along the segment; moving the segment's end points moves the
    envelope minimum at that gradient's rate (first order; the first face alone, as
    before, missed it at kinks)."""
    obstacles, robot, goal = random_scene(seed, dim, 4)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    rng = np.random.default_rng(seed)
    p0 = rng.uniform(-1.2, 1.2, size=(5, dim))
    p1 = p0 + rng.normal(scale=0.4, size=(5, dim))
    p1[0] = p0[0]  # a point: a sphere of the arm
    hulls = [proxy for proxy in world.proxies if proxy.pieces is not None]
    for proxy in hulls:
        A, b = proxy.pieces
        if compiled:
            res = proxy.segment_distance(p0, p1)
        else:
            res = proxy._segment_distance_vectorised(p0, p1)
        for s in range(p0.shape[0]):
            alpha = A @ p0[s] - b  # (P, F): every face at t = 0 and its slope in t
            beta = A @ (p1[s] - p0[s])
            exact = [_envelope_minimum(alpha[i], beta[i]) for i in range(A.shape[0])]
            assert res.distance[s] <= min(exact) + 1e-12, "a lower bound of the envelope"
            assert res.distance[s] >= min(exact) - 1e-9
            # the witness attains it, on a piece with that minimum
            piece = int(np.argmin(exact))
            at_t = alpha[piece] + beta[piece] * res.t[s]
            assert at_t.max() == pytest.approx(min(exact), abs=1e-9)
            n = res.normal[s]
            assert np.sqrt(n @ n) == pytest.approx(1.0, abs=1e-12)
            active = np.flatnonzero(at_t >= at_t.max() - 1e-9)
            grad = n
            if 0.0 < res.t[s] < 1.0 and abs(beta[piece][active]).max() > 1e-9:
                # a kink: two active faces, combined without slope along the segment
                grad = _kink_gradient(A[piece][active], beta[piece][active], n)
                if grad is None:
                    continue  # the segment runs through the piece: its first face
            else:  # an end point (or a face parallel to the segment): a face there
                gap = np.abs(A[piece][active] - n).sum(axis=1)
                assert gap.min() <= 1e-12
            # first order: the minimum moves with the witness point along the gradient
            d0, d1 = rng.normal(scale=1e-6, size=(2, dim))
            if s == 0:
                d1 = d0  # a point (a sphere of the arm) moves as one
            moved_a, moved_b = A @ (p0[s] + d0) - b, A @ (p1[s] - p0[s] + d1 - d0)
            moved = [_envelope_minimum(moved_a[i], moved_b[i]) for i in range(A.shape[0])]
            if int(np.argmin(moved)) == piece:
                rate = grad @ (d0 + res.t[s] * (d1 - d0))
                assert min(moved) - min(exact) == pytest.approx(rate, abs=1e-9)


@settings(max_examples=40, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(2, 9))
def test_hull_pairs_in_one_pass_are_the_hull_by_hull_pairs(seed: int, count: int) -> None:
    """pair_distances with every hull proxy in one compiled pass gives the pairs of the
    hull-by-hull path bit for bit, in the same order, also with other sets between
    the hulls (exact proxies, spheres, boxes) and with the pack of the last hulls reused."""
    obstacles, robot, goal = random_scene(seed, 3, count)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    sets = [p.obstacle if p.obstacle is not None else p for p in world.proxies]
    rng = np.random.default_rng(seed)
    if rng.uniform() < 0.5:  # other kinds between the hulls
        for o in obstacles[: int(rng.integers(1, 3))]:
            sets.insert(int(rng.integers(len(sets) + 1)), o)
    c = 9
    p0 = rng.uniform(-1.0, 1.0, size=(c, 3))
    p1 = p0 + rng.normal(scale=0.3, size=(c, 3))
    radii = rng.uniform(0.03, 0.08, c)
    movable = rng.uniform(size=c) < 0.85
    reach = float(rng.uniform(0.05, 0.4))
    pack = HullPack()
    # the second call reuses the pack; the third packs a set without the first hull
    hull_rows = [j for j, o in enumerate(sets) if o.__class__.__name__ == "Proxy"]
    fewer = [o for j, o in enumerate(sets) if j not in hull_rows[:1]]
    for query in (sets, sets, fewer):
        batched = pair_distances((p0, p1), radii, movable, query, reach, pack)
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr("swqp.qp.distance._BATCHED_HULLS", False)
            reference = pair_distances((p0, p1), radii, movable, query, reach)
        for name in ("capsule", "obstacle", "distance", "t", "normal"):
            np.testing.assert_array_equal(getattr(batched, name), getattr(reference, name))


def test_excluded_robot_points_are_the_axis_points_outside_every_obstacle() -> None:
    """Controller._excluded_points (compiled, swqp._kernels.robot_points): the end effector
    and each movable capsule's axis start, mid-point and end, less the points inside an
    inflated obstacle, as Obstacle.signed_distance says; spheres, boxes, none."""
    robot = swqp.Panda()
    ctrl = swqp.Controller(swqp.Panda(), mode="starworld")
    rng = np.random.default_rng(5)
    movable = np.flatnonzero(robot.capsule_movable)
    dropped = 0
    for _ in range(30):
        q = rng.uniform(robot.q_min, robot.q_max)
        robot.forward(q)
        x = robot.ee_position()
        p0, p1 = robot.capsule_segments()
        axis = np.vstack([x[None, :], p0[movable], 0.5 * (p0[movable] + p1[movable]), p1[movable]])
        obstacles = []
        for _ in range(int(rng.integers(0, 6))):
            near = axis[int(rng.integers(1, axis.shape[0]))] + rng.normal(scale=0.05, size=3)
            if rng.uniform() < 0.6:
                obstacles.append(swqp.Sphere(near, rng.uniform(0.02, 0.12)))
            else:
                obstacles.append(swqp.Box(near, rng.uniform(0.02, 0.1, 3)))
        inflated = [o.inflated(0.1) for o in obstacles]
        outside = np.ones(axis.shape[0], dtype=bool)
        for o in inflated:
            outside &= o.signed_distance(axis) > 0.0
        outside[0] = True
        got = ctrl._excluded_points(x, (p0, p1), inflated)
        np.testing.assert_array_equal(got, axis[outside])
        dropped += int((~outside).sum())
    assert dropped >= 30  # points inside obstacles were seen, and left out


# -------------------------------------------------------------- robot Jacobians
def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def test_capsule_jacobians_match_point_jacobians_and_are_new_arrays() -> None:
    robot = swqp.Panda()
    rng = np.random.default_rng(7)
    capsules = np.array([3, 3, 9, 1, 9, 5, len(robot.capsules) - 1])  # repeats included
    for _ in range(5):
        robot.forward(rng.uniform(robot.q_min, robot.q_max))
        origins, jv, jw = robot.capsule_jacobians(capsules)
        assert jv.shape == jw.shape == (capsules.size, 3, robot.nv)
        for i, c in enumerate(capsules.tolist()):
            w = origins[i] + rng.normal(scale=0.1, size=3)
            expected = robot.point_jacobian(c, w)
            np.testing.assert_allclose(jv[i] - _skew(w - origins[i]) @ jw[i], expected, atol=1e-12)
        jv[:] = np.nan  # a new array: the next call is unaffected
        _, again, _ = robot.capsule_jacobians(capsules)
        assert np.isfinite(again).all()
    every = robot.capsule_jacobians()
    assert every[1].shape == (len(robot.capsules), 3, robot.nv)


# ----------------------------------------------------------------- the QP solve
def _problem(rng: np.random.Generator, k: int) -> QpProblem:
    J = rng.normal(size=(3, 7))
    H = 2.0 * (J.T @ J + 1e-2 * np.eye(7))
    c = -2.0 * J.T @ rng.normal(scale=0.3, size=3)
    bounds = JointBox(-np.ones(7), np.ones(7), np.zeros(7, bool), np.zeros(7))
    # rows that bind: each pushes qdot along its direction at 0.2 rad/s
    D = rng.normal(size=(k, 7))
    D /= np.linalg.norm(D, axis=1, keepdims=True)
    zeros, index = np.zeros(k), np.zeros(k, int)
    rows = DistanceRows(D, np.full(k, 0.2), zeros, zeros + np.inf, index, index)
    return QpProblem(Objective(H, c), bounds, rows, 1e2)


def test_osqp_workspace_forgets_the_rows_of_a_longer_previous_problem() -> None:
    rng = np.random.default_rng(11)
    workspace = make_backend("osqp")
    for k in (6, 1, 0, 4, 20, 2):  # 20 grows the workspace past its capacity
        problem = _problem(rng, k)
        reused = solve(problem, workspace)
        fresh = solve(problem, make_backend("osqp"))
        assert reused.ok and fresh.ok
        np.testing.assert_allclose(reused.qdot, fresh.qdot, atol=1e-6)
        assert max(problem.residuals(reused.qdot, reused.slack)) < 1e-6


# ------------------------------------------------------------- distance rows
def test_only_moving_sets_shift_the_damper_bound() -> None:
    robot = swqp.Panda()
    robot.forward(robot.q_nominal)
    segments = robot.capsule_segments()
    x = robot.ee_position()
    velocity = np.array([0.0, 0.3, -0.1])
    static = [swqp.Sphere(x + [0.0, 0.15, 0.0], 0.05)]
    moving = [swqp.Sphere(x + [0.0, 0.15, 0.0], 0.05, velocity=velocity)]
    pairs = pair_distances(segments, robot.capsule_radii, robot.capsule_movable, static, 0.3)
    assert len(pairs) > 0
    still = distance_rows(robot, segments, pairs, static, 0.0, 0.15, 0.2, 0.01)
    moved = distance_rows(robot, segments, pairs, moving, 0.0, 0.15, 0.2, 0.01)
    np.testing.assert_array_equal(still.matrix, moved.matrix)
    np.testing.assert_allclose(moved.rhs - still.rhs, pairs.normal @ velocity, atol=1e-15)
    assert np.all(still.rhs == -0.2 * pairs.distance / 0.15)
