"""The compiled steps of the obstacle table give the numpy results, bit for bit.

:mod:`swqp.starworld._table_kernels` computes the support values of boxes and
ellipsoids after the body-frame product, the classification of the excluded points
(:meth:`ObstacleTable.bind_excluded`) and the pair separation bounds
(:meth:`ObstacleTable.separations`); the numpy code (``COMPILED = False``) is the
reference. The kernels sum in numpy's order, so the two paths must agree *exactly*
(any difference of order flips last bits in a good fraction of the rows). Twin
tables of random scenes of every shape family in 2-D and 3-D, with excluded points
inside, on and just outside the surfaces (the tolerance band of the ellipsoids,
where the exact distance decides) and pairs of coincident centres.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_starworld_scenes import random_scene

import swqp
from swqp.starworld import StarWorld, _table_kernels, scene
from swqp.starworld.directions import direction_set
from swqp.starworld.scene import ObstacleTable

#: (dimension, shape kinds) of the tables
FAMILIES = [
    (2, ["sphere"]),
    (3, ["sphere"]),
    (2, ["box"]),
    (3, ["box"]),
    (2, ["ellipsoid"]),
    (3, ["ellipsoid"]),
    (2, ["sphere", "box", "ellipsoid"]),
    (3, ["sphere", "box", "ellipsoid"]),
    (3, ["sphere", "box", "cylinder"]),  # a shape without closed forms: the numpy path
]
TOL = 1e-9
FIELDS = ("kind", "centers", "velocities", "sphere_radius", "frame", "size", "radii", "support")
BOUND = ("ball_gap", "inside", "outside")


def _probe_points(obstacles: list[swqp.Obstacle], rng: np.random.Generator) -> np.ndarray:
    """Points at each obstacle's centre, inside, on the surface and within / beyond tol of it.

    Along random directions (the surface found by bisection of the signed distance)
    and the body axes (on a face of a box, at a vertex of an ellipsoid).
    """
    points = []
    for o in obstacles:
        dim = o.center.shape[0]
        u = rng.normal(size=(3, dim))
        u /= np.linalg.norm(u, axis=1)[:, None]
        axes = getattr(o, "rotation", np.eye(dim)).T
        dirs = np.vstack([u, axes[:1], -axes[-1:]])
        lo, hi = np.zeros(len(dirs)), np.full(len(dirs), o.bounding_radius)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            out = o.signed_distance(o.center + mid[:, None] * dirs) > 0.0
            hi, lo = np.where(out, mid, hi), np.where(out, lo, mid)
        for d, reach in zip(dirs, hi, strict=True):
            for offset in (-0.5 * reach, 0.0, 0.3 * TOL, 0.9 * TOL, 3.0 * TOL, 0.05):
                points.append(o.center + (reach + offset) * d)
        points.append(o.center.copy())
    return np.array(points)


def _twin_tables(
    monkeypatch: pytest.MonkeyPatch, obstacles: list[swqp.Obstacle], excluded: np.ndarray
) -> tuple[ObstacleTable, ObstacleTable]:
    dirs = direction_set(excluded.shape[1])
    tables = []
    for compiled in (True, False):
        monkeypatch.setattr(_table_kernels, "COMPILED", compiled)
        t = ObstacleTable(obstacles, dirs)
        t.bind_excluded(excluded)
        tables.append(t)
    monkeypatch.setattr(_table_kernels, "COMPILED", True)
    return tables[0], tables[1]


def _assert_identical(a: np.ndarray | None, b: np.ndarray | None, what: str) -> None:
    assert (a is None) == (b is None), what
    if a is None or b is None:
        return
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape and a.dtype == b.dtype, what
    assert np.array_equal(a, b), f"{what}: max diff {np.abs(a.astype(float) - b).max()}"


@pytest.mark.parametrize(("dim", "kinds"), FAMILIES)
@pytest.mark.parametrize("count", [1, 2, 7, 15])
def test_compiled_table_equals_numpy(
    monkeypatch: pytest.MonkeyPatch, dim: int, kinds: list[str], count: int
) -> None:
    for seed in range(6):
        obstacles, robot, goal = random_scene(100 * count + seed, dim, count, kinds)
        rng = np.random.default_rng(seed)
        excluded = np.vstack([robot, goal[None, :], _probe_points(obstacles, rng)])
        fast, ref = _twin_tables(monkeypatch, obstacles, excluded)
        assert fast.closed_forms == (not any(isinstance(o, swqp.Cylinder) for o in obstacles))
        for name in FIELDS + BOUND:
            _assert_identical(getattr(fast, name), getattr(ref, name), name)
        i, j = np.triu_indices(count, 1)
        monkeypatch.setattr(_table_kernels, "COMPILED", False)
        expected = ref.separations(i, j)
        monkeypatch.setattr(_table_kernels, "COMPILED", True)
        _assert_identical(fast.separations(i, j), expected, "separations")
        # the strided columns of an (k, 2) pair array, as StarWorld.build passes them
        pairs = np.array([i, j]).T.copy()
        _assert_identical(fast.separations(pairs[:, 0], pairs[:, 1]), expected, "strided")


def test_the_probes_reach_every_branch(monkeypatch: pytest.MonkeyPatch) -> None:
    """The probe points above do land in each case the kernels distinguish."""
    for dim in (2, 3):
        for kind in ("box", "ellipsoid"):
            obstacles, robot, goal = random_scene(7, dim, 3, [kind])
            excluded = _probe_points(obstacles, np.random.default_rng(0))
            fast, _ = _twin_tables(monkeypatch, obstacles, excluded)
            near = fast.ball_gap <= TOL
            assert (fast.inside & near).any()
            assert (near & ~fast.inside & ~fast.outside).any()  # within tol of the surface
            assert (near & fast.outside).any()
            if kind == "ellipsoid":
                _, _, _, band = _table_kernels.classify(
                    fast.kind, fast.centers, fast.radii, fast.frame, fast.size, excluded, TOL
                )
                assert band.any()


def test_ellipsoid_band_takes_the_exact_distance(monkeypatch: pytest.MonkeyPatch) -> None:
    """Between an ellipsoid and its tol-grown copy the exact distance decides: a point
    2 tol off the surface along its normal is outside, 0.5 tol off it is not (both
    inside the bounding ball and the grown ellipsoid, outside the ellipsoid)."""
    for dim in (2, 3):
        axes = np.array([0.1, 0.5, 0.3][:dim])
        o = swqp.Ellipsoid(np.full(dim, 0.2), axes, rotation=_rotation(dim, 0.4))
        w = np.zeros(dim)
        w[:2] = np.cos(np.radians(80.0)), np.sin(np.radians(80.0))
        surface = axes * w  # body frame
        normal = surface / axes**2
        normal /= np.linalg.norm(normal)
        body = np.array([surface + k * TOL * normal for k in (2.0, 0.5)])
        excluded = o.center + body @ o.rotation.T
        fast, ref = _twin_tables(monkeypatch, [o], excluded)
        for name in BOUND:
            _assert_identical(getattr(fast, name), getattr(ref, name), name)
        assert (fast.ball_gap <= TOL).all()
        assert fast.outside[0].tolist() == [True, False]
        assert not fast.inside.any()


def _rotation(dim: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    rot = np.eye(dim)
    rot[:2, :2] = [[c, -s], [s, c]]
    return rot


def test_coincident_centres_and_touching_pairs(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pairs with equal centres skip the centre line; touching balls give ~0."""
    for dim in (2, 3):
        c = np.arange(dim) * 0.1
        obstacles = [
            swqp.Sphere(c, 0.2),
            swqp.Sphere(c + np.eye(dim)[0] * 0.4, 0.2),
            swqp.Box(c, np.full(dim, 0.1)),
            swqp.Ellipsoid(c, np.linspace(0.1, 0.3, dim)),
            swqp.Box(c + 1.0, np.full(dim, 0.2)),
        ]
        fast, ref = _twin_tables(monkeypatch, obstacles, np.zeros((1, dim)))
        i, j = np.triu_indices(len(obstacles), 1)
        monkeypatch.setattr(_table_kernels, "COMPILED", False)
        expected = ref.separations(i, j)
        monkeypatch.setattr(_table_kernels, "COMPILED", True)
        _assert_identical(fast.separations(i, j), expected, "separations")
        assert abs(fast.separations(np.array([0]), np.array([1]))[0]) < 1e-15
        assert np.all(fast.separations(i, j)[:3] <= 0.0)  # the first three overlap


def test_worlds_match_the_numpy_tables(monkeypatch: pytest.MonkeyPatch) -> None:
    """Whole builds are unchanged: the same clusters, kernels and gammas."""
    for dim, kinds in FAMILIES:
        obstacles, robot, goal = random_scene(3, dim, 7, kinds, robot_points=10)
        worlds = []
        for compiled in (True, False):
            monkeypatch.setattr(_table_kernels, "COMPILED", compiled)
            worlds.append(StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1))
        fast, ref = worlds
        assert fast.status == ref.status
        assert [p.members for p in fast.proxies] == [p.members for p in ref.proxies]
        probe = np.random.default_rng(1).uniform(-1.5, 1.5, (50, dim))
        for p, q in zip(fast.proxies, ref.proxies, strict=True):
            _assert_identical(p.kernel_points, q.kernel_points, "kernel points")
            _assert_identical(p.gamma(probe), q.gamma(probe), "gamma")


def test_the_constants_are_the_scenes() -> None:
    """numba freezes globals at compile time: the kernels' kind codes are scene's."""
    for name in ("SPHERE", "BOX", "ELLIPSOID"):
        assert getattr(_table_kernels, name) == getattr(scene, name), name


def test_warm_up_compiles_every_signature_production_uses() -> None:
    """After warm_up, builds of every family and controller ticks compile nothing here."""
    _table_kernels.warm_up()
    names = ("body_support", "separations", "classify", "touching_pairs")  # (helpers inline)
    compiled = [getattr(_table_kernels, name) for name in names]
    before = [set(k.signatures) for k in compiled]
    for dim, kinds in FAMILIES:
        obstacles, robot, goal = random_scene(11, dim, 7, kinds, robot_points=10)
        StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
        frozen = robot.copy()
        frozen.setflags(write=False)
        ObstacleTable(obstacles, direction_set(dim)).bind_excluded(frozen)
    robot = swqp.Panda()
    ctrl = swqp.Controller(robot, mode="starworld")
    q = (robot.q_min + robot.q_max) / 2
    obstacles = [
        swqp.Sphere([0.45, 0.0, 0.45], 0.08),
        swqp.Sphere([0.45, 0.12, 0.45], 0.08),
        swqp.Box([0.3, 0.3, 0.3], [0.05, 0.05, 0.05]),
        swqp.Ellipsoid([0.3, -0.3, 0.4], [0.05, 0.08, 0.1], velocity=[0.0, 0.1, 0.0]),
    ]
    for _ in range(3):
        cmd = ctrl.step(q, np.array([0.45, 0.1, 0.3]), obstacles, 0.01)
        q = np.clip(q + 0.01 * cmd.qdot, robot.q_min, robot.q_max)
    assert [set(k.signatures) for k in compiled] == before
