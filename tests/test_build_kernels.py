"""The compiled steps of the kernel search and star hull (swqp.starworld._build_kernels)
against their numpy reference in swqp.starworld.world (``_COMPILED_SEARCH = False``)."""

from __future__ import annotations

import numpy as np
import pytest
from test_starworld_scenes import random_scene

import swqp
from swqp.starworld import _build_kernels as bk
from swqp.starworld import world
from swqp.starworld.world import StarWorldParams, _Builder, _polytope_deepest_point

FAMILIES = [(3, ["box"]), (2, ["ellipsoid"]), (3, ["box", "ellipsoid"]), (2, ["box"])]


def _clusters(numpy_path: bool = True) -> list[tuple[_Builder, np.ndarray]]:
    """(builder, members) of the reshaped clusters of random box and ellipsoid scenes.

    The builders have run (inflation reductions set, excluded points bound).
    """
    out = []
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(world, "_COMPILED_SEARCH", not numpy_path)
        for f, (dim, kinds) in enumerate(FAMILIES):
            for s in range(10):
                obs, robot, goal = random_scene(900 * f + s, dim, 7, kinds, robot_points=10)
                params = StarWorldParams(margin=0.1)
                b = _Builder(list(obs), robot, goal, params, {}, None, None)
                built = b.run()
                for proxy in built.proxies:
                    if not proxy.is_exact:
                        out.append((b, np.array(proxy.members, dtype=int)))
    assert len(out) >= 40
    return out


CLUSTERS = _clusters()


def _table_args(b: _Builder) -> tuple[np.ndarray, ...]:
    t = b.table
    return (b.dirs.directions, t.support, t.shrink, t.kind, t.centers, t.frame, t.size)


def test_lens_points_and_common_depth_are_the_numpy_ones() -> None:
    for b, members in CLUSTERS:
        t = b.table
        centroid = t.centers[members].mean(axis=0)
        y, lens, depth = bk.common_point(*_table_args(b), members, centroid, 0.05)
        ref = b._lens_points(members)
        assert lens.shape == ref.shape
        np.testing.assert_allclose(lens, ref, rtol=0, atol=1e-12)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(world, "_COMPILED_SEARCH", False)
            ref_depth = b._member_depth(members, y[None, :]).max()
        assert depth == pytest.approx(ref_depth, abs=1e-12)


def test_deepest_point_is_the_numpy_one_up_to_rounding_decisions() -> None:
    """The 12 averaged projections count a member as violated when its push is > 0: a
    push at rounding level (a member whose eroded boundary the point has reached) is
    counted or not depending on the order of the sums, which changes the average. The
    two agree on most clusters; a broken kernel agrees on none."""
    agree = 0
    for b, members in CLUSTERS:
        t = b.table
        centroid = t.centers[members].mean(axis=0)
        y, lens, _ = bk.common_point(*_table_args(b), members, centroid, 0.05)
        start = lens.mean(axis=0) if lens.size else centroid
        red = t.support[members] - t.shrink[members][:, None]
        ref = _polytope_deepest_point(b.dirs.directions, red, start, 0.05)
        agree += bool(np.abs(y - ref).max() <= 1e-9)
    assert agree >= 0.85 * len(CLUSTERS)


def test_polytope_depth_is_the_numpy_one() -> None:
    rng = np.random.default_rng(3)
    for dim in (2, 3):
        a = rng.normal(size=(40, dim))
        a /= np.linalg.norm(a, axis=1)[:, None]
        support = rng.uniform(-0.5, 1.0, (9, 40))
        shrink = rng.uniform(0, 0.05, 9)
        members = np.array([0, 3, 4, 8])
        points = rng.normal(size=(13, dim))
        ref = world._polytope_depth(points @ a.T, support[members]) + shrink[members][:, None]
        np.testing.assert_allclose(
            bk.polytope_depth(a, support, shrink, members, points), ref, rtol=0, atol=1e-14
        )


def test_kernel_search_is_the_numpy_one_from_the_same_common_point() -> None:
    """Candidates, radii, scores and winner of the compiled search equal the numpy
    search's when both start from the numpy common point (see the previous test)."""
    checked = 0
    for b, members in CLUSTERS:
        cluster = frozenset(members.tolist())
        for restricted in (False, True):
            with pytest.MonkeyPatch.context() as patch:
                patch.setattr(world, "_COMPILED_SEARCH", False)
                ref = b._select_kernel(members, cluster, restricted)

                def numpy_common(*args: object, b: _Builder = b) -> tuple:  # noqa: ANN001
                    members, centroid, depth = args[7], args[8], args[9]
                    lens = b._lens_points(members)
                    y = lens.mean(axis=0) if lens.size else centroid.copy()
                    y = b._deepest_point(members, y, depth) if members.size > 1 else y
                    return y, lens, float(b._member_depth(members, y[None, :]).max())

            with pytest.MonkeyPatch.context() as patch:
                patch.setattr(world._bk, "common_point", numpy_common)
                got = b._select_kernel(members, cluster, restricted)
            assert (got is None) == (ref is None)
            if ref is None:
                continue
            checked += 1
            np.testing.assert_allclose(got.center, ref.center, rtol=0, atol=1e-12)
            assert got.radius == pytest.approx(ref.radius, abs=1e-12)
            np.testing.assert_allclose(got.separators, ref.separators, rtol=0, atol=1e-9)
            np.testing.assert_array_equal(got.valid, ref.valid)
            np.testing.assert_array_equal(got.side, ref.side)
    assert checked >= 40


def test_hull_faces_are_the_numpy_ones() -> None:
    for b, members in CLUSTERS:
        kernel = b._select_kernel(members, frozenset(members.tolist()), False)
        assert kernel is not None
        K = world.kernel_points(kernel.center, kernel.radius)
        got = b._convex_star_hull(members, kernel, K)
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(world, "_COMPILED_SEARCH", False)
            ref = b._convex_star_hull(members, kernel, K)
        for x, y in zip(got.pieces, ref.pieces, strict=True):
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-13)
        assert got.bounding_ball()[1] == pytest.approx(ref.bounding_ball()[1], abs=1e-13)


def test_cluster_side_is_the_numpy_one() -> None:
    """Also with a preferred side and a tool (the terms of _best_side)."""
    checked = 0
    rng = np.random.default_rng(5)
    for b, members in CLUSTERS:
        frame = b._axis_frame()
        assert frame is not None
        centroid = b.table.centers[members].mean(axis=0)
        for pref, tool in ((None, None), (rng.normal(size=b.dim), rng.normal(size=b.dim))):
            b.params = StarWorldParams(
                margin=0.1, preferred_side=None if pref is None else tuple(pref)
            )
            b.tool = tool
            got = b._cluster_side(members, centroid, None, frame)
            with pytest.MonkeyPatch.context() as patch:
                patch.setattr(world, "_COMPILED_SEARCH", False)
                ref = b._cluster_side(members, centroid, None, frame)
            np.testing.assert_array_equal(got, ref)
            checked += 1
        b.params, b.tool = StarWorldParams(margin=0.1), None
    assert checked >= 80


def test_piece_and_point_separation_are_the_numpy_ones() -> None:
    seen = {True: 0, False: 0}
    for b, members in CLUSTERS:
        kernel = b._select_kernel(members, frozenset(members.tolist()), False)
        proxy = b._star_hull(members, kernel)
        others = [p for c, p in b._cache.items() if p is not None and p is not proxy and not c[1]]
        for other in others:
            got = bk.pieces_separated(proxy.base_support, other.base_support, b.dirs.opposite)
            np.testing.assert_array_equal(got, world._pieces_separated(proxy, other, b.dirs))
        # a certificate dropped for some pairs: not separated by this cheap test
        dropped = world._Kernel(
            kernel.center, kernel.radius, kernel.separators, kernel.valid.copy(), kernel.side
        )
        dropped.valid[0, :3] = False
        for free in (np.ones(b.excluded.shape[0], dtype=bool), b.excluded[:, 0] > 0):
            for k in (kernel, dropped):
                got = b._separated(proxy, k, free)
                with pytest.MonkeyPatch.context() as patch:
                    patch.setattr(world, "_COMPILED_SEARCH", False)
                    assert got == b._separated(proxy, k, free)
                seen[got] += 1
    assert min(seen.values()) >= 5


def test_sphere_hull_faces_are_the_numpy_ones() -> None:
    checked = 0
    for dim in (2, 3):
        for s in range(10):
            obs, robot, goal = random_scene(70 + s, dim, 7, ["sphere"], robot_points=10)
            b = _Builder(list(obs), robot, goal, StarWorldParams(margin=0.1), {}, None, None)
            for proxy in b.run().proxies:
                if proxy.is_exact:
                    continue
                members = np.array(proxy.members)
                kernel = b._kernels[frozenset(proxy.members)]
                K = world.kernel_points(kernel.center, kernel.radius)
                got = b._sphere_star_hull(members, kernel, K)
                with pytest.MonkeyPatch.context() as patch:
                    patch.setattr(world, "_COMPILED_SEARCH", False)
                    ref = b._sphere_star_hull(members, kernel, K)
                for x, y in zip(got.pieces, ref.pieces, strict=True):
                    np.testing.assert_allclose(x, y, rtol=0, atol=1e-13)
                checked += 1
    assert checked >= 10


def test_compiled_worlds_keep_the_invariants() -> None:
    """Worlds built with the compiled steps are valid star worlds (the checks of the
    invariant tests) on the same scenes."""
    from test_starworld_scenes import check_invariants

    for f, (dim, kinds) in enumerate([*FAMILIES, (3, ["sphere"]), (3, ["sphere", "box"])]):
        for s in range(6):
            obs, robot, goal = random_scene(900 * f + s, dim, 7, kinds, robot_points=10)
            built = swqp.StarWorld.build(obs, robot=robot, goal=goal, margin=0.1)
            check_invariants(built, obs, robot, goal, s)


def test_warm_up_covers_the_signatures_builds_use() -> None:
    bk.warm_up()
    compiled = [k for k in vars(bk).values() if hasattr(k, "signatures")]
    before = [set(k.signatures) for k in compiled]
    _clusters(numpy_path=False)
    for dim in (2, 3):
        obs, robot, goal = random_scene(71, dim, 7, ["sphere"], robot_points=10)
        swqp.StarWorld.build(obs, robot=robot, goal=goal, margin=0.1)
    updater = swqp.StarWorldUpdater(margin=0.1)
    for s in range(3):
        obs, robot, goal = random_scene(50 + s, 3, 7, ["box", "ellipsoid"], robot_points=10)
        updater.update(obs, robot=robot, goal=goal)
        updater.update(obs, robot=robot + 0.01, goal=goal)
    assert [set(k.signatures) for k in compiled] == before
