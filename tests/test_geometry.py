"""Geometry of the convex primitives, checked against brute force.

Every query of every shape (Sphere, Ellipsoid, Box, Cylinder, Capsule; 2-D and 3-D)
is compared with an independent computation: dense sampling of the boundary from the
shape's parameterisation, dense sampling of rays and segments, finite differences, and
the implicit inside test of each shape.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial import cKDTree

import swqp
from swqp import Box, Capsule, Cylinder, Ellipsoid, InvalidObstacleError, Obstacle, Sphere

SETTINGS = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])
KINDS = ("sphere", "ellipsoid", "box", "cylinder", "capsule")


# --------------------------------------------------------------- strategies
def _rotation_2d(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


def _rotation_3d(q: list[float]) -> np.ndarray:
    w, x, y, z = np.asarray(q) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


sizes = st.floats(0.1, 2.0)


@st.composite
def rotations(draw: st.DrawFn, dim: int) -> np.ndarray:
    if dim == 2:
        return _rotation_2d(draw(st.floats(-math.pi, math.pi)))
    q = draw(
        st.lists(st.floats(-1.0, 1.0), min_size=4, max_size=4).filter(
            lambda v: np.linalg.norm(v) > 0.1
        )
    )
    return _rotation_3d(q)


@st.composite
def shapes(draw: st.DrawFn, kinds: tuple[str, ...] = KINDS) -> Obstacle:
    kind = draw(st.sampled_from(kinds))
    dim = 3 if kind == "cylinder" else draw(st.sampled_from((2, 3)))
    center = np.array(draw(st.lists(st.floats(-2.0, 2.0), min_size=dim, max_size=dim)))
    rot = draw(rotations(dim))
    vec = st.lists(sizes, min_size=dim, max_size=dim)
    if kind == "sphere":
        return Sphere(center, draw(sizes))
    if kind == "ellipsoid":
        return Ellipsoid(center, draw(vec), rot)
    if kind == "box":
        return Box(center, draw(vec), rot)
    if kind == "cylinder":
        return Cylinder(center, draw(sizes), draw(sizes), rot)
    return Capsule(center, draw(sizes), draw(st.floats(0.0, 2.0)), rot)


seeds = st.integers(0, 2**32 - 1)


# ------------------------------------------------- independent brute force
def _sphere_dirs(dim: int, count: int) -> np.ndarray:
    """Evenly spread unit vectors (circle angles / Fibonacci sphere)."""
    if dim == 2:
        th = np.linspace(0.0, 2 * np.pi, count, endpoint=False)
        return np.column_stack([np.cos(th), np.sin(th)])
    i = np.arange(count) + 0.5
    z = 1.0 - 2.0 * i / count
    phi = np.pi * (1.0 + 5.0**0.5) * i
    rr = np.sqrt(1.0 - z * z)
    return np.column_stack([rr * np.cos(phi), rr * np.sin(phi), z])


def _grid(lo: np.ndarray, hi: np.ndarray, per_axis: int) -> np.ndarray:
    """Grid of the box [lo, hi]; an axis with lo == hi gets a single value."""
    axes = [np.linspace(a, b, per_axis if b > a else 1) for a, b in zip(lo, hi, strict=True)]
    return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, len(axes))


def boundary_samples(shape: Obstacle) -> tuple[np.ndarray, float]:
    """Dense boundary points from the shape's parameters, and their covering radius, m."""
    n = shape.dim
    if isinstance(shape, Sphere | Ellipsoid):
        count = 4000 if n == 2 else 25000
        axes = np.full(n, shape.radius) if isinstance(shape, Sphere) else shape.axes
        rot = np.eye(n) if isinstance(shape, Sphere) else shape.rotation
        pts = (_sphere_dirs(n, count) * axes) @ rot.T
        gap = axes.max() * (2 * np.pi / count if n == 2 else math.sqrt(4 * np.pi / count))
        return shape.center + pts, gap
    if isinstance(shape, Box):
        h = shape.half_extents
        k = 1500 if n == 2 else 100
        faces = []
        for i in range(n):
            for side in (-1.0, 1.0):
                lo, hi = -h.copy(), h.copy()
                lo[i] = hi[i] = side * h[i]
                faces.append(_grid(lo, hi, k))
        gap = 2 * h.max() / (k - 1) * (1.0 if n == 2 else math.sqrt(2))
        return shape.center + np.concatenate(faces) @ shape.rotation.T, gap
    if isinstance(shape, Cylinder):
        r, h = shape.radius, shape.half_height
        th = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
        zz = np.linspace(-h, h, 100)
        t_grid, z_grid = np.meshgrid(th, zz)
        side = np.column_stack(
            [r * np.cos(t_grid).ravel(), r * np.sin(t_grid).ravel(), z_grid.ravel()]
        )
        rho = np.linspace(0.0, r, 60)
        rr, tt = np.meshgrid(rho, th)
        disc = np.column_stack([(rr * np.cos(tt)).ravel(), (rr * np.sin(tt)).ravel()])
        caps = [np.column_stack([disc, np.full(disc.shape[0], s * h)]) for s in (-1.0, 1.0)]
        pts = np.concatenate([side, *caps])
        gap = max(2 * np.pi * r / 400, 2 * h / 99, r / 59)
        return shape.center + pts @ shape.rotation.T, gap
    assert isinstance(shape, Capsule)
    r, ell = shape.radius, shape.half_length
    dirs = _sphere_dirs(n, 4000 if n == 2 else 20000)
    ts = np.linspace(-ell, ell, 200)
    axis_local = np.eye(n)[-1]
    if n == 2:
        lateral = np.array([[1.0, 0.0], [-1.0, 0.0]])
        side = np.concatenate([t * axis_local + r * lateral for t in ts])
    else:
        th = np.linspace(0.0, 2 * np.pi, 300, endpoint=False)
        ring = np.column_stack([r * np.cos(th), r * np.sin(th), np.zeros_like(th)])
        side = np.concatenate([ring + t * axis_local for t in ts])
    up = dirs[dirs[:, -1] >= 0.0] * r + ell * axis_local
    down = dirs[dirs[:, -1] <= 0.0] * r - ell * axis_local
    pts = np.concatenate([side, up, down])
    gap = max(2 * ell / 199, r * (0.01 if n == 2 else 0.04))
    return shape.center + pts @ shape.rotation.T, gap


def inside_brute(shape: Obstacle, points: np.ndarray) -> np.ndarray:
    """Implicit membership tests written from each shape's definition."""
    if isinstance(shape, Sphere):
        return np.linalg.norm(points - shape.center, axis=1) <= shape.radius
    z = (points - shape.center) @ shape.rotation
    if isinstance(shape, Ellipsoid):
        return np.sum((z / shape.axes) ** 2, axis=1) <= 1.0
    if isinstance(shape, Box):
        return np.all(np.abs(z) <= shape.half_extents, axis=1)
    if isinstance(shape, Cylinder):
        return (np.hypot(z[:, 0], z[:, 1]) <= shape.radius) & (np.abs(z[:, 2]) <= shape.half_height)
    assert isinstance(shape, Capsule)
    t = np.clip(z[:, -1], -shape.half_length, shape.half_length)
    core = np.zeros_like(z)
    core[:, -1] = t
    return np.linalg.norm(z - core, axis=1) <= shape.radius


def query_points(shape: Obstacle, rng: np.random.Generator, count: int = 40) -> np.ndarray:
    """Far, near-boundary and interior points around the shape."""
    n = shape.dim
    spread = 2.0 * shape.bounding_radius + 0.5
    far = shape.center + rng.uniform(-spread, spread, (count, n))
    dirs = rng.normal(size=(count, n))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    rho = shape.radial(dirs)
    scale = rng.uniform(0.0, 1.3, count)[:, None]
    radial_pts = shape.center + scale * rho[:, None] * dirs
    return np.concatenate([far, radial_pts, shape.center[None, :]])


def nearest_sample_distance(points: np.ndarray, samples: np.ndarray) -> np.ndarray:
    return cKDTree(samples).query(points)[0]


# ----------------------------------------------------------- signed distance
@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_signed_distance_matches_boundary_sampling(shape: Obstacle, seed: int) -> None:
    pts = query_points(shape, np.random.default_rng(seed))
    samples, gap = boundary_samples(shape)
    sd = shape.signed_distance(pts)
    sampled = nearest_sample_distance(pts, samples)
    # |sd| is the distance to the boundary: never above a sampled distance, and close
    assert np.all(np.abs(sd) <= sampled + 1e-9)
    assert np.all(sampled - np.abs(sd) <= gap)
    # the sign is the implicit inside test (ignore points on the boundary itself)
    clear = np.abs(sd) > 1e-9
    assert np.array_equal((sd <= 0.0)[clear], inside_brute(shape, pts)[clear])
    np.testing.assert_array_equal(shape.contains(pts)[clear], inside_brute(shape, pts)[clear])


@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_projection_along_normal_lands_on_boundary(shape: Obstacle, seed: int) -> None:
    # For an exact signed distance, p - sd(p) n(p) is the closest boundary point.
    pts = query_points(shape, np.random.default_rng(seed))
    sd = shape.signed_distance(pts)
    foot = pts - sd[:, None] * shape.normal(pts)
    assert np.all(np.abs(shape.signed_distance(foot)) <= 1e-9 * (1 + np.abs(sd)))
    # the distance to that foot point is |sd|
    np.testing.assert_allclose(np.linalg.norm(pts - foot, axis=1), np.abs(sd), atol=1e-12)


@SETTINGS
@given(shape=shapes(("ellipsoid",)), seed=seeds)
def test_ellipsoid_closest_point_satisfies_kkt(shape: Ellipsoid, seed: int) -> None:
    pts = query_points(shape, np.random.default_rng(seed))
    sd = shape.signed_distance(pts)
    n = shape.normal(pts)
    x = (pts - sd[:, None] * n - shape.center) @ shape.rotation
    np.testing.assert_allclose(np.sum((x / shape.axes) ** 2, axis=1), 1.0, atol=1e-9)
    grad = x / shape.axes**2
    grad /= np.linalg.norm(grad, axis=1, keepdims=True)
    np.testing.assert_allclose(n @ shape.rotation, grad, atol=1e-7)


def test_ellipse_distance_matches_very_dense_sampling() -> None:
    # 2-D, 400k boundary samples: the sampling error is ~(2 pi a / N)^2 / 2, negligible.
    e = Ellipsoid([0.3, -0.2], [2.0, 0.25], _rotation_2d(0.7))
    rng = np.random.default_rng(0)
    pts = e.center + rng.uniform(-3, 3, (30, 2))
    pts = np.concatenate([pts, e.center + rng.uniform(-0.2, 0.2, (30, 2)) * [4, 0.5]])
    th = np.linspace(0, 2 * np.pi, 400_000, endpoint=False)
    samples = e.center + (np.column_stack([np.cos(th), np.sin(th)]) * e.axes) @ e.rotation.T
    np.testing.assert_allclose(
        np.abs(e.signed_distance(pts)), nearest_sample_distance(pts, samples), atol=1e-7
    )


@pytest.mark.parametrize("dim", [2, 3])
def test_ellipsoid_medial_and_degenerate_points(dim: int) -> None:
    axes = [0.5, 2.0, 1.0][:dim]
    e = Ellipsoid(np.zeros(dim), axes)
    # centre: closest boundary point is the end of the shortest axis
    assert e.signed_distance(np.zeros(dim))[0] == pytest.approx(-0.5)
    np.testing.assert_allclose(np.abs(e.normal(np.zeros(dim))[0]), np.eye(dim)[0], atol=1e-12)
    # on the medial disc (x_0 = 0, inside): depth from the closed form; just off it,
    # the Newton solve must agree (continuity across the degenerate set)
    p = np.zeros(dim)
    p[1] = 0.4
    d0 = e.signed_distance(p)[0]
    q = p.copy()
    q[0] = 1e-9
    assert e.signed_distance(q)[0] == pytest.approx(d0, abs=1e-8)
    samples, _ = boundary_samples(e)
    assert abs(d0) <= nearest_sample_distance(p[None], samples)[0] + 1e-12
    # equal shortest axes (a sphere-like section)
    e2 = Ellipsoid(np.zeros(dim), [0.5, 0.5, 2.0][:dim])
    assert e2.signed_distance(np.zeros(dim))[0] == pytest.approx(-0.5)
    assert np.all(np.isfinite(e2.normal(np.eye(dim) * 0.1)))


# -------------------------------------------------------------------- normals
def _finite_difference_gradient(shape: Obstacle, pts: np.ndarray, h: float) -> np.ndarray:
    grad = np.empty_like(pts)
    for i in range(pts.shape[1]):
        step = np.zeros(pts.shape[1])
        step[i] = h
        grad[:, i] = (shape.signed_distance(pts + step) - shape.signed_distance(pts - step)) / (
            2 * h
        )
    return grad


@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_normals_match_finite_differences(shape: Obstacle, seed: int) -> None:
    pts = query_points(shape, np.random.default_rng(seed))
    n = shape.normal(pts)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-12)
    fd = _finite_difference_gradient(shape, pts, 1e-6)
    # outside a convex set the distance is C^1: the normal is its gradient everywhere
    out = shape.signed_distance(pts) > 1e-4
    np.testing.assert_allclose(n[out], fd[out], atol=1e-5)
    # inside, away from the medial set (where two step sizes disagree)
    fd_coarse = _finite_difference_gradient(shape, pts, 1e-4)
    smooth = (
        ~out
        & (np.linalg.norm(fd - fd_coarse, axis=1) < 1e-6)
        & (np.abs(np.linalg.norm(fd, axis=1) - 1.0) < 1e-6)  # not a critical point (centre)
    )
    np.testing.assert_allclose(n[smooth], fd[smooth], atol=1e-4)


@pytest.mark.parametrize(
    "shape",
    [
        Box([0.0, 0.0, 0.0], [1.0, 0.5, 0.25]),
        Box([1.0, 0.0], [1.0, 1.0]),
        Cylinder([0.0, 0.0, 0.0], 0.5, 0.5),
        Capsule([0.0, 0.0, 0.0], 0.5, 1.0),
        Ellipsoid([0.0, 0.0, 0.0], [1.0, 1.0, 1.0]),
    ],
    ids=repr,
)
def test_normals_defined_at_centre_edges_and_corners(shape: Obstacle) -> None:
    # centre, support points (corners, rims), and points on the medial planes
    n = shape.dim
    dirs = np.concatenate([np.eye(n), -np.eye(n), np.ones((1, n)), -np.ones((1, n))])
    pts = np.concatenate([shape.center[None], shape.support_point(dirs), shape.center + 0.1 * dirs])
    normals = shape.normal(pts)
    assert np.all(np.isfinite(normals))
    np.testing.assert_allclose(np.linalg.norm(normals, axis=1), 1.0, atol=1e-12)
    # at a support point for u, the normal is in the normal cone: n.u >= 0
    sp = shape.support_point(dirs)
    assert np.all(np.einsum("ij,ij->i", shape.normal(sp), dirs) >= -1e-12)


# -------------------------------------------------------------------- support
@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_support_matches_boundary_maximum(shape: Obstacle, seed: int) -> None:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(30, shape.dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    samples, gap = boundary_samples(shape)
    h = shape.support(u)
    sampled = np.max(u @ samples.T, axis=1)
    assert np.all(h >= sampled - 1e-9)
    assert np.all(h - sampled <= gap)
    sp = shape.support_point(u)
    np.testing.assert_allclose(np.einsum("ij,ij->i", u, sp), h, atol=1e-9)
    assert np.all(np.abs(shape.signed_distance(sp)) <= 1e-9)
    # positively homogeneous
    np.testing.assert_allclose(shape.support(2.5 * u), 2.5 * h, rtol=1e-12, atol=1e-12)


# -------------------------------------------------------------------- rays
@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_ray_hits_matches_dense_ray_sampling(shape: Obstacle, seed: int) -> None:
    rng = np.random.default_rng(seed)
    n, r_b = shape.dim, shape.bounding_radius
    origins = shape.center + rng.uniform(-3 * r_b - 1, 3 * r_b + 1, (3, n))
    for origin in origins:
        # half the rays aim near the shape, so that both answers occur
        aim = shape.center + rng.uniform(-1.5 * r_b, 1.5 * r_b, (12, n)) - origin
        dirs = np.concatenate([aim, rng.normal(size=(4, n))])
        dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
        hits = shape.ray_hits(origin, dirs)
        length = np.linalg.norm(origin - shape.center) + r_b + 0.1
        ts = np.linspace(0.0, length, 2001)
        step = ts[1]
        along = origin + ts[None, :, None] * dirs[:, None, :]
        sd_min = shape.signed_distance(along.reshape(-1, n)).reshape(len(dirs), -1).min(axis=1)
        assert np.all(sd_min[hits] <= step / 2 + 1e-12)
        assert np.all(sd_min[~hits] > -1e-12)
    # a zero direction is the origin itself
    assert shape.ray_hits(shape.center, np.zeros((1, n)))[0]
    far = shape.center + (r_b + 1.0) * np.eye(n)[0]
    assert not shape.ray_hits(far, np.zeros((1, n)))[0]
    # rays pointing away from the shape miss; toward the centre hit
    assert not shape.ray_hits(far, np.eye(n)[:1])[0]
    assert shape.ray_hits(far, -np.eye(n)[:1])[0]


@pytest.mark.parametrize(
    "shape",
    [
        Sphere([0.0, 0.0, 0.0], 0.5),
        Ellipsoid([0.0, 0.0, 0.0], [0.5, 0.25, 1.0]),
        Box([0.0, 0.0, 0.0], [0.5, 0.25, 1.0]),
        Box([0.0, 0.0], [0.5, 0.25]),
        Cylinder([0.0, 0.0, 0.0], 0.5, 0.25),
        Capsule([0.0, 0.0, 0.0], 0.5, 0.25),
    ],
    ids=repr,
)
def test_grazing_rays_touch_the_closed_set(shape: Obstacle) -> None:
    # A ray tangent to the boundary at a support point x (through a corner or rim for
    # boxes and cylinders) touches the closed set; lifted by 1e-6 along the normal it
    # misses. Axis-aligned shapes with dyadic sizes keep the arithmetic exact.
    n = shape.dim
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            u, v = np.eye(n)[i], np.eye(n)[j]
            x = shape.support_point(u)[0]
            assert shape.ray_hits(x - 4.0 * v, v[None])[0]
            assert not shape.ray_hits(x + 1e-6 * u - 4.0 * v, v[None])[0]


@pytest.mark.parametrize(
    ("shape", "corner", "direction"),
    [
        (Box([0.0, 0.0], [0.5, 0.25]), [0.5, 0.25], [1.0, -1.0]),
        (Box([0.0, 0.0, 0.0], [0.5, 0.25, 1.0]), [0.5, -0.25, 1.0], [1.0, 1.0, -1.0]),
        (Cylinder([0.0, 0.0, 0.0], 0.5, 0.25), [0.5, 0.0, 0.25], [1.0, 0.0, -1.0]),
    ],
    ids=["rectangle", "box", "cylinder"],
)
def test_rays_touching_only_a_corner_hit(shape: Obstacle, corner: list, direction: list) -> None:
    # the ray meets the set in the single point `corner`
    x, d = np.asarray(corner), np.asarray(direction)
    assert shape.ray_hits(x - 2.0 * d, d[None])[0]
    outward = shape.normal(x)[0]
    assert not shape.ray_hits(x + 1e-6 * outward - 2.0 * d, d[None])[0]


# -------------------------------------------------------------------- radial
@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_radial_reaches_the_boundary(shape: Obstacle, seed: int) -> None:
    rng = np.random.default_rng(seed)
    u = rng.normal(size=(50, shape.dim))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    rho = shape.radial(u)
    on = shape.center + rho[:, None] * u
    assert np.all(np.abs(shape.signed_distance(on)) <= 1e-9)
    np.testing.assert_allclose(shape.gamma(on), 1.0, atol=1e-12)
    np.testing.assert_allclose(shape.gamma(shape.center + 0.5 * rho[:, None] * u), 0.5, atol=1e-12)
    assert np.all(shape.contains(shape.center + 0.99 * rho[:, None] * u))
    assert not np.any(shape.contains(shape.center + 1.01 * rho[:, None] * u))
    assert np.all(rho <= shape.bounding_radius + 1e-12)
    # non-unit directions are normalised by the public method
    np.testing.assert_allclose(shape.radial(3.0 * u), rho, rtol=1e-12)


@SETTINGS
@given(shape=shapes())
def test_bounding_radius_is_tight(shape: Obstacle) -> None:
    samples, gap = boundary_samples(shape)
    far = np.linalg.norm(samples - shape.center, axis=1).max()
    assert far <= shape.bounding_radius + 1e-9
    assert shape.bounding_radius - far <= gap


# -------------------------------------------------------------------- segments
@SETTINGS
@given(shape=shapes(), seed=seeds)
def test_segment_distance_matches_dense_sampling(shape: Obstacle, seed: int) -> None:
    rng = np.random.default_rng(seed)
    spread = 2 * shape.bounding_radius + 0.5
    m = 12
    p0 = shape.center + rng.uniform(-spread, spread, (m, shape.dim))
    p1 = shape.center + rng.uniform(-spread, spread, (m, shape.dim))
    p1[-1] = p0[-1]  # a degenerate (zero-length) segment
    res = shape.segment_distance(p0, p1)
    ts = np.linspace(0.0, 1.0, 2001)
    along = p0[:, None, :] + ts[None, :, None] * (p1 - p0)[:, None, :]
    sampled = shape.signed_distance(along.reshape(-1, shape.dim)).reshape(m, -1).min(axis=1)
    step = np.linalg.norm(p1 - p0, axis=1) / 2000
    assert np.all(res.distance <= sampled + 1e-7)
    assert np.all(res.distance >= sampled - step / 2 - 1e-9)
    assert np.all((res.t >= 0.0) & (res.t <= 1.0))
    witness = p0 + res.t[:, None] * (p1 - p0)
    np.testing.assert_allclose(shape.signed_distance(witness), res.distance, atol=1e-9)
    np.testing.assert_allclose(np.linalg.norm(res.normal, axis=1), 1.0, atol=1e-12)
    # outside, the normal is the distance gradient at the witness point
    out = res.distance > 1e-4
    np.testing.assert_allclose(res.normal[out], shape.normal(witness[out]), atol=1e-6)


# -------------------------------------------------------------------- inflation
@SETTINGS
@given(shape=shapes(), margin=st.floats(0.0, 1.0), seed=seeds)
def test_inflated_contains_the_minkowski_sum(shape: Obstacle, margin: float, seed: int) -> None:
    big = shape.inflated(margin)
    assert type(big) is type(shape)
    rng = np.random.default_rng(seed)
    # the signed distance of O + B(m) is sd_O - m; the inflated shape must not exceed it
    pts = query_points(shape, rng)
    assert np.all(big.signed_distance(pts) <= shape.signed_distance(pts) - margin + 1e-9)
    # boundary points pushed out by margin along the normal (and along random unit
    # vectors) stay inside
    samples, _ = boundary_samples(shape)
    samples = samples[rng.choice(samples.shape[0], min(2000, samples.shape[0]), replace=False)]
    pushed = samples + margin * shape.normal(samples)
    dirs = rng.normal(size=samples.shape)
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    jittered = samples + margin * dirs
    assert np.all(big.signed_distance(pushed) <= 1e-9)
    assert np.all(big.signed_distance(jittered) <= 1e-9)
    # never smaller
    assert np.all(big.signed_distance(samples) <= 1e-12)
    assert big.bounding_radius >= shape.bounding_radius + margin - 1e-12 or isinstance(
        shape, Box | Cylinder
    )


@SETTINGS
@given(shape=shapes(("sphere", "capsule")), margin=st.floats(0.0, 1.0), seed=seeds)
def test_inflation_is_exact_for_sphere_and_capsule(
    shape: Obstacle, margin: float, seed: int
) -> None:
    pts = query_points(shape, np.random.default_rng(seed))
    np.testing.assert_allclose(
        shape.inflated(margin).signed_distance(pts), shape.signed_distance(pts) - margin, atol=1e-12
    )
    grown = shape.inflated(margin)  # it shares the pose arrays
    assert grown.center is shape.center and grown.velocity is shape.velocity


def test_naive_ellipsoid_inflation_is_not_conservative() -> None:
    # The brief's candidate "axes + margin" misses part of E + B(m) off the principal
    # axes; our inflation covers it and is exact along the principal axes of a sphere.
    e = Ellipsoid([0.0, 0.0], [1.0, 0.1])
    m = 0.5
    th = np.linspace(0, 2 * np.pi, 2000, endpoint=False)
    boundary = np.column_stack([np.cos(th), 0.1 * np.sin(th)])
    pushed = boundary + m * e.normal(boundary)
    naive = Ellipsoid([0.0, 0.0], e.axes + m)
    assert naive.signed_distance(pushed).max() > 0.02
    assert e.inflated(m).signed_distance(pushed).max() <= 1e-9
    ball = Ellipsoid([0.0, 0.0, 0.0], [0.7, 0.7, 0.7]).inflated(0.3)
    np.testing.assert_allclose(ball.axes, 1.0, atol=1e-9)


def test_box_and_cylinder_inflation_are_the_bounding_same_type_shapes() -> None:
    b = Box([0.0, 0.0, 0.0], [1.0, 0.5, 0.2]).inflated(0.1)
    np.testing.assert_allclose(b.half_extents, [1.1, 0.6, 0.3])
    c = Cylinder([0.0, 0.0, 0.0], 0.3, 0.4).inflated(0.1)
    assert (c.radius, c.half_height) == pytest.approx((0.4, 0.5))
    # a point diagonally off a box corner: covered, and conservative (closer than sd - m)
    p = np.array([[1.2, 0.7, 0.4]])
    assert b.signed_distance(p)[0] < Box([0, 0, 0], [1.0, 0.5, 0.2]).signed_distance(p)[0] - 0.1


# -------------------------------------------------------------------- values
@pytest.mark.parametrize(
    "shape",
    [
        Ellipsoid([1.0, 2.0], [0.5, 1.0], _rotation_2d(0.3), velocity=[0.1, 0.0]),
        Box([0.0, 0.0, 1.0], [0.1, 0.2, 0.3], _rotation_3d([1.0, 0.2, 0.3, 0.4])),
        Cylinder([0.0, 0.0, 1.0], 0.1, 0.4, velocity=[0.0, 0.0, -1.0]),
        Capsule([0.0, 1.0], 0.2, 0.5),
    ],
    ids=lambda s: type(s).__name__,
)
def test_shapes_are_immutable_values(shape: Obstacle) -> None:
    with pytest.raises(AttributeError):
        shape.center = np.zeros(shape.dim)  # type: ignore[misc]
    with pytest.raises(ValueError):
        shape.center[0] = 5.0
    with pytest.raises(ValueError):
        shape.rotation[0, 0] = 5.0  # type: ignore[attr-defined]
    namespace = {"Ellipsoid": Ellipsoid, "Box": Box, "Cylinder": Cylinder, "Capsule": Capsule}
    again = eval(repr(shape), namespace)  # noqa: S307 - our own repr
    pts = shape.center + np.random.default_rng(1).normal(size=(20, shape.dim))
    np.testing.assert_allclose(again.signed_distance(pts), shape.signed_distance(pts))
    np.testing.assert_array_equal(again.velocity, shape.velocity)
    moved = shape.moved_to(shape.center + 1.0)
    np.testing.assert_allclose(moved.signed_distance(pts + 1.0), shape.signed_distance(pts))
    ahead = shape.predicted(2.0)
    np.testing.assert_allclose(ahead.center, shape.center + 2.0 * shape.velocity)
    assert shape.is_moving == bool(np.any(shape.velocity))


@pytest.mark.parametrize("kind", ["Sphere", "Box", "Ellipsoid", "Cylinder", "Capsule"])
def test_obstacles_copy_the_arrays_they_are_given(kind: str) -> None:
    """An obstacle keeps read-only copies: the caller's arrays stay writable (and its
    later changes do not move the obstacle), also through moved_to."""
    center = np.array([0.1, 0.2, 0.3])
    velocity = np.array([0.0, 0.1, 0.0])
    rotation = _rotation_3d([1.0, 0.2, 0.3, 0.4])
    build = {
        "Sphere": lambda: Sphere(center, 0.1, velocity=velocity),
        "Box": lambda: Box(center, [0.1, 0.2, 0.3], rotation, velocity=velocity),
        "Ellipsoid": lambda: Ellipsoid(center, [0.1, 0.2, 0.3], rotation, velocity=velocity),
        "Cylinder": lambda: Cylinder(center, 0.1, 0.2, rotation, velocity=velocity),
        "Capsule": lambda: Capsule(center, 0.1, 0.2, rotation, velocity=velocity),
    }[kind]
    shape = build()
    moved = shape.moved_to(center + 1.0, velocity)
    for arr in (center, velocity, rotation):
        assert arr.flags.writeable
    center += 5.0
    velocity *= 0.0
    np.testing.assert_array_equal(shape.center, [0.1, 0.2, 0.3])
    np.testing.assert_array_equal(moved.velocity, [0.0, 0.1, 0.0])


@pytest.mark.parametrize("kind", ["Sphere", "Box", "Ellipsoid", "Cylinder", "Capsule"])
def test_moved_to_validates_the_new_pose_and_keeps_the_shape(kind: str) -> None:
    rotation = _rotation_3d([1.0, 0.2, 0.3, 0.4])
    shape = {
        "Sphere": Sphere([0.0, 0.0, 1.0], 0.1),
        "Box": Box([0.0, 0.0, 1.0], [0.1, 0.2, 0.3], rotation),
        "Ellipsoid": Ellipsoid([0.0, 0.0, 1.0], [0.1, 0.2, 0.3], rotation),
        "Cylinder": Cylinder([0.0, 0.0, 1.0], 0.1, 0.2, rotation),
        "Capsule": Capsule([0.0, 0.0, 1.0], 0.1, 0.2, rotation),
    }[kind]
    moved = shape.moved_to([1.0, 2.0, 3.0], [0.5, 0.0, 0.0])
    assert type(moved) is type(shape) and moved.is_moving
    again = eval(
        repr(moved),
        {k: getattr(swqp, k) for k in ("Sphere", "Box", "Ellipsoid", "Cylinder", "Capsule")},
    )  # noqa: S307, E501
    pts = moved.center + np.random.default_rng(2).normal(scale=0.3, size=(50, 3))
    np.testing.assert_array_equal(again.signed_distance(pts), moved.signed_distance(pts))
    np.testing.assert_array_equal(moved.moved_to(moved.center).velocity, moved.velocity)
    for center, velocity in (
        ([1.0, 2.0], None),
        ([np.nan, 0.0, 0.0], None),
        ([0.0, 0.0, 0.0], [1.0, 0.0]),
    ):
        with pytest.raises(InvalidObstacleError):
            shape.moved_to(np.array(center), velocity)


def test_capsule_from_endpoints() -> None:
    for p0, p1 in [
        ([0.0, 0.0, 0.0], [1.0, 2.0, -0.5]),
        ([0.0, 1.0], [2.0, -1.0]),
        ([1.0, 1.0], [1.0, 1.0]),
    ]:
        c = Capsule.from_endpoints(p0, p1, 0.3)
        a, b = c.endpoints
        np.testing.assert_allclose(a, p0, atol=1e-12)
        np.testing.assert_allclose(b, p1, atol=1e-12)
        assert c.signed_distance(np.asarray(p0))[0] == pytest.approx(-0.3)


def test_package_exports() -> None:
    for name in ("Box", "Capsule", "Cylinder", "Ellipsoid", "Sphere"):
        assert name in swqp.__all__
        assert issubclass(getattr(swqp, name), Obstacle)


# -------------------------------------------------------------------- bad input
BAD = [
    (lambda: Ellipsoid([0.0, 0.0], [1.0, -1.0]), "axes"),
    (lambda: Ellipsoid([0.0, 0.0], [1.0, 0.0]), "axes"),
    (lambda: Ellipsoid([0.0, 0.0], [1.0, 1.0, 1.0]), "axes"),
    (lambda: Ellipsoid([0.0, np.nan], [1.0, 1.0]), "center"),
    (lambda: Ellipsoid([0.0, 0.0, 0.0, 0.0], [1.0] * 4), "center"),
    (lambda: Ellipsoid([0.0, 0.0], [1.0, 1.0], np.diag([1.0, -1.0])), "rotation"),
    (lambda: Ellipsoid([0.0, 0.0], [1.0, 1.0], np.eye(3)), "rotation"),
    (lambda: Box([0.0, 0.0], [1.0, np.inf]), "half_extents"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0], velocity=[1.0]), "velocity"),
    (lambda: Box([0.0, 0.0, 0.0], [1.0, 1.0, 1.0], 2 * np.eye(3)), "rotation"),
    (lambda: Box([0.0], [1.0]), "center"),
    (lambda: Cylinder([0.0, 0.0], 1.0, 1.0), "3 coordinates"),
    (lambda: Cylinder([0.0, 0.0, 0.0], 0.0, 1.0), "radius"),
    (lambda: Cylinder([0.0, 0.0, 0.0], 1.0, -2.0), "half_height"),
    (lambda: Cylinder([0.0, 0.0, 0.0], "wide", 1.0), "radius"),
    (lambda: Capsule([0.0, 0.0], 1.0, -0.1), "half_length"),
    (lambda: Capsule([0.0, 0.0], np.nan, 0.1), "radius"),
    (lambda: Capsule.from_endpoints([0.0, 0.0], [1.0, 0.0, 0.0], 0.1), "p1"),
    (lambda: Box([0.0, 0.0], [1.0, 1.0]).inflated(-0.1), "margin"),
    (lambda: Ellipsoid([0.0, 0.0], [1.0, 1.0]).inflated(np.nan), "margin"),
]


@pytest.mark.parametrize(("build", "word"), BAD)
def test_bad_parameters_raise_invalid_obstacle_error(build: object, word: str) -> None:
    with pytest.raises(InvalidObstacleError, match=word):
        build()  # type: ignore[operator]


def test_bad_query_shapes_raise() -> None:
    e = Ellipsoid([0.0, 0.0, 0.0], [1.0, 2.0, 3.0])
    with pytest.raises(swqp.InvalidInputError):
        e.signed_distance(np.zeros((4, 2)))
    with pytest.raises(swqp.InvalidInputError):
        e.ray_hits([0.0, 0.0], np.ones((1, 3)))


# ------------------------------------------- specialised segment distances
def _special_segments(shape: Obstacle, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Random segments plus the hard cases: through the centre, along a body axis
    (medial planes, faces, the cylinder axis), tangent to the boundary, degenerate."""
    n = shape.dim
    spread = 2 * shape.bounding_radius + 0.5
    c, rot = shape.center, shape.rotation
    p0 = [c + rng.uniform(-spread, spread, (8, n))]
    p1 = [c + rng.uniform(-spread, spread, (8, n))]
    p0.append(c - spread * rot[:, :1].T)  # through the centre along body axis 0
    p1.append(c + spread * rot[:, :1].T)
    u = rng.normal(size=n)
    u /= np.linalg.norm(u)
    p0.append(c[None, :] - 0.3 * spread * u)  # penetrating, inside end
    p1.append(c[None, :] + 0.1 * shape.bounding_radius * u)
    # tangent to the boundary at a support point, along a direction normal to u
    touch = shape.support_point(u[None, :])
    along = rng.normal(size=n)
    along -= (along @ u) * u
    along /= np.linalg.norm(along)
    p0.append(touch - 0.7 * along)
    p1.append(touch + 0.5 * along)
    # parallel to body axis 1 at a face offset (Box and Cylinder: on / near a face)
    size = getattr(shape, "half_extents", None)
    offset = float(size[0]) if size is not None else getattr(shape, "radius", 0.5)
    for extra in (0.0, 1e-3, -1e-3):
        base_pt = c + (offset + extra) * rot[:, 0]
        p0.append(base_pt - spread * rot[:, -1])
        p1.append(base_pt + 0.3 * spread * rot[:, -1])
    p0.append(p0[0][:1])  # degenerate, a == b
    p1.append(p0[0][:1])
    return np.vstack(p0), np.vstack(p1)


@pytest.mark.parametrize(
    "shape",
    [
        Ellipsoid([0.0, 0.0, 0.0], [0.6, 0.3, 0.2]),
        Ellipsoid([0.0, 0.0], [0.6, 0.3]),
        Box([0.0, 0.0, 0.0], [0.6, 0.3, 0.2]),
        Box([0.0, 0.0], [0.6, 0.3]),
        Cylinder([0.0, 0.0, 0.0], 0.3, 0.5),
    ],
)
def test_segment_distance_exact_cases(shape: Obstacle) -> None:
    n = shape.dim
    e0 = np.eye(n)[0]
    # crossing the whole set along its first axis: the deepest point is the centre
    res = shape.segment_distance(-2.0 * e0, 2.0 * e0)
    np.testing.assert_allclose(res.distance, shape.signed_distance(np.zeros((1, n))), atol=1e-12)
    np.testing.assert_allclose(res.t, 0.5, atol=1e-6)
    # a segment parallel to the first axis at 0.1 m outside the surface in the last axis
    reach = float(shape.support(np.eye(n)[-1:])[0])
    lift = (reach + 0.1) * np.eye(n)[-1]
    res = shape.segment_distance(lift - 0.05 * e0, lift + 0.2 * e0)
    np.testing.assert_allclose(res.distance, 0.1, atol=1e-12)
    np.testing.assert_allclose(res.normal, np.eye(n)[-1:], atol=1e-6)
    # the same segment touching the surface
    res = shape.segment_distance(lift - 0.1 * np.eye(n)[-1] - 0.05 * e0, lift - 0.1 * np.eye(n)[-1])
    np.testing.assert_allclose(res.distance, 0.0, atol=1e-12)
