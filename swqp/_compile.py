"""Loading (and, once per machine, compiling) the numba kernels before a control tick.

Every kernel is compiled with ``cache=True``: the machine code is kept next to its
module (or in numba's user cache when that folder is not writable), so only the first
run on a machine compiles. :func:`warm_up` calls each kernel once with arguments of
the types the control step uses; a :class:`~swqp.controller.Controller` calls it when
it is made, so that no tick waits for the compiler. When something must be compiled it
says so on stderr, with the time it took.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

_DONE = False


def kernel_modules() -> list:
    """Every module of swqp that holds numba kernels."""
    from swqp import _modulation_kernels as mk  # noqa: PLC0415
    from swqp.geometry import _distance, _kinds, _ray, _support, _table_kernels  # noqa: PLC0415
    from swqp.qp import _kernels as qk  # noqa: PLC0415
    from swqp.qp import self_collision  # noqa: PLC0415
    from swqp.starworld import _hull_distance, _hull_gamma  # noqa: PLC0415
    from swqp.starworld import _kernels as sk  # noqa: PLC0415

    return [
        self_collision,
        _kinds,
        _support,
        _distance,
        _ray,
        _table_kernels,
        sk,
        _hull_distance,
        _hull_gamma,
        mk,
        qk,
    ]


def _dispatchers() -> list:
    """The kernels called from Python (the others are compiled into their callers)."""
    from swqp import _modulation_kernels as mk  # noqa: PLC0415
    from swqp.geometry import _distance, _support  # noqa: PLC0415
    from swqp.geometry import _table_kernels as tk  # noqa: PLC0415
    from swqp.qp import _kernels as qk  # noqa: PLC0415
    from swqp.qp import self_collision  # noqa: PLC0415
    from swqp.starworld import _hull_distance as hd  # noqa: PLC0415
    from swqp.starworld import _hull_gamma as hg  # noqa: PLC0415
    from swqp.starworld import _kernels as sk  # noqa: PLC0415

    return [
        tk.table_support, tk.table_support_each, tk.table_point_distance, tk.table_segment_distance,
        tk.table_ray_exit, tk.table_capsule_pairs, tk.table_inside, tk.table_gamma_normal,
        sk.shadow_certificates, sk.outside_pieces, sk.pair_separations,
        hd.polytope_segment_distance, hd.hull_capsule_pairs, hg.hull_gamma_normal,
        hg.pack_gamma_normal, mk.modulate_sets, qk.joint_box, qk.damper_matrix,
        qk.add_least_squares, qk.null_space_projector, _distance.segment_pairs_closest,
        _support.support_point, sk.search_kernel, sk.unseparated_pieces, hd.hull_distances,
        hg.hull_gamma_normals, self_collision._pair_witnesses,
    ]  # fmt: skip


def _cached(dispatcher: object) -> bool:
    """Whether numba has machine code of ``dispatcher`` cached on disk (a guess: its index
    file exists; numba's own check decides)."""
    try:
        index = Path(dispatcher._cache._cache_file._index_path)  # type: ignore[attr-defined]
    except AttributeError:
        return True  # another numba layout: say nothing rather than something wrong
    return index.is_file()


def all_dispatchers() -> list:
    """Every compiled function defined in :func:`kernel_modules`."""
    from numba.core.registry import CPUDispatcher  # noqa: PLC0415

    return [
        obj
        for module in kernel_modules()
        for obj in vars(module).values()
        if isinstance(obj, CPUDispatcher) and obj.py_func.__module__ == module.__name__
    ]


def warm_up(jobs: int = 1) -> None:
    """Load (or compile) every kernel of the control step; announce a compilation.

    Args:
        jobs: with 2 or more, and kernels to compile, the star world's kernels compile in
            a second process (spawned) while this one compiles the others; then this one
            loads them from the cache. ``swqp compile`` uses it; a controller does not.
    """
    global _DONE
    if _DONE:
        return
    missing = [d for d in _dispatchers() if not _cached(d)]
    start = time.perf_counter()
    if missing:
        print(
            f"swqp: compiling {len(missing)} numba kernels for this machine "
            "(once per machine, about a minute; `swqp compile` does it ahead of time) ...",
            file=sys.stderr,
            flush=True,
        )
    if missing and jobs > 1:
        import multiprocessing  # noqa: PLC0415

        child = multiprocessing.get_context("spawn").Process(target=_run_star_world_kernels)
        child.start()
        _run_geometry_kernels()
        child.join()
        if child.exitcode != 0:
            print(
                f"swqp: the second compile process failed (exit code {child.exitcode}); "
                "compiling its kernels here",
                file=sys.stderr,
                flush=True,
            )
    _run_kernels()
    if missing:
        print(f"swqp: compiled in {time.perf_counter() - start:.0f} s", file=sys.stderr, flush=True)
    _DONE = True


def _samples() -> tuple:
    """A shape of every kind, their table, its rows, two points and three points: the
    kernels' sample arguments."""
    from swqp.geometry import Box, Capsule, Cylinder, Ellipsoid, Polytope, Sphere  # noqa: PLC0415
    from swqp.geometry.table import ShapeTable  # noqa: PLC0415

    shapes = [
        Sphere([0.0, 0.0, 0.0], 0.1),
        Box([0.3, 0.0, 0.0], [0.1, 0.1, 0.1]),
        Cylinder([0.6, 0.0, 0.0], 0.1, 0.1),
        Capsule([0.9, 0.0, 0.0], 0.1, 0.1),
        Ellipsoid([1.2, 0.0, 0.0], [0.1, 0.2, 0.3]),
        Polytope(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1.0]]) * 0.1 + [1.5, 0, 0]),
    ]
    table = ShapeTable(shapes, 0.05)
    rows = np.arange(len(shapes), dtype=np.int64)
    points = np.array([[0.0, 0.5, 0.0], [0.3, 0.5, 0.2]])
    three = np.array([[0.0, 0.6, 0.0], [0.2, -0.5, 0.1], [0.4, 0.4, -0.3]])
    return shapes, table, rows, points, three


def _run_kernels() -> None:
    _run_geometry_kernels()
    _run_star_world_kernels()


def _run_geometry_kernels() -> None:
    """The shape table's, the modulation's, the QP's and the shapes' own kernels."""
    from swqp import _modulation_kernels  # noqa: PLC0415
    from swqp.sets import SetPack  # noqa: PLC0415

    shapes, table, rows, points, three = _samples()
    dirs = np.eye(3)
    table.support(rows, dirs)
    table.point_distance(rows, points)
    table.inside(rows, points)
    table.gamma_normal(rows, points)
    table.segment_distance(rows[:2], points, points + 0.1)
    table.ray_exit(rows[:2], table.center[:2].copy(), dirs[:2].copy())
    table.capsule_pairs(points, points + 0.1, np.array([0.05, 0.05]), 1.0, True)
    SetPack(shapes).gamma_normal(points[0].copy(), 5.0)
    _modulation_kernels.warm_up()
    from swqp.qp import _kernels as qk  # noqa: PLC0415

    seven = np.ones(7)
    qk.joint_box(seven, seven, 0.01, -seven, seven, seven, seven, 0.05, seven, seven, True)
    qk.joint_box(
        seven, seven, 0.01, -seven, seven, seven, seven, 0.05, np.zeros(0), np.zeros(0), False
    )
    jac = np.ones((2, 3, 7))
    qk.damper_matrix(points, points, points, jac, jac)
    qk.add_least_squares(np.zeros((7, 7)), seven.copy(), 1.0, np.ones((3, 7)), np.ones(3))
    qk.add_least_squares(np.zeros((7, 7)), seven.copy(), 1.0, np.eye(7), seven)
    qk.null_space_projector(np.eye(3, 7), 1e-6)
    from swqp.geometry._distance import segment_pairs_closest  # noqa: PLC0415
    from swqp.qp.self_collision import robot_self_pairs  # noqa: PLC0415

    segment_pairs_closest(three, three[::-1].copy(), three + 0.1, three[::-1] - 0.1)
    robot_self_pairs(object())  # loads the self-collision rows' broad phase
    for shape in shapes:
        shape.support_point(np.eye(3))
        shape.segment_distance(three, three + 0.1)
        shape.signed_distance(three)
        shape.gamma(three)


def _run_star_world_kernels() -> None:
    """The star world's kernels (certificates, kernel search, hulls), then its own path on a
    small scene of every shape kind: overlapping members (kernel search, merging, hulls)
    and the proxies' queries, as a tick makes them."""
    from swqp.starworld import StarWorld  # noqa: PLC0415
    from swqp.starworld import _hull_distance as hd  # noqa: PLC0415
    from swqp.starworld import _hull_gamma as hg  # noqa: PLC0415
    from swqp.starworld import _kernels as sk  # noqa: PLC0415

    shapes, table, rows, points, three = _samples()
    dirs = np.eye(3)
    d, n = table.point_distance(rows, points)
    sk.shadow_certificates(
        table.arrays, rows[:2], points, -n[:2], d[:2] > 0.0, points.copy(), True, 0.0, 0.0
    )
    A = np.concatenate([dirs, -dirs])[None, :, :]
    b = np.full((1, 6), 0.1)
    sk.outside_pieces(A, b, np.zeros((1, 3)), np.ones(1), points, np.ones(2, dtype=np.bool_), 1e-12)
    support = table.support(rows, np.concatenate([dirs, -dirs]))
    opposite = np.array([3, 4, 5, 0, 1, 2])
    sk.pair_separations(table.arrays, support, opposite, rows[:1], rows[1:2], False)
    hd.polytope_segment_distance(A, b, points, points + 0.1, 1e-10, 40)
    flat_a = np.ascontiguousarray(A[0])
    starts = np.array([0, 6], dtype=np.int64)
    owner = np.zeros(1, dtype=np.int64)
    hd.hull_capsule_pairs(
        points, np.full((2, 3), 0.1), np.array([0.05, 0.05]), flat_a, b[0].copy(), starts,
        owner, np.zeros((1, 3)), np.ones(1), 1.0, 1e-10, 40, True,
    )  # fmt: skip
    hg.hull_gamma_normal(A, b, points[0].copy(), 0.03)
    ring = [s.translated(np.array([-0.15 * k, 0.0, 0.0]) * 0.55) for k, s in enumerate(shapes)]
    goal = np.array([0.1, 0.0, 0.32])
    for robot in (three, three[:1]):
        world = StarWorld.build(ring, robot=robot, goal=goal, tool=np.array([0.0, 0.0, 0.2]))
        for proxy in world.proxies:
            proxy.gamma_normal(three)
            proxy.distance(three)
            proxy.segment_distance(three, three + 0.1)
