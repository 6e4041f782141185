"""Steps of the first build of a scene that were made cheaper give the same results.

* the side directions about the robot-goal axis made in one compiled call
  (:func:`swqp.starworld._build_kernels.ring_perpendiculars`) are numpy's, bit for
  bit: random axes, axes with zero and equal components (the basis vector's ties);
* the candidate pairs and their separations in one compiled call
  (:meth:`ObstacleTable.close_pairs`) are those of the numpy steps, made once per
  table;
* a first build makes no value keys (a retained entry is compared with them only
  later), and the cache still matches the same values and refuses others;
* warm-up leaves no signature of the build's kernels to compile in a tick.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba.core.registry import CPUDispatcher
from test_starworld_scenes import random_scene

import swqp
from swqp.starworld import (
    StarWorld,
    StarWorldParams,
    StarWorldUpdater,
    _build_kernels,
    _shadow_kernels,
    _sphere_search,
    _table_kernels,
    warm_up,
    world,
)
from swqp.starworld.cache import CachedProxy, ProxyCache
from swqp.starworld.directions import direction_set
from swqp.starworld.scene import ObstacleTable
from swqp.starworld.world import _Builder


def _numpy_perpendiculars(axis: np.ndarray) -> np.ndarray:
    """The side directions as ``_Builder._perpendiculars`` made them with numpy."""
    ax, ay, az = axis.tolist()
    size = (abs(ax), abs(ay), abs(az))
    pick = min(range(3), key=size.__getitem__)  # the first smallest, as argmin
    if pick == 0:
        e1 = np.array([0.0, az, -ay])
    elif pick == 1:
        e1 = np.array([-az, 0.0, ax])
    else:
        e1 = np.array([ay, -ax, 0.0])
    e1 /= math.sqrt(e1 @ e1)
    x1, y1, z1 = e1.tolist()
    e2 = np.array([ay * z1 - az * y1, az * x1 - ax * z1, ax * y1 - ay * x1])
    return world._RING_COS * e1 + world._RING_SIN * e2


def _axes(count: int) -> list[np.ndarray]:
    rng = np.random.default_rng(11)
    out = []
    for k in range(count):
        a = rng.normal(size=3)
        if k % 3 == 0:
            a[rng.integers(3)] = 0.0  # a zero component
        if k % 5 == 0:
            i, j = rng.choice(3, 2, replace=False)
            a[i] = a[j] * (1.0 if k % 2 else -1.0)  # equal sizes: the first one is picked
        out.append(a / np.linalg.norm(a))
    out += [np.eye(3)[i] for i in range(3)] + [-np.eye(3)[i] for i in range(3)]
    return out


def test_ring_perpendiculars_are_numpys() -> None:
    builder = _Builder([], np.zeros((1, 3)), np.ones(3), StarWorldParams(), {})
    for axis in _axes(20000):
        builder._perps = None
        got = builder._perpendiculars(axis.copy())
        expected = _numpy_perpendiculars(axis)
        assert got.shape == expected.shape == (8, 3)
        assert got.tobytes() == expected.tobytes(), axis


def test_ring_perpendiculars_numpy_path(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(world, "_COMPILED_SEARCH", False)
    builder = _Builder([], np.zeros((1, 3)), np.ones(3), StarWorldParams(), {})
    for axis in _axes(500):
        builder._perps = None
        got = builder._perpendiculars(axis.copy())
        assert got.tobytes() == _numpy_perpendiculars(axis).tobytes()


@pytest.mark.parametrize(
    ("dim", "kinds"),
    [
        (2, ["sphere"]),
        (3, ["sphere"]),
        (3, ["box"]),
        (2, ["ellipsoid"]),
        (3, ["sphere", "box", "ellipsoid"]),
        (3, ["sphere", "box", "cylinder"]),  # no closed forms: the caller's numpy path
    ],
)
def test_close_pairs_are_the_numpy_steps(
    dim: int, kinds: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    dirs = direction_set(dim)
    found = 0
    for seed in range(40):
        obstacles, _, _ = random_scene(300 + seed, dim, 2 + seed % 12, kinds)
        table = ObstacleTable(obstacles, dirs)
        close = table.close_pairs(1e-9)
        if not table.closed_forms or len(obstacles) < 2:
            assert close is None
            continue
        assert close is not None and table.close_pairs(1e-9) is close  # once per table
        with monkeypatch.context() as m:
            m.setattr(_table_kernels, "COMPILED", False)
            ref = ObstacleTable(obstacles, dirs)
            builder = _Builder(obstacles, None, None, StarWorldParams(), {}, table=ref)
            a, b = builder._candidate_pairs()
            seps = ref.separations(a, b)
        i, j, s = close
        assert i.dtype == j.dtype == np.int64
        np.testing.assert_array_equal(i, a)
        np.testing.assert_array_equal(j, b)
        assert s.tobytes() == seps.tobytes()
        found += a.size
    assert found > (0 if "cylinder" in kinds else 20)  # mostly the numpy path there


def test_first_build_makes_no_value_keys() -> None:
    obstacles, robot, goal = random_scene(8, 3, 9, ["sphere", "box"], robot_points=6)
    updater = StarWorldUpdater()
    updater.update(obstacles, robot=robot, goal=goal)
    assert updater._last is not None and updater._last.table._value_keys is None
    entries = updater.cache.entries()
    assert entries and all(callable(e.keys) for e in entries)
    # the keys made later are those the table makes for the members
    table = ObstacleTable(obstacles, direction_set(3))
    for entry in entries:
        members = entry.proxy.members if entry.proxy is not None else None
        if members is not None:
            assert entry.member_keys == tuple(table.value_key(m) for m in members)
    # a later build of moved copies rebuilds what changed and reuses the rest
    moved = [o.translated(np.full(3, 0.05)) if k == 0 else o for k, o in enumerate(obstacles)]
    again = updater.update(moved, robot=robot, goal=goal)
    fresh = StarWorld.build(moved, robot=robot, goal=goal)
    assert [p.members for p in again.proxies] == [p.members for p in fresh.proxies]
    assert updater.cache.hits > 0


def test_lookup_with_deferred_keys() -> None:
    cache = ProxyCache()
    cluster = frozenset((0, 1))
    calls: list[int] = []

    def keys() -> tuple[object, ...]:
        calls.append(1)
        return ("a", "b")

    assert cache.lookup(cluster, False, keys, (0.0, 0.0)) is None
    assert not calls  # nothing retained: the keys are not made
    entry = CachedProxy(keys, (0.0, 0.0), None, None)
    cache.store(cluster, False, entry)
    cache.advance()
    assert cache.lookup(cluster, False, ("a", "b"), (0.0, 0.0)) is entry
    assert cache.lookup(cluster, False, lambda: ("a", "b"), (0.0, 0.0)) is entry
    assert cache.lookup(cluster, False, ("a", "c"), (0.0, 0.0)) is None
    assert cache.lookup(cluster, False, ("a", None), (0.0, 0.0)) is None  # never matched
    assert cache.lookup(cluster, False, ("a", "b"), (0.0, 0.1)) is None
    assert len(calls) == 1  # the entry's keys are made once


def test_warm_up_leaves_nothing_to_compile() -> None:
    warm_up()
    modules = (_table_kernels, _build_kernels, _sphere_search, _shadow_kernels)

    def signatures() -> dict[str, int]:
        return {
            f"{m.__name__}.{name}": len(f.signatures)
            for m in modules
            for name, f in vars(m).items()
            if isinstance(f, CPUDispatcher)
        }

    before = signatures()
    for dim, kinds in [(3, ["sphere"]), (3, ["box"]), (2, ["ellipsoid"]), (3, ["sphere", "box"])]:
        for count in (2, 7, 15):
            for seed in range(4):
                obstacles, robot, goal = random_scene(
                    7000 * count + seed, dim, count, kinds, robot_points=10
                )
                StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    assert signatures() == before


def test_exact_proxy_of_a_sphere_is_unchanged() -> None:
    sphere = swqp.Sphere([0.1, 0.2, 0.3], 0.25, velocity=[0.0, 0.1, 0.0])
    world_ = StarWorld.build([sphere], robot=np.array([[1.0, 1.0, 1.0]]), goal=np.zeros(3))
    (proxy,) = world_.proxies
    radius = min(StarWorldParams().kernel_radius_m, 0.5 * 0.25)
    expected = np.asarray(sphere.center) + radius * world._SIMPLEX[3]
    assert proxy.kernel_points.tobytes() == expected.tobytes()
    assert proxy.velocity.tolist() == [0.0, 0.1, 0.0] and proxy.is_moving
    assert not proxy.kernel_points.flags.writeable
