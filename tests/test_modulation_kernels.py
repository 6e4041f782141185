"""The compiled modulation kernels agree with the numpy computations they replace.

* :func:`hull_gamma_normal` (behind :meth:`Proxy.gamma_normal_at`) against
  :meth:`Proxy._gamma_normal_at_vectorised` and the batch :meth:`Proxy.gamma` /
  :meth:`Proxy.normal`, on the hull proxies of random star worlds, at the reference
  point, and on a ray that never exits;
* :func:`set_gammas` against :func:`_set_gammas_vectorised`;
* :func:`modulate_sets` against :func:`_modulate_sets_vectorised` on random rows
  (contact, tilted reference directions, a still or antipodal direction, the
  boundary), every combination option;
* :func:`modulate` on star worlds through the kernels and through the numpy path;
* an obstacle returning non-finite values still raises :class:`InvalidInputError`;
* after :func:`warm_up`, production calls compile nothing more.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_starworld_scenes import random_scene

import swqp
import swqp.modulation as modulation
from swqp import InvalidInputError, Sphere
from swqp import _modulation_kernels as kernels
from swqp.modulation import ModulationParams, WorkspaceBoundary, modulate
from swqp.starworld import StarWorld
from swqp.starworld.hull import _NORMAL_SMOOTHING, Proxy

SETTINGS = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def _hull_proxies(seed: int, dim: int) -> list[Proxy]:
    obstacles, robot, goal = random_scene(seed, dim, 6, spread=0.3)
    world = StarWorld.build(obstacles, robot=robot, goal=goal)
    return [p for p in world.proxies if not p.is_exact]


def _hull_proxy(A: np.ndarray, b: np.ndarray, reference: np.ndarray) -> Proxy:
    """A hull proxy straight from its pieces (no star-world construction)."""
    dim = reference.shape[0]
    return Proxy(
        members=(0,),
        kernel_points=np.tile(reference, (dim + 1, 1)),
        reference_point=reference,
        member_velocities=np.zeros((1, dim)),
        shrink=(0.0,),
        base_b=b[:, :0].copy(),
        ball=(reference.copy(), 1.0),
        A=A,
        b=b,
    )


# ------------------------------------------------------------------ hull ray cast
@pytest.mark.parametrize("dim", [2, 3])
@settings(max_examples=10, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1))
def test_hull_gamma_normal_matches_numpy(dim: int, seed: int) -> None:
    proxies = _hull_proxies(seed, dim)
    rng = np.random.default_rng(seed)
    for proxy in proxies:
        ref = proxy.reference_point
        scale = proxy.bounding_radius
        points = ref + rng.normal(size=(60, dim)) * rng.uniform(0.1, 2.0, (60, 1)) * scale
        for x in np.vstack([points, ref[None, :]]):
            g, n = proxy.gamma_normal_at(x)
            g_ref, n_ref = proxy._gamma_normal_at_vectorised(x)
            assert g == pytest.approx(g_ref, rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(n, n_ref, rtol=0.0, atol=1e-12)
            # and the batch queries (the definitions)
            assert g == pytest.approx(proxy.gamma(x[None, :])[0], rel=1e-12, abs=1e-12)
            np.testing.assert_allclose(n, proxy.normal(x[None, :])[0], rtol=0.0, atol=1e-12)
            assert np.linalg.norm(n) == pytest.approx(1.0, abs=1e-12)


def test_hull_gamma_normal_at_the_reference_point_is_zero() -> None:
    proxy = _hull_proxies(3, 3)[0]
    g, n = proxy.gamma_normal_at(proxy.reference_point.copy())
    assert g == 0.0
    np.testing.assert_allclose(n, proxy.normal(proxy.reference_point[None, :])[0], atol=1e-12)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")  # numpy: inf - inf
def test_hull_ray_that_never_exits_takes_the_general_path() -> None:
    # one piece, a half space {y : -y_0 <= 1} and a slab in y_1: unbounded along +x
    A = np.array([[[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]]])
    b = np.ones((1, 3))
    proxy = _hull_proxy(A, b, np.zeros(3))
    x = np.array([0.7, 0.0, 0.0])
    g_kernel, _, exits = kernels.hull_gamma_normal(
        proxy._A, proxy._slack, x - proxy.reference_point, _NORMAL_SMOOTHING
    )
    assert not exits and np.isnan(g_kernel)
    g, n = proxy.gamma_normal_at(x)
    assert g == proxy.gamma(x[None, :])[0] == 0.0  # rho = inf
    np.testing.assert_array_equal(n, proxy.normal(x[None, :])[0])
    # Γ = 0 reads as inside: the modulation escapes, finite, away from x_r
    out = modulate(x, np.array([2.0, 0.0, 0.0]), [proxy])
    assert out.inside == 0
    assert np.all(np.isfinite(out.velocity)) and out.velocity[0] > 0.0
    # along -x it does exit, at the face y_0 = -1
    g, n = proxy.gamma_normal_at(-x)
    assert g == pytest.approx(0.7)
    np.testing.assert_allclose(n, [-1.0, 0.0, 0.0], atol=1e-12)


# ------------------------------------------------------------------ sphere Γ
def test_set_gammas_matches_numpy() -> None:
    rng = np.random.default_rng(5)
    for k in (1, 3, 9):
        x = rng.normal(size=3)
        reference = rng.normal(size=(k, 3))
        velocity = rng.normal(size=(k, 3))
        radius = rng.uniform(0.05, 0.5, k)
        given = rng.uniform(size=k) < 0.4
        gamma = np.where(given, rng.uniform(1.0, 4.0, k), 0.0)
        g_ref = gamma.copy()
        rel, finite = kernels.set_gammas(x, reference, velocity, radius, given, gamma)
        rel_ref, finite_ref = modulation._set_gammas_vectorised(
            x, reference, velocity, radius, given, g_ref
        )
        np.testing.assert_allclose(rel, rel_ref, rtol=0.0, atol=1e-15)
        np.testing.assert_allclose(gamma, g_ref, rtol=1e-15)
        assert finite and finite_ref
        if given.any():
            i = int(np.flatnonzero(given)[0])
            for field in (gamma, velocity):
                bad = field.copy()
                bad.reshape(k, -1)[i, 0] = np.nan
                args = (gamma, bad) if field is velocity else (bad, velocity)
                assert not kernels.set_gammas(x, reference, args[1], radius, given, args[0])[1]
                assert not modulation._set_gammas_vectorised(
                    x, reference, args[1], radius, given, args[0].copy()
                )[1]


# ------------------------------------------------------------------ combination
def _rows(seed: int, dim: int) -> tuple:
    """Random arguments of modulate_sets: k sets (some beyond the cut-off), a boundary."""
    rng = np.random.default_rng(seed)
    k = int(rng.integers(1, 16))
    rel = rng.normal(size=(k, dim))
    r = rel / np.linalg.norm(rel, axis=1, keepdims=True)
    normal = r + rng.normal(scale=0.6, size=(k, dim))
    flat = rng.uniform(size=k) < 0.2  # n.r below its floor: the reference direction tilts
    normal[flat] = -r[flat] + 0.02 * rng.normal(size=(int(flat.sum()), dim))
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    own = rng.uniform(size=k) < (0.0 if rng.uniform() < 0.3 else 0.6)
    gamma = rng.uniform(1.0, 7.0, k)
    if rng.uniform() < 0.15:
        gamma[int(rng.integers(k))] = 1.0  # contact
    velocity = np.where(rng.uniform(size=(k, 1)) < 0.4, rng.normal(scale=0.2, size=(k, dim)), 0.0)
    f = rng.normal(scale=0.2, size=dim)
    cutoff = float(rng.uniform(2.0, 6.0))
    case = rng.uniform()
    if case < 0.1:
        f[:] = 0.0  # at the goal: the base direction is the weighted mean
    elif case < 0.25:
        # a set ahead along f, moving at -3 f: u = (1 - 1/2) 4 f, so xdot = -f (antipodal)
        i = int(rng.integers(k))
        rel[i], normal[i], own[i] = -f, -f / np.linalg.norm(f), True
        gamma[i], velocity[i], cutoff = 2.0, -3.0 * f, 6.0
    b_direction = rng.normal(size=dim)
    b_normal = -b_direction / np.linalg.norm(b_direction)
    b_gamma = rng.uniform(0.9, 2.0) if rng.uniform() < 0.6 else np.inf
    return f, rel, normal, own, gamma, velocity, cutoff, b_direction, b_normal, b_gamma, 1.5


@pytest.mark.filterwarnings("ignore:divide by zero:RuntimeWarning")  # numpy: a still row
@SETTINGS
@given(
    seed=st.integers(0, 2**31 - 1),
    dim=st.sampled_from([2, 3]),
    combination=st.sampled_from(["directional", "matrix"]),
    tail_effect=st.booleans(),
    reactivity=st.sampled_from([1.0, 2.0]),
    weight_power=st.sampled_from([2.0, 3.0]),
)
def test_modulate_sets_matches_numpy(
    seed: int, dim: int, combination: str, tail_effect: bool, reactivity: float, weight_power: float
) -> None:
    params = ModulationParams(
        combination=combination,
        tail_effect=tail_effect,
        reactivity=reactivity,
        weight_power=weight_power,
    )
    args = _rows(seed, dim)
    velocity, weights, w0, wb, finite = kernels.modulate_sets(
        *args, *modulation._kernel_params(params)
    )
    v_ref, w_ref, w0_ref, wb_ref, finite_ref = modulation._modulate_sets_vectorised(*args, params)
    assert finite and finite_ref
    np.testing.assert_allclose(velocity, v_ref, rtol=0.0, atol=1e-12)
    np.testing.assert_allclose(weights, w_ref, rtol=0.0, atol=1e-13)
    assert w0 == pytest.approx(w0_ref, abs=1e-13)
    assert wb == pytest.approx(wb_ref, abs=1e-13)


def test_modulate_sets_flags_a_non_finite_normal_it_reads() -> None:
    params = ModulationParams()
    f, rel, normal, own, gamma, velocity, cutoff, bd, bn, bg, bc = _rows(1, 3)
    own[:] = True
    gamma[0], gamma[1:] = 2.0, 10.0 * cutoff  # row 0 within the cut-off, the rest beyond
    for row, read in ((1, False), (0, True)):
        bad = normal.copy()
        bad[row, 1] = np.nan
        args = (f, rel, bad, own, gamma, velocity, cutoff, bd, bn, bg, bc)
        assert kernels.modulate_sets(*args, *modulation._kernel_params(params))[4] is not read
        assert modulation._modulate_sets_vectorised(*args, params)[4] is not read


# ------------------------------------------------------------------ modulate end to end
@pytest.mark.parametrize("combination", ["directional", "matrix"])
@settings(max_examples=12, deadline=None, derandomize=True)
@given(seed=st.integers(0, 2**31 - 1))
def test_star_world_modulation_matches_the_numpy_path(combination: str, seed: int) -> None:
    obstacles, robot, goal = random_scene(seed, 3, 6, spread=0.3)
    world = StarWorld.build(obstacles, robot=robot, goal=goal)
    sets = [p.obstacle if p.obstacle is not None else p for p in world.proxies]
    boundary = WorkspaceBoundary(robot[0] + 0.1, radius=1.0)
    params = ModulationParams(combination=combination)
    rng = np.random.default_rng(seed)
    for x in robot[0] + rng.normal(scale=0.3, size=(25, 3)):
        fast = modulate(x, goal, sets, params, boundary=boundary)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(modulation, "_COMPILED", False)  # the numpy path
            patch.setattr(Proxy, "gamma_normal_at", Proxy._gamma_normal_at_vectorised)
            reference = modulate(x, goal, sets, params, boundary=boundary)
        np.testing.assert_allclose(fast.gammas, reference.gammas, rtol=1e-12)
        np.testing.assert_allclose(fast.velocity, reference.velocity, rtol=0.0, atol=1e-12)
        np.testing.assert_allclose(fast.weights, reference.weights, rtol=0.0, atol=1e-13)
        assert fast.inside == reference.inside
        assert fast.boundary_weight == pytest.approx(reference.boundary_weight, abs=1e-13)


class _Broken:
    """A star-shaped set whose answers can be made non-finite, one at a time."""

    def __init__(self, gamma: float, normal: list[float], velocity: list[float]) -> None:
        self.reference_point = np.array([0.5, 0.0, 0.0])
        self.velocity = np.array(velocity)
        self._gamma = gamma
        self._normal = np.array(normal)

    def gamma(self, points: np.ndarray) -> np.ndarray:
        return np.full(len(points), self._gamma)

    def normal(self, points: np.ndarray) -> np.ndarray:
        return np.tile(self._normal, (len(points), 1))


@pytest.mark.parametrize(
    ("gamma", "normal", "velocity"),
    [
        (np.nan, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        (np.inf, [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]),
        (2.0, [np.nan, 0.0, 0.0], [0.0, 0.0, 0.0]),
        (2.0, [1.0, 0.0, 0.0], [0.0, np.inf, 0.0]),
    ],
)
@pytest.mark.parametrize("numpy_path", [False, True], ids=["kernel", "numpy"])
def test_non_finite_answers_raise(gamma, normal, velocity, numpy_path: bool) -> None:
    sets = [Sphere([-0.5, 0.0, 0.0], 0.1), _Broken(gamma, normal, velocity)]
    with pytest.MonkeyPatch.context() as patch:
        if numpy_path:
            patch.setattr(modulation, "_COMPILED", False)
        with pytest.raises(InvalidInputError, match="non-finite"):
            modulate(np.zeros(3), np.array([0.0, 1.0, 0.0]), sets)


def test_a_non_finite_normal_beyond_the_cut_off_is_never_read() -> None:
    far = _Broken(50.0, [np.nan, 0.0, 0.0], [0.0, 0.0, 0.0])
    out = modulate(np.zeros(3), np.array([0.0, 1.0, 0.0]), [Sphere([0.3, 0, 0], 0.1), far])
    assert np.all(np.isfinite(out.velocity)) and out.weights[1] == 0.0


# ------------------------------------------------------------------ warm-up
def test_warm_up_compiles_every_signature_production_uses() -> None:
    """After a Controller is made, its ticks compile nothing (both kernel modules, a
    scene of every shape: spheres in a hull proxy, a box, an ellipsoid, a cylinder)."""
    import swqp._kernels as step_kernels

    kernels.warm_up()
    step_kernels.warm_up()
    compiled = [
        k
        for module in (kernels, step_kernels)
        for k in vars(module).values()
        if hasattr(k, "signatures")
    ]
    assert len(compiled) >= 9
    before = [set(k.signatures) for k in compiled]
    robot = swqp.Panda()
    obstacles = [
        Sphere([0.45, 0.0, 0.45], 0.08),
        Sphere([0.45, 0.12, 0.45], 0.08),  # overlaps the first: a hull proxy
        Sphere([0.3, -0.3, 0.6], 0.05),
        swqp.Box([0.3, 0.3, 0.3], [0.05, 0.05, 0.05]),
        swqp.Ellipsoid([0.3, -0.3, 0.4], [0.05, 0.08, 0.1]),
        swqp.Cylinder([0.2, -0.4, 0.3], 0.05, 0.1),
    ]
    for mode in ("starworld", "raw"):
        ctrl = swqp.Controller(robot, mode=mode)
        q = robot.q_neutral if hasattr(robot, "q_neutral") else (robot.q_min + robot.q_max) / 2
        goal = np.array([0.45, 0.1, 0.3])
        for _ in range(5):
            cmd = ctrl.step(q, goal, obstacles, 0.01)
            q = np.clip(q + 0.01 * cmd.qdot, robot.q_min, robot.q_max)
    assert [set(k.signatures) for k in compiled] == before


def test_the_kernels_constants_are_the_modulations() -> None:
    """numba freezes globals at compile time, so the kernels keep copies of three
    constants of swqp.modulation: they must stay equal."""
    for name in ("_MIN_NORMAL_DOT_REFERENCE", "_CONTACT_EPS", "_TINY_SPEED"):
        assert getattr(kernels, name) == getattr(modulation, name), name
