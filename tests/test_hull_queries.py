"""Queries on star hulls and link rows, against independent computations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_starworld_scenes import random_scene

import swqp
from swqp.qp.distance import SetPack, distance_rows, pair_distances
from swqp.starworld import Proxy, StarWorld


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
    from swqp.starworld._hull_distance import KINK_MIN_NORM  # noqa: PLC0415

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


@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=15, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1))
def test_proxy_segment_distance_is_the_envelope_minimum(dim: int, seed: int) -> None:
    """The compiled segment bound of a hull is the minimum of the pieces' envelope. The normal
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
        A = A[:, :, :dim]  # a 2-D world's faces have no z component
        res = proxy.segment_distance(p0, p1)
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


@settings(max_examples=30, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1), count=st.integers(2, 9))
def test_pair_distances_are_the_pairs_within_reach(seed: int, count: int) -> None:
    """pair_distances (exact proxies in one table pass, hulls in one hull pass) gives exactly
    the (capsule, set) pairs within reach, with the distances each set's own
    segment_distance gives, also with the pack of the last sets reused. A hull piece is
    culled by its ball: a capsule farther than the reach from the ball holding the piece
    has no pair with it (its true distance is beyond the reach)."""
    obstacles, robot, goal = random_scene(seed, 3, count)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    sets = list(world.proxies)
    rng = np.random.default_rng(seed)
    c = 9
    p0 = rng.uniform(-1.0, 1.0, size=(c, 3))
    p1 = p0 + rng.normal(scale=0.3, size=(c, 3))
    radii = rng.uniform(0.03, 0.08, c)
    movable = rng.uniform(size=c) < 0.85
    reach = float(rng.uniform(0.05, 0.4))
    pack = None
    for query in (sets, sets, sets[1:]):
        pack = SetPack.of(query, pack)
        got = pair_distances((p0, p1), radii, movable, pack, reach)
        want = set()
        for j, s in enumerate(query):
            for i in np.flatnonzero(movable):
                if s.pieces is None:
                    d = float(s.segment_distance(p0[i : i + 1], p1[i : i + 1]).distance[0])
                    per_piece = [d]
                    near = [True]
                else:
                    per_piece = s.piece_segment_distances(p0[i : i + 1], p1[i : i + 1])[0][0]
                    centers, balls = s.piece_balls
                    e = p1[i] - p0[i]
                    tt = np.clip((centers - p0[i]) @ e / max(e @ e, 1e-300), 0.0, 1.0)
                    gap = np.linalg.norm(p0[i] + tt[:, None] * e - centers, axis=1) - balls
                    near = gap - radii[i] < reach
                for d, in_ball in zip(per_piece, near, strict=True):
                    if in_ball and d - radii[i] < reach:
                        want.add((int(i), j, round(float(d - radii[i]), 9)))
        have = {
            (int(i), int(j), round(float(d), 9))
            for i, j, d in zip(got.capsule, got.obstacle, got.distance, strict=True)
        }
        assert have == want


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


@pytest.mark.parametrize("seed", range(4))
def test_hull_distance_names_the_piece_of_the_least_value(seed: int) -> None:
    """Per point, the least over pieces of the largest face value and that piece (the
    first of equals, what ``Proxy.velocity_at`` takes the velocity of), against the same
    numbers computed in full with numpy."""
    from swqp.starworld._hull_distance import hull_distances  # noqa: PLC0415

    rng = np.random.default_rng(seed)
    A = rng.normal(size=(6, 40, 3))
    A /= np.linalg.norm(A, axis=2, keepdims=True)
    b = rng.uniform(0.1, 1.0, size=(6, 40)) + rng.uniform(-0.5, 0.5, size=(6, 1))
    points = rng.normal(size=(200, 3))
    values, pieces = hull_distances(A, b, points)
    per_piece = (np.einsum("pfk,mk->mpf", A, points) - b).max(axis=2)
    np.testing.assert_allclose(values, per_piece.min(axis=1), rtol=0.0, atol=1e-12)
    assert np.array_equal(pieces, per_piece.argmin(axis=1))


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


def test_only_moving_sets_shift_the_damper_bound() -> None:
    robot = swqp.Panda()
    robot.forward(robot.q_nominal)
    segments = robot.capsule_segments()
    x = robot.ee_position()
    velocity = np.array([0.0, 0.3, -0.1])
    kernel = np.zeros((4, 3))
    still_sphere = swqp.Sphere(x + [0.0, 0.15, 0.0], 0.05)
    moving_sphere = swqp.Sphere(x + [0.0, 0.15, 0.0], 0.05, velocity=velocity)
    static = [Proxy.exact(0, still_sphere, 0.0, 0.0, kernel)]
    moving = [Proxy.exact(0, moving_sphere, 0.0, 0.0, kernel)]
    pairs = pair_distances(segments, robot.capsule_radii, robot.capsule_movable, static, 0.3)
    assert len(pairs) > 0
    still = distance_rows(robot, segments, pairs, static, 0.0, 0.15, 0.2, 0.01)
    moved = distance_rows(robot, segments, pairs, moving, 0.0, 0.15, 0.2, 0.01)
    np.testing.assert_array_equal(still.matrix, moved.matrix)
    np.testing.assert_allclose(moved.rhs - still.rhs, pairs.normal @ velocity, atol=1e-15)
    assert np.all(still.rhs == -0.2 * pairs.distance / 0.15)
