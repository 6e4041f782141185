"""Behaviour of the DS modulation (swqp.modulation): pointwise and along trajectories."""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import swqp
from swqp import InvalidInputError, Sphere
from swqp.modulation import (
    Modulation,
    ModulationParams,
    modulate,
    modulation_matrix,
    nominal_velocity,
    tangent_basis,
)
from swqp.workspace import WorkspaceBoundary

MODES = ("directional", "matrix")


class AxisEllipsoid:
    """Test obstacle with n != r: {d^T A d <= 1}, A = diag(1/a^2), seen from its centre.

    Γ = sqrt(d^T A d) exactly (radial function 1/sqrt(u^T A u)), normal = A d/|A d|,
    the normal of the level sets of Γ. Not a Sphere, so it takes the generic path.
    """

    def __init__(self, center: Sequence[float], axes: Sequence[float], velocity=None) -> None:
        self.center = np.asarray(center, dtype=float)
        self.axes = np.asarray(axes, dtype=float)
        self.velocity = np.zeros_like(self.center) if velocity is None else np.asarray(velocity)
        self._inv2 = 1.0 / self.axes**2

    @property
    def reference_point(self) -> np.ndarray:
        return self.center

    def gamma(self, points: np.ndarray) -> np.ndarray:
        d = np.atleast_2d(points) - self.center
        return np.sqrt((d * d * self._inv2).sum(axis=1))

    def normal(self, points: np.ndarray) -> np.ndarray:
        g = (np.atleast_2d(points) - self.center) * self._inv2
        return g / np.linalg.norm(g, axis=1, keepdims=True)


class WrappedSphere:
    """A Sphere behind the generic interface (no fast path)."""

    def __init__(self, sphere: Sphere) -> None:
        self._s = sphere
        self.reference_point = sphere.center
        self.velocity = sphere.velocity

    def gamma(self, points: np.ndarray) -> np.ndarray:
        return self._s.gamma(points)

    def normal(self, points: np.ndarray) -> np.ndarray:
        return self._s.normal(points)


def _min_gamma(x: np.ndarray, obstacles: Sequence) -> float:
    return min(float(o.gamma(x[None, :])[0]) for o in obstacles)


def integrate(
    x0: Sequence[float],
    goal: Sequence[float],
    obstacles_at: Callable[[float], Sequence],
    params: ModulationParams | None = None,
    boundary: WorkspaceBoundary | None = None,
    dt: float = 0.02,
    t_max: float = 15.0,
    tol: float = 2e-3,
) -> tuple[np.ndarray, float, float]:
    """RK4 of dx/dt = modulate(x, t). Returns (trajectory, min Γ over it, min Γ_b)."""
    x = np.asarray(x0, dtype=float)
    g = np.asarray(goal, dtype=float)
    params = ModulationParams() if params is None else params

    def field(p: np.ndarray, t: float) -> np.ndarray:
        return modulate(p, g, obstacles_at(t), params, boundary).velocity

    traj = [x]
    min_g = _min_gamma(x, obstacles_at(0.0)) if obstacles_at(0.0) else np.inf
    min_b = np.inf if boundary is None else float(boundary.gamma(x)[0])
    t = 0.0
    while t < t_max and np.linalg.norm(x - g) > tol:
        k1 = field(x, t)
        k2 = field(x + 0.5 * dt * k1, t + 0.5 * dt)
        k3 = field(x + 0.5 * dt * k2, t + 0.5 * dt)
        k4 = field(x + dt * k3, t + dt)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += dt
        traj.append(x)
        assert np.all(np.isfinite(x))
        obs = obstacles_at(t)
        if obs:
            min_g = min(min_g, _min_gamma(x, obs))
        if boundary is not None:
            min_b = min(min_b, float(boundary.gamma(x)[0]))
    return np.array(traj), min_g, min_b


def _static(obstacles: Sequence) -> Callable[[float], Sequence]:
    return lambda t: obstacles


# ---------------------------------------------------------------------- nominal
def test_nominal_velocity_is_saturated_linear_attractor() -> None:
    p = ModulationParams(max_speed_mps=0.25, attractor_gain=2.0)
    np.testing.assert_array_equal(nominal_velocity([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], p), 0.0)
    v = nominal_velocity([0.0, 0.0], [0.05, 0.0], p)
    np.testing.assert_allclose(v, [0.1, 0.0])  # linear near the goal
    v = nominal_velocity([0.0, 0.0, 0.0], [3.0, 4.0, 0.0], p)
    np.testing.assert_allclose(v, [0.15, 0.2, 0.0])  # capped at 0.25 m/s toward the goal


def test_params_from_config() -> None:
    cfg = swqp.config.ControllerConfig(max_ee_speed_mps=0.3, attractor_gain=1.5)
    p = ModulationParams.from_config(cfg, combination="matrix")
    assert (p.max_speed_mps, p.attractor_gain, p.combination) == (0.3, 1.5, "matrix")


# ---------------------------------------------------------------------- far field
@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dim", [2, 3])
def test_identity_beyond_cutoff(mode: str, dim: int) -> None:
    p = ModulationParams(combination=mode, cutoff_gamma=4.0)
    rng = np.random.default_rng(1)
    sphere = Sphere(np.zeros(dim), 0.2)
    for _ in range(50):
        u = rng.normal(size=dim)
        x = u / np.linalg.norm(u) * 0.2 * rng.uniform(4.0, 10.0)
        goal = rng.uniform(-2, 2, dim)
        m = modulate(x, goal, [sphere], p)
        np.testing.assert_array_equal(m.velocity, nominal_velocity(x, goal, p))
        assert m.nominal_weight == 1.0 and np.all(m.weights == 0.0) and not m.is_modulated


@pytest.mark.parametrize("mode", MODES)
def test_far_obstacle_does_not_disable_a_near_one(mode: str) -> None:
    """The reference code returned early when *any* obstacle was beyond the cut-off."""
    p = ModulationParams(combination=mode)
    near = Sphere([0.0, 0.0, 0.0], 0.2)
    far = Sphere([5.0, 5.0, 5.0], 0.2)
    x, goal = np.array([-0.25, 0.05, 0.0]), np.array([1.0, 0.0, 0.0])
    alone = modulate(x, goal, [near], p)
    both = modulate(x, goal, [far, near], p)
    assert not np.allclose(alone.velocity, alone.nominal)
    np.testing.assert_allclose(both.velocity, alone.velocity, atol=1e-15)
    assert both.weights[0] == 0.0 and both.weights[1] > 0.0


def test_generic_obstacle_path_matches_sphere_fast_path() -> None:
    rng = np.random.default_rng(2)
    spheres = [Sphere([0.0, 0.0, 0.0], 0.2), Sphere([0.6, 0.1, 0.0], 0.15, velocity=[0, 0.1, 0])]
    wrapped = [WrappedSphere(s) for s in spheres]
    for mode in MODES:
        p = ModulationParams(combination=mode)
        for _ in range(50):
            x = rng.uniform(-0.6, 1.2, 3)
            goal = rng.uniform(-1, 1, 3)
            a = modulate(x, goal, spheres, p)
            b = modulate(x, goal, wrapped, p)
            np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-12)
            np.testing.assert_allclose(a.weights, b.weights, atol=1e-12)
            assert a.inside == b.inside


def test_library_shapes_skip_only_the_validation_of_the_generic_path() -> None:
    """Boxes, ellipsoids, cylinders and capsules are asked for Γ and normal without
    re-validating x (already checked): the same velocity (to rounding) as through their
    public gamma / normal behind the generic interface."""
    rng = np.random.default_rng(3)
    shapes = [
        swqp.Box([0.3, 0.0, 0.0], [0.1, 0.2, 0.15], velocity=[0.0, 0.05, 0.0]),
        swqp.Ellipsoid([-0.2, 0.3, 0.1], [0.15, 0.1, 0.2]),
        swqp.Cylinder([0.0, -0.3, 0.0], 0.1, 0.2),
        swqp.Capsule([0.1, 0.1, 0.4], 0.08, 0.15),
        Sphere([0.5, 0.4, 0.0], 0.1),
    ]
    wrapped = [WrappedSphere(o) for o in shapes]  # the generic interface, whatever the shape
    for mode in MODES:
        p = ModulationParams(combination=mode)
        for _ in range(60):
            x = rng.uniform(-0.6, 0.8, 3)
            goal = rng.uniform(-1, 1, 3)
            a = modulate(x, goal, shapes, p)
            b = modulate(x, goal, wrapped, p)
            np.testing.assert_allclose(a.velocity, b.velocity, rtol=0.0, atol=1e-12)
            assert a.inside == b.inside
    with pytest.raises(swqp.InvalidInputError):
        modulate(np.zeros(2), np.ones(2), shapes, ModulationParams())


class WrappedProxy:
    """A star-hull proxy seen only through ``gamma`` / ``normal`` (the generic path)."""

    def __init__(self, proxy) -> None:
        self._proxy = proxy
        self.reference_point = proxy.reference_point
        self.velocity = proxy.velocity

    def gamma(self, points: np.ndarray) -> np.ndarray:
        return self._proxy.gamma(points)

    def normal(self, points: np.ndarray) -> np.ndarray:
        return self._proxy.normal(points)


def test_star_hull_fast_path_matches_proxy_gamma_and_normal() -> None:
    from swqp.starworld import StarWorld  # noqa: PLC0415

    spheres = [Sphere([0.4, 0.0, 0.3], 0.1), Sphere([0.4, 0.05, 0.3], 0.1)]  # merged
    far = np.array([0.0, 0.0, 1.0])
    world = StarWorld.build(spheres, robot=far, goal=far)
    proxy = next(p for p in world.proxies if not p.is_exact)
    rng = np.random.default_rng(4)
    points = proxy.reference_point + rng.normal(size=(200, 3)) * 0.2
    # Γ = 1 exactly on the boundary the radial function finds, and the normal points out
    u = rng.normal(size=(100, 3))
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    boundary = proxy.reference_point + proxy.radial(u)[:, None] * u
    np.testing.assert_allclose(proxy.gamma(boundary), 1.0, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", proxy.normal(boundary * 1.0001), u) > 0.0)
    goal = np.array([0.4, 0.5, 0.3])
    for mode in MODES:
        p = ModulationParams(combination=mode)
        for x in points[:50]:
            a = modulate(x, goal, [proxy], p)
            b = modulate(x, goal, [WrappedProxy(proxy)], p)
            np.testing.assert_allclose(a.velocity, b.velocity, atol=1e-12)
            assert a.inside == b.inside


# ---------------------------------------------------------------------- boundary of an obstacle
unit_dir = st.lists(st.floats(-1, 1), min_size=3, max_size=3).filter(
    lambda v: np.linalg.norm(v) > 0.1
)


@settings(max_examples=100, deadline=None)
@given(
    dim=st.sampled_from([2, 3]),
    u=unit_dir,
    g=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
    radius=st.floats(0.05, 0.5),
    mode=st.sampled_from(MODES),
    tail=st.booleans(),
    vel=st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
    moving=st.booleans(),
)
def test_on_boundary_velocity_is_tangent_or_outward(dim, u, g, radius, mode, tail, vel, moving):
    u = np.asarray(u[:dim])
    assume(np.linalg.norm(u) > 0.1)
    n = u / np.linalg.norm(u)
    v_obs = np.asarray(vel[:dim]) if moving else np.zeros(dim)
    center = np.full(dim, 0.3)
    sphere = Sphere(center, radius, velocity=v_obs)
    x = center + radius * n
    goal = np.asarray(g[:dim])
    p = ModulationParams(combination=mode, tail_effect=tail)
    m = modulate(x, goal, [sphere], p)
    assert np.all(np.isfinite(m.velocity))
    # no inward normal component relative to the obstacle
    assert n @ (m.velocity - v_obs) >= -1e-9
    f_rel = m.nominal - v_obs
    tangential = f_rel - (n @ f_rel) * n
    if not moving and np.linalg.norm(tangential) > 1e-6:
        assert np.linalg.norm(m.velocity) > 1e-9


@settings(max_examples=100, deadline=None)
@given(
    u=unit_dir,
    g=st.lists(st.floats(-2, 2), min_size=3, max_size=3),
    axes=st.lists(st.floats(0.05, 0.5), min_size=3, max_size=3),
    mode=st.sampled_from(MODES),
)
def test_on_ellipsoid_boundary_velocity_is_tangent_or_outward(u, g, axes, mode):
    """Reference direction r differs from the normal n here."""
    ell = AxisEllipsoid([0.0, 0.0, 0.0], axes)
    u = np.asarray(u) / np.linalg.norm(u)
    x = u / float(ell.gamma(u)[0])  # on Γ = 1
    n = ell.normal(x)[0]
    m = modulate(x, np.asarray(g), [ell], ModulationParams(combination=mode))
    assert np.all(np.isfinite(m.velocity))
    assert n @ m.velocity >= -1e-9
    assert np.linalg.norm(m.velocity) <= 0.25 + 1e-12


# ---------------------------------------------------------------------- trajectories
def _starts(dim: int) -> list[np.ndarray]:
    """Two starts close to the saddle line (they graze the obstacle), two wide ones."""
    if dim == 2:
        return [np.array(p) for p in ([-1.0, 0.02], [-1.0, -0.01], [-1.0, 0.3], [-0.6, -0.45])]
    return [
        np.array(p)
        for p in ([-1.0, 0.02, 0.01], [-1.0, -0.01, 0.03], [-1.0, 0.3, -0.12], [-0.6, -0.45, 0.1])
    ]


def _goal_behind(shape, dim: int, gamma: float = 1.15) -> np.ndarray:
    """A goal just behind the obstacle (Γ = 1.15 on the +x axis): paths must hug it."""
    u = np.r_[1.0, np.zeros(dim - 1)]
    return shape.reference_point + u / float(shape.gamma(shape.reference_point + u)[0]) * gamma


def _check_around(shape, dim: int, params: ModulationParams, starts=None) -> None:
    goal = _goal_behind(shape, dim)
    closest = np.inf
    for x0 in _starts(dim) if starts is None else starts:
        traj, min_g, _ = integrate(x0, goal, _static([shape]), params)
        assert min_g >= 1.0, f"{shape!r} entered from {x0}: min Γ {min_g}"
        assert np.linalg.norm(traj[-1] - goal) < 2e-3, f"no convergence from {x0}"
        closest = min(closest, min_g)
    assert closest < 1.2  # the test is meaningful: some path grazed the obstacle


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dim", [2, 3])
def test_trajectories_around_a_sphere_are_safe_and_converge(mode: str, dim: int) -> None:
    _check_around(Sphere(np.zeros(dim), 0.3), dim, ModulationParams(combination=mode))


@pytest.mark.parametrize("mode", MODES)
def test_trajectories_around_an_ellipsoid_are_safe_and_converge(mode: str) -> None:
    ell = AxisEllipsoid([0.0, 0.0, 0.0], [0.15, 0.4, 0.25])
    _check_around(ell, 3, ModulationParams(combination=mode))


def _library_shapes() -> list:
    shapes = []
    if hasattr(swqp, "Ellipsoid"):
        rot = np.array([[np.cos(0.4), -np.sin(0.4), 0], [np.sin(0.4), np.cos(0.4), 0], [0, 0, 1]])
        shapes.append(swqp.Ellipsoid([0.0, 0.0, 0.0], [0.15, 0.35, 0.25], rotation=rot))
    if hasattr(swqp, "Box"):
        shapes.append(swqp.Box([0.0, 0.0, 0.0], [0.15, 0.3, 0.2]))
    return shapes


def test_trajectories_around_library_shapes() -> None:
    shapes = _library_shapes()
    if not shapes:
        pytest.skip("swqp.Ellipsoid / swqp.Box not available yet")
    for shape in shapes:
        _check_around(shape, 3, ModulationParams(), starts=_starts(3)[::2])


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize(
    "velocity, center",
    [
        ([0.0, 0.08, 0.0], [-0.1, -0.5, 0.0]),  # crossing the path
        ([0.15, 0.0, 0.0], [-0.8, 0.03, 0.0]),  # head-on at x, almost on the saddle line
        ([0.0, -0.15, 0.0], [0.02, 0.8, 0.0]),
        ([0.3, 0.0, 0.0], [-0.8, 0.0, 0.05]),  # faster than the end effector
    ],
    ids=str,
)
def test_moving_sphere_is_never_entered(mode: str, velocity: list[float], center) -> None:
    """The end effector waits at its goal; a sphere sweeps over it and it must dodge."""
    v, c0 = np.array(velocity), np.array(center)

    def obstacles_at(t: float) -> list[Sphere]:
        return [Sphere(c0 + v * t, 0.25, velocity=v)]

    p = ModulationParams(combination=mode)
    for x0 in ([0.0, 0.0, 0.0], [0.1, 0.05, 0.0]):
        traj, min_g, _ = integrate(x0, [0.0, 0.0, 0.0], obstacles_at, p, t_max=12.0, tol=-1.0)
        assert min_g >= 1.0, f"moving sphere entered from {x0}: min Γ {min_g}"
        assert np.linalg.norm(traj[-1]) < 2e-3  # back at the goal once it has passed
        speeds = np.linalg.norm(np.diff(traj, axis=0), axis=1) / 0.02
        assert speeds.max() <= 0.25 + np.linalg.norm(v) + 1e-6


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("dim", [2, 3])
def test_two_disjoint_spheres(mode: str, dim: int) -> None:
    a = Sphere(np.r_[0.0, 0.3, np.zeros(dim - 2)], 0.22)
    b = Sphere(np.r_[0.1, -0.3, np.zeros(dim - 2)], 0.22)
    goal = np.r_[1.0, np.zeros(dim - 1)]
    p = ModulationParams(combination=mode)
    for x0 in _starts(dim)[1:3]:
        traj, min_g, _ = integrate(x0, goal, _static([a, b]), p)
        assert min_g >= 1.0
        assert np.linalg.norm(traj[-1] - goal) < 2e-3


# ---------------------------------------------------------------------- tail effect
@pytest.mark.parametrize("mode", MODES)
def test_tail_effect_removed_behind_the_obstacle(mode: str) -> None:
    sphere = Sphere([0.0, 0.0, 0.0], 0.3)
    goal = np.array([2.0, 0.0, 0.0])
    for x in ([0.35, 0.0, 0.0], [0.32, 0.1, 0.05], [0.5, -0.2, 0.1]):
        x = np.asarray(x)
        m = modulate(x, goal, [sphere], ModulationParams(combination=mode))
        assert m.is_modulated  # within the cut-off ...
        np.testing.assert_allclose(m.velocity, m.nominal, atol=1e-12)  # ... but unchanged
        with_tail = modulate(
            x, goal, [sphere], ModulationParams(combination=mode, tail_effect=True)
        )
        if mode == "directional":  # the matrix mode rescales to the nominal speed
            assert np.linalg.norm(with_tail.velocity) < np.linalg.norm(m.nominal) - 1e-3


def test_tail_effect_removed_for_a_receding_obstacle() -> None:
    """Relative velocity matters: an obstacle running away from x is not avoided."""
    sphere = Sphere([0.5, 0.0, 0.0], 0.3, velocity=[0.3, 0.0, 0.0])
    x, goal = np.array([0.0, 0.05, 0.0]), np.array([2.0, 0.0, 0.0])
    m = modulate(x, goal, [sphere])
    np.testing.assert_allclose(m.velocity, m.nominal, atol=1e-12)


def test_field_is_continuous_where_tail_removal_switches_on() -> None:
    sphere = Sphere([0.0, 0.0], 0.3)
    goal = np.array([2.0, 0.0])
    angles = np.linspace(np.pi / 2 - 0.3, np.pi / 2 + 0.3, 601)  # across n.f = 0
    vs = np.array(
        [modulate(0.4 * np.array([np.cos(a), np.sin(a)]), goal, [sphere]).velocity for a in angles]
    )
    steps = np.linalg.norm(np.diff(vs, axis=0), axis=1)
    assert steps.max() < 20 * np.median(steps) + 1e-6


# ---------------------------------------------------------------------- tangent basis
def test_tangent_basis_is_orthonormal_and_continuous_across_plus_z() -> None:
    prev = None
    for phi in np.linspace(-0.2, 0.2, 401):
        for dim in (3,):
            n = np.array([np.sin(phi), 0.3 * np.sin(phi), np.cos(phi)])
            n /= np.linalg.norm(n)
            t = tangent_basis(n)
            assert t.shape == (dim, dim - 1)
            np.testing.assert_allclose(t.T @ t, np.eye(dim - 1), atol=1e-12)
            np.testing.assert_allclose(n @ t, 0.0, atol=1e-12)
            if prev is not None:
                assert np.abs(t - prev).max() < 0.01
            prev = t
    for n in ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [1.0, 0.0], [0.0, 1.0, 0.0, 0.0]):
        t = tangent_basis(np.asarray(n))
        np.testing.assert_allclose(np.asarray(n) @ t, 0.0, atol=1e-12)


def test_closed_form_equals_huber_edeinv() -> None:
    """modulate uses M v = λe v + (λr - λe)(n.v/n.r) r; it must equal E D E^-1 v."""
    rng = np.random.default_rng(3)
    ell = AxisEllipsoid([0.0, 0.0, 0.0], [0.2, 0.35, 0.3])
    p = ModulationParams(attractor_gain=0.01, tail_effect=True)
    checked = 0
    for _ in range(200):
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        x = u / float(ell.gamma(u)[0]) * rng.uniform(1.01, 1.7)
        goal = rng.uniform(-1, 1, 3)
        m = modulate(x, goal, [ell], p)
        if m.nominal_weight > 0.0:
            continue
        r = x / np.linalg.norm(x)
        n = ell.normal(x)[0]
        if n @ r < 0.05:
            continue
        expected = modulation_matrix(r, n, float(m.gammas[0])) @ m.nominal
        np.testing.assert_allclose(m.velocity, expected, atol=1e-14)
        checked += 1
    assert checked > 50


def test_modulated_velocity_continuous_as_normal_sweeps_across_plus_z() -> None:
    sphere = Sphere([0.0, 0.0, 0.0], 0.3)
    goal = np.array([0.4, 0.2, -1.0])  # nominal roughly along -z: into the top of the sphere
    phis = np.linspace(-0.1, 0.1, 401)
    vs = np.array(
        [
            modulate(0.36 * np.array([np.sin(p), 0.0, np.cos(p)]), goal, [sphere]).velocity
            for p in phis
        ]
    )
    steps = np.linalg.norm(np.diff(vs, axis=0), axis=1)
    assert steps.max() < 2.0 * 0.25 * (phis[1] - phis[0]) * 10  # Lipschitz-like, no jump


# ---------------------------------------------------------------------- workspace boundary
def test_workspace_boundary_gamma_normal_distance() -> None:
    b = WorkspaceBoundary([0.0, 0.0, 0.5], 0.8)
    pts = np.array([[0.4, 0.0, 0.5], [0.0, 0.8, 0.5], [0.0, 0.0, 1.5]])
    np.testing.assert_allclose(b.gamma(pts), [2.0, 1.0, 0.8])
    np.testing.assert_allclose(b.normal(pts)[0], [-1.0, 0.0, 0.0])
    np.testing.assert_allclose(b.distance(pts), [0.4, 0.0, -0.2])
    assert b.gamma([0.0, 0.0, 0.5])[0] == np.inf
    assert list(b.contains(pts)) == [True, True, False]
    e = WorkspaceBoundary([0.0, 0.0], axes=[1.0, 0.5])
    np.testing.assert_allclose(e.gamma([[0.0, 0.25], [0.5, 0.0]]), [2.0, 2.0])
    # conservative distance for the ellipsoid: never above the true one
    assert e.distance([[0.0, 0.25]])[0] <= 0.25 + 1e-12


@pytest.mark.parametrize("mode", MODES)
def test_trajectory_stays_inside_workspace_boundary(mode: str) -> None:
    boundary = WorkspaceBoundary([0.0, 0.0, 0.3], 0.8)
    sphere = Sphere([0.3, 0.0, 0.3], 0.15)
    p = ModulationParams(combination=mode)
    for x0, goal in (
        ([0.0, 0.0, 0.3], [2.0, 0.5, 0.3]),  # goal out of reach
        ([-0.3, 0.2, 0.4], [1.5, -1.0, 1.5]),
        ([0.0, 0.1, 0.3], [0.6, 0.0, 0.3]),  # reachable goal behind an obstacle
    ):
        traj, min_g, min_b = integrate(x0, goal, _static([sphere]), p, boundary, t_max=10.0)
        assert min_b >= 1.0, f"left the workspace from {x0}: min Γ_b {min_b}"
        assert min_g >= 1.0
    assert np.linalg.norm(traj[-1] - np.array(goal)) < 2e-3


def test_outside_workspace_boundary_points_back_in() -> None:
    boundary = WorkspaceBoundary([0.0, 0.0, 0.0], 0.8)
    m = modulate([1.0, 0.0, 0.0], [2.0, 0.0, 0.0], [], boundary=boundary)
    assert m.outside_boundary and m.boundary_weight == 1.0
    np.testing.assert_allclose(m.velocity, [-0.25, 0.0, 0.0])


# ---------------------------------------------------------------------- edge cases
def test_inside_an_obstacle_escapes_along_the_normal() -> None:
    sphere = Sphere([0.0, 0.0, 0.0], 0.3, velocity=[0.0, 0.0, 0.1])
    m = modulate([0.1, 0.0, 0.0], [1.0, 1.0, 1.0], [Sphere([2, 2, 2], 0.1), sphere])
    assert m.inside == 1 and m.weights[1] == 1.0
    np.testing.assert_allclose(m.velocity, [0.25, 0.0, 0.1])
    at_ref = modulate([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [Sphere([0.0, 0.0, 0.0], 0.3)])
    assert at_ref.inside == 0 and np.all(np.isfinite(at_ref.velocity))
    assert np.isclose(np.linalg.norm(at_ref.velocity), 0.25)
    ell = AxisEllipsoid([0.0, 0.0], [0.3, 0.1])
    m = modulate([0.0, 0.05], [1.0, 0.0], [ell])
    np.testing.assert_allclose(m.velocity, [0.0, 0.25])


@pytest.mark.parametrize("mode", MODES)
def test_at_goal_velocity_is_zero(mode: str) -> None:
    goal = np.array([0.35, 0.0, 0.0])
    m = modulate(goal, goal, [Sphere([0.0, 0.0, 0.0], 0.3)], ModulationParams(combination=mode))
    np.testing.assert_array_equal(m.velocity, 0.0)


@settings(max_examples=100, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(1, 7),
    dim=st.sampled_from([2, 3]),
    mode=st.sampled_from(MODES),
    moving=st.booleans(),
)
def test_speed_bounded_and_finite_in_random_scenes(seed, count, dim, mode, moving):
    rng = np.random.default_rng(seed)
    spheres: list[Sphere] = []
    while len(spheres) < count:  # disjoint spheres
        c, r = rng.uniform(-1, 1, dim), rng.uniform(0.05, 0.3)
        if all(np.linalg.norm(c - s.center) > r + s.radius for s in spheres):
            v = rng.uniform(-0.2, 0.2, dim) if moving else None
            spheres.append(Sphere(c, r, velocity=v))
    x = rng.uniform(-1.2, 1.2, dim)
    goal = rng.uniform(-1.2, 1.2, dim)
    p = ModulationParams(combination=mode)
    m = modulate(x, goal, spheres, p)
    assert isinstance(m, Modulation)
    assert np.all(np.isfinite(m.velocity))
    v_max = max(np.linalg.norm(s.velocity) for s in spheres)
    assert np.linalg.norm(m.velocity) <= p.max_speed_mps + v_max + 1e-12
    assert np.all(m.weights >= 0.0) and 0.0 <= m.nominal_weight <= 1.0
    assert np.isclose(m.weights.sum() + m.nominal_weight, 1.0)


def test_weight_goes_to_one_at_contact() -> None:
    a, b = Sphere([0.0, 0.0], 0.3), Sphere([0.8, 0.0], 0.3)
    for eps in (1e-2, 1e-4, 1e-8):
        m = modulate([0.3 + eps, 0.0], [0.4, 1.0], [a, b])
        assert m.weights[0] > 1.0 - 10 * eps
    m = modulate([0.3, 0.0], [0.4, 1.0], [a, b])
    assert m.weights[0] == 1.0 and m.nominal_weight == 0.0


# ---------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "x, goal, obstacles",
    [
        ([np.nan, 0.0, 0.0], [1.0, 0.0, 0.0], []),
        ([0.0, 0.0, 0.0], [1.0, np.inf, 0.0], []),
        ([0.0, 0.0, 0.0], [1.0, 0.0], []),
        ([[0.0, 0.0, 0.0]], [1.0, 0.0, 0.0], []),
        ("abc", [1.0, 0.0, 0.0], []),
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [Sphere([1.0, 1.0], 0.2)]),
        ([0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [object()]),
    ],
)
def test_bad_input_raises(x, goal, obstacles) -> None:
    with pytest.raises(InvalidInputError):
        modulate(x, goal, obstacles)


def test_bad_params_and_boundary_raise() -> None:
    for kwargs in (
        {"max_speed_mps": -1.0},
        {"attractor_gain": 0.0},
        {"reactivity": np.nan},
        {"cutoff_gamma": 1.0},
        {"cutoff_blend": 0.0},
        {"tail_blend": 2.0},
        {"weight_power": 0.5},
        {"combination": "sum"},
    ):
        with pytest.raises(InvalidInputError):
            ModulationParams(**kwargs)
    with pytest.raises(InvalidInputError):
        WorkspaceBoundary([0.0, 0.0, 0.0])
    with pytest.raises(InvalidInputError):
        WorkspaceBoundary([0.0, 0.0, 0.0], axes=[1.0, -1.0, 1.0])
    with pytest.raises(InvalidInputError):
        modulate([0.0, 0.0], [1.0, 0.0], [], boundary=WorkspaceBoundary([0.0, 0.0, 0.0], 1.0))


def test_boundary_alone_without_obstacles_modulates():
    """Regression: an active workspace boundary with an empty obstacle list."""
    from swqp.modulation import ModulationParams, modulate
    from swqp.workspace import WorkspaceBoundary

    boundary = WorkspaceBoundary(np.zeros(3), radius=1.0)
    x = np.array([0.8, 0.0, 0.0])
    result = modulate(x, np.array([2.0, 0.0, 0.0]), [], ModulationParams(), boundary=boundary)
    assert np.all(np.isfinite(result.velocity))
    assert result.velocity[0] < result.nominal[0]


def test_read_only_or_strided_points_compile_nothing():
    """modulate takes a read-only or strided x or goal as a copy (the compiled kernels
    are loaded for C-ordered writable arrays; another layout would compile them again
    inside the call), with the same velocity."""
    from swqp._compile import kernel_modules

    def signatures():
        return {
            (m.__name__, name): len(f.signatures)
            for m in kernel_modules()
            for name, f in vars(m).items()
            if hasattr(f, "signatures")
        }

    spheres = [Sphere([0.4, 0.0, 0.4], 0.1), Sphere([0.45, 0.05, 0.4], 0.1)]
    x, goal = np.array([0.25, 0.0, 0.41]), np.array([0.6, 0.1, 0.4])
    world = swqp.StarWorld.build(spheres, robot=x[None, :], goal=goal)
    sets = (spheres, world.proxies)
    for s in sets:  # the first call of a layout loads its kernels
        modulate(x, goal, s)
    want = [modulate(x, goal, s).velocity for s in sets]
    before = signatures()
    strided = np.zeros((3, 2))
    strided[:, 1] = x
    read_only = np.frombuffer(goal.tobytes())
    for s, v in zip(sets, want, strict=True):
        assert np.array_equal(modulate(strided[:, 1], read_only, s).velocity, v)
    assert signatures() == before
