"""The compiled shadow-clearance walks of boxes and ellipsoids give the numpy results.

:mod:`swqp.starworld._shadow_kernels` computes, row by row, the walk starts of
:meth:`ObstacleTable.polar_starts`, the clearances of :func:`capped_clearance` and
:func:`shadow_clearance` and the certificates of :meth:`CappedClearance.direction`;
the numpy code (``COMPILED = False``) is the reference. Both are run on twin tables
(the starts are cached per table) of random box, ellipsoid and mixed clusters in
2-D and 3-D, and on near-degenerate points (on a face, just outside it, a candidate
at an excluded point). Every certificate is checked with the numpy support function.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_starworld_scenes import random_scene

import swqp
from swqp.starworld import StarWorld, _shadow_kernels, kernel, scene, shadow_clearance
from swqp.starworld.directions import direction_set
from swqp.starworld.kernel import _POLAR_TOL, _polar_ok, capped_clearance
from swqp.starworld.scene import ObstacleTable

#: (dimension, shape kinds) of the clusters the kernels serve
FAMILIES = [
    (2, ["box"]),
    (3, ["box"]),
    (2, ["ellipsoid"]),
    (3, ["ellipsoid"]),
    (2, ["box", "ellipsoid"]),
    (3, ["box", "ellipsoid"]),
]
ATOL = 1e-12


def _twin_tables(
    obstacles: list[swqp.Obstacle], excluded: np.ndarray, same_starts: bool = False
) -> tuple[ObstacleTable, ObstacleTable]:
    """Two tables of the same obstacles and points, for the compiled and the numpy path.

    With ``same_starts`` the numpy table gets the compiled walk starts (compared in
    their own test): a start that differs in its last bit (the Newton normal of an
    ellipsoid) moves the end of a near-antipodal arc (``u0`` almost ``-z/|z|``, the
    chord through the origin) ~1e4 times more, so the walks are compared from equal
    starts.
    """
    dirs = direction_set(excluded.shape[1])
    tables = (ObstacleTable(obstacles, dirs), ObstacleTable(obstacles, dirs))
    for t in tables:
        t.bind_excluded(excluded)
    if same_starts:
        fast, ref = tables
        u0, g0 = fast.polar_starts(np.arange(len(obstacles)))
        ref.polar_starts(np.arange(len(obstacles)))  # allocates the cache
        ref._polar_u0[...] = u0
        ref._polar_g0[...] = g0
    return tables


def _both(monkeypatch: pytest.MonkeyPatch, fn, fast_table, ref_table):  # type: ignore[no-untyped-def]
    """fn(table) on the compiled path and on the numpy path."""
    fast = fn(fast_table)
    with monkeypatch.context() as patch:
        patch.setattr(_shadow_kernels, "COMPILED", False)
        ref = fn(ref_table)
    return fast, ref


def _scene(dim: int, kinds: list[str], seed: int) -> tuple[list[swqp.Obstacle], np.ndarray]:
    obstacles, robot, goal = random_scene(seed, dim, 2 + seed % 6, kinds, robot_points=10)
    return obstacles, np.vstack([robot, goal[None, :]])


def _degenerate_scene(dim: int) -> tuple[list[swqp.Obstacle], np.ndarray]:
    """A rotated box and an ellipsoid with excluded points on, near and off their surfaces."""
    rot = np.array([[np.cos(0.4), -np.sin(0.4)], [np.sin(0.4), np.cos(0.4)]])
    if dim == 3:
        rot = np.block([[rot, np.zeros((2, 1))], [np.zeros((1, 2)), np.ones((1, 1))]])
    box = swqp.Box(np.zeros(dim), np.full(dim, 0.2), rotation=rot)
    ell = swqp.Ellipsoid(np.r_[0.6, np.zeros(dim - 1)], np.linspace(0.1, 0.25, dim), rotation=rot)
    face = rot[:, 0]  # the box's +x face normal
    edge = rot @ np.r_[1.0, 1.0, np.zeros(dim - 2)][:dim]  # a corner direction
    top = ell.center + 0.25 * rot[:, dim - 1] if dim == 3 else ell.center + 0.25 * rot[:, 1]
    excluded = np.array(
        [
            0.2 * face,  # on the face: not outside
            (0.2 + 2e-9) * face,  # just outside it (by the classification tolerance)
            (0.2 + 1e-6) * face + 0.1 * rot[:, 1],
            0.2 * edge * (1.0 + 1e-7),  # beyond a corner
            top * (1.0 + 1e-8),
            np.r_[0.35, 0.4, np.zeros(dim - 2)][:dim],
        ]
    )
    return [box, ell], excluded


def _candidates(table: ObstacleTable, rng: np.random.Generator) -> np.ndarray:
    x = table.excluded
    dim = table.dim
    near = x[rng.integers(x.shape[0], size=12)] + rng.normal(scale=0.03, size=(12, dim))
    far = rng.uniform(-1.5, 1.5, size=(8, dim))
    return np.vstack([near, x[:2], table.centers, far])  # x[:2]: z = 0 for those pairs


def _cases() -> list[tuple[str, int, list[str], int]]:
    cases = [("random", dim, kinds, seed) for dim, kinds in FAMILIES for seed in range(8)]
    return cases + [("degenerate", dim, ["box", "ellipsoid"], 0) for dim in (2, 3)]


def _make(case: str, dim: int, kinds: list[str], seed: int):  # type: ignore[no-untyped-def]
    obstacles, excluded = _scene(dim, kinds, seed) if case == "random" else _degenerate_scene(dim)
    return obstacles, excluded


def test_the_kernels_constants_are_the_modules() -> None:
    """numba freezes globals at compile time: the copies must stay equal."""
    assert (_shadow_kernels.BOX, _shadow_kernels.ELLIPSOID) == (scene.BOX, scene.ELLIPSOID)
    assert _shadow_kernels._NEWTON_STEPS == scene._NEWTON_STEPS
    for name in ("_POLAR_TOL", "_ARC_STEPS", "_SKIP_MARGIN"):
        assert getattr(_shadow_kernels, name) == getattr(kernel, name), name


@pytest.mark.parametrize(("case", "dim", "kinds", "seed"), _cases())
def test_compiled_polar_starts_are_the_numpy_ones(
    monkeypatch: pytest.MonkeyPatch, case: str, dim: int, kinds: list[str], seed: int
) -> None:
    """Normals (box closed form, ellipsoid Newton) and g0 at every excluded point."""
    obstacles, excluded = _make(case, dim, kinds, seed)
    fast_t, ref_t = _twin_tables(obstacles, excluded)
    idx = np.arange(len(obstacles))
    (u_f, g_f), (u_r, g_r) = _both(monkeypatch, lambda t: t.polar_starts(idx), fast_t, ref_t)
    np.testing.assert_allclose(u_f, u_r, rtol=0, atol=ATOL)
    np.testing.assert_allclose(g_f, g_r, rtol=0, atol=ATOL)
    ok = g_r <= -_POLAR_TOL
    np.testing.assert_array_equal(g_f <= -_POLAR_TOL, ok)
    assert ok.any()
    if case == "degenerate":
        assert not ref_t.outside[0, 0] and ref_t.outside[0, 1]  # on the face; just off it


def _certified(table: ObstacleTable, members: np.ndarray, u: np.ndarray, ok: np.ndarray) -> bool:
    """Every certificate u[p, q] of a certified start is in the polar cone (numpy test)."""
    pi, qi = np.nonzero(ok)
    return bool(_polar_ok(table, members[pi], u[pi, qi], table.excluded[qi]).all())


@pytest.mark.parametrize(("case", "dim", "kinds", "seed"), _cases())
@pytest.mark.parametrize("cap", [0.01, 10.0])
def test_compiled_capped_clearance_is_the_numpy_one(
    monkeypatch: pytest.MonkeyPatch, case: str, dim: int, kinds: list[str], seed: int, cap: float
) -> None:
    """Same clearances (the cap of 10 m walks every triple), validity and certificates;
    every certificate passes the exact numpy test, and the clearance of a candidate is
    the smallest ``u.z`` of its certificates wherever that can limit a radius."""
    obstacles, excluded = _make(case, dim, kinds, seed)
    fast_t, ref_t = _twin_tables(obstacles, excluded, same_starts=True)
    members = np.arange(len(obstacles))
    cand = _candidates(fast_t, np.random.default_rng(seed))
    fast, ref = _both(monkeypatch, lambda t: capped_clearance(t, members, cand, cap), fast_t, ref_t)
    np.testing.assert_array_equal(fast.valid, ref.valid)
    limit = 2.0 * cap
    np.testing.assert_allclose(
        np.minimum(fast.clearance, limit), np.minimum(ref.clearance, limit), rtol=0, atol=ATOL
    )
    ok = fast._ok0
    z = cand[None, :, :] - excluded[:, None, :]  # (q, c, n)
    for w in range(cand.shape[0]):
        u = fast.direction(w)
        with monkeypatch.context() as patch:
            patch.setattr(_shadow_kernels, "COMPILED", False)
            u_ref = ref.direction(w)
        np.testing.assert_allclose(u, u_ref, rtol=0, atol=ATOL)
        assert _certified(fast_t, members, u, ok)
        value = np.where(fast.valid, np.einsum("pqn,qn->pq", u, z[:, w]), np.inf)
        value = np.where(ok | ~fast.valid, value, -np.inf)
        expect = min(float(value.min()), limit)
        assert abs(min(float(fast.clearance[w]), limit) - expect) <= ATOL


@pytest.mark.parametrize(("case", "dim", "kinds", "seed"), _cases())
@pytest.mark.parametrize("bound", [True, False])
def test_compiled_shadow_clearance_is_the_numpy_one(
    monkeypatch: pytest.MonkeyPatch, case: str, dim: int, kinds: list[str], seed: int, bound: bool
) -> None:
    """Every (member, point, candidate) clearance and certificate, with the excluded
    points bound to the table (cached starts) or not (starts made per call), and
    without certificates."""
    obstacles, excluded = _make(case, dim, kinds, seed)
    fast_t, ref_t = _twin_tables(obstacles, excluded, same_starts=True)
    members = np.arange(len(obstacles))
    cand = _candidates(fast_t, np.random.default_rng(seed))

    def run(t: ObstacleTable, with_directions: bool = True):  # type: ignore[no-untyped-def]
        x = t.excluded if bound else t.excluded.copy()
        return shadow_clearance(t, members, x, cand, with_directions)

    fast, ref = _both(monkeypatch, run, fast_t, ref_t)
    np.testing.assert_array_equal(fast.valid, ref.valid)
    np.testing.assert_allclose(fast.clearance, ref.clearance, rtol=0, atol=ATOL)
    # unbound points: the starts are made per call, so a last-bit difference of a
    # start can move a near-antipodal arc's end ~1e4 times more (see _twin_tables)
    np.testing.assert_allclose(fast.direction, ref.direction, rtol=0, atol=ATOL if bound else 1e-9)
    ok = np.isfinite(fast.clearance[..., 0])  # certified starts: finite clearances
    for w in range(cand.shape[0]):
        assert _certified(fast_t, members, fast.direction[:, :, w, :], ok)
    bare, _ = _both(monkeypatch, lambda t: run(t, False), fast_t, ref_t)
    np.testing.assert_array_equal(bare.clearance, fast.clearance)
    assert bare.direction.size == 0


def test_mixed_tables_keep_numpy_for_other_shapes(monkeypatch: pytest.MonkeyPatch) -> None:
    """A cluster with a cylinder takes the numpy walk; its boxes' results do not change."""
    obstacles, excluded = _scene(3, ["box", "ellipsoid"], 3)
    cyl = swqp.Cylinder(np.array([0.0, 0.0, 2.0]), 0.1, 0.2)
    fast_t, ref_t = _twin_tables([*obstacles, cyl], excluded)
    assert fast_t.boxes_or_ellipsoids(np.arange(len(obstacles)))
    assert not fast_t.boxes_or_ellipsoids(np.arange(len(obstacles) + 1))
    members = np.arange(len(obstacles) + 1)
    cand = _candidates(fast_t, np.random.default_rng(0))
    fast, ref = _both(
        monkeypatch, lambda t: capped_clearance(t, members, cand, 10.0), fast_t, ref_t
    )
    np.testing.assert_allclose(fast.clearance, ref.clearance, rtol=0, atol=ATOL)


def test_warm_up_compiles_every_signature_production_uses() -> None:
    """After warm_up, star-world builds and control ticks of box and ellipsoid scenes
    (2-D and 3-D, one kind and mixed, with a ball elsewhere) compile nothing."""
    _shadow_kernels.warm_up()
    compiled = [k for k in vars(_shadow_kernels).values() if hasattr(k, "signatures")]
    assert len(compiled) >= 4
    before = [set(k.signatures) for k in compiled]
    public = ("polar_starts", "capped_clearance", "certificates", "shadow_walks")
    assert all(getattr(_shadow_kernels, name).signatures for name in public)
    for dim, kinds in [*FAMILIES, (3, ["box", "sphere"]), (2, ["ellipsoid", "sphere"])]:
        for seed in range(4):
            obstacles, robot, goal = random_scene(seed, dim, 7, kinds, robot_points=10)
            StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    robot = swqp.Panda()
    obstacles = [
        swqp.Box([0.45, 0.0, 0.45], [0.05, 0.05, 0.05]),
        swqp.Box([0.45, 0.09, 0.45], [0.05, 0.05, 0.05]),  # overlaps the first: a cluster
        swqp.Ellipsoid([0.3, -0.3, 0.4], [0.05, 0.08, 0.1]),
        swqp.Ellipsoid([0.3, -0.2, 0.4], [0.05, 0.08, 0.1]),
    ]
    ctrl = swqp.Controller(robot, mode="starworld")
    q = robot.q_neutral if hasattr(robot, "q_neutral") else (robot.q_min + robot.q_max) / 2
    goal = np.array([0.45, 0.1, 0.3])
    for _ in range(5):
        cmd = ctrl.step(q, goal, obstacles, 0.01)
        q = np.clip(q + 0.01 * cmd.qdot, robot.q_min, robot.q_max)
    assert [set(k.signatures) for k in compiled] == before
