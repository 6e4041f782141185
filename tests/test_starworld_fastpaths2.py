"""The first-candidate shortcut of the kernel search gives the search's own kernel.

:meth:`_Builder._common_kernel` returns the common point's kernel without scoring the
other candidates when the common point would score exactly 0 (the search's minimum).
Every search of random scenes is run with and without the shortcut and the kernels
(centre, radius, certificates, side) must be the same bit for bit, as must the
worlds.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_starworld_scenes import random_scene

from swqp.starworld import StarWorld
from swqp.starworld.world import _Builder, _Kernel

M = 0.1
#: (dimension, shape kinds): the benchmark families, mixed non-ball scenes, with balls
FAMILIES = [
    (3, ["box"]),
    (2, ["ellipsoid"]),
    (3, ["ellipsoid"]),
    (2, ["box"]),
    (3, ["box", "ellipsoid", "cylinder"]),
    (3, ["box", "sphere"]),
]


def _same_kernel(a: _Kernel | None, b: _Kernel | None) -> bool:
    if a is None or b is None:
        return a is b
    return (
        a.center.tobytes() == b.center.tobytes()
        and a.radius == b.radius
        and a.separators.shape == b.separators.shape
        and a.separators.tobytes() == b.separators.tobytes()
        and a.valid.tobytes() == b.valid.tobytes()
        and a.side.tobytes() == b.side.tobytes()
    )


def _world_bytes(world: StarWorld) -> list[object]:
    out: list[object] = [world.status, world.shrink.tobytes()]
    for p in world.proxies:
        pieces = p.pieces
        out += [p.members, p.kernel_points.tobytes(), p.bounding_ball()[1]]
        if pieces is not None:
            out += [pieces[0].tobytes(), pieces[1].tobytes()]
    for key in sorted(world.memory, key=sorted):
        out += [sorted(key), world.memory[key].center.tobytes()]  # type: ignore[union-attr]
    return out


@pytest.mark.parametrize(("dim", "kinds"), FAMILIES)
def test_common_kernel_is_the_winner_of_the_full_search(
    dim: int, kinds: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Each search with the shortcut returns what the search without it returns."""
    search = _Builder._select_kernel
    shortcut = _Builder._common_kernel
    taken = 0

    def counted(self: _Builder, *args: object) -> _Kernel | None:
        nonlocal taken
        kernel = shortcut(self, *args)  # type: ignore[arg-type]
        taken += kernel is not None
        return kernel

    def compared(
        self: _Builder, members: np.ndarray, cluster: frozenset[int], restricted: bool
    ) -> _Kernel | None:
        fast = search(self, members, cluster, restricted)
        self._common_kernel = lambda *args: None  # type: ignore[method-assign]
        try:
            full = search(self, members, cluster, restricted)
        finally:
            del self._common_kernel
        assert _same_kernel(fast, full), (sorted(cluster), restricted)
        return fast

    monkeypatch.setattr(_Builder, "_common_kernel", counted)
    monkeypatch.setattr(_Builder, "_select_kernel", compared)
    for seed in range(12):
        count = 3 + 4 * (seed % 4)
        obstacles, robot, goal = random_scene(9100 + seed, dim, count, kinds, robot_points=8)
        world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=M)
        # the second tick keeps or searches again with the memory of the first
        StarWorld.build(obstacles, robot=robot + 0.004, goal=goal, margin=M, memory=world.memory)
    if "sphere" not in kinds:
        assert taken > 0  # the shortcut was taken (and checked) in these scenes


@pytest.mark.parametrize(("dim", "kinds"), FAMILIES[:3])
def test_worlds_with_and_without_the_shortcut_are_the_same(
    dim: int, kinds: list[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    """Whole worlds (pieces, kernels, memory) are bit-identical without the shortcut."""
    scenes = [random_scene(9300 + s, dim, 6 + 7 * s, kinds, robot_points=10) for s in range(4)]
    fast = [_world_bytes(StarWorld.build(o, robot=r, goal=g, margin=M)) for o, r, g in scenes]
    monkeypatch.setattr(_Builder, "_common_kernel", lambda self, *args: None)
    full = [_world_bytes(StarWorld.build(o, robot=r, goal=g, margin=M)) for o, r, g in scenes]
    assert fast == full
