"""Property-based checks of the star-world invariants over random 2-D and 3-D scenes.

Scenes mix spheres with every other importable shape (ellipsoids, boxes, cylinders),
inflated by 0.1 m, with three robot points and a goal outside every obstacle. For
each scene the invariants of :func:`check_invariants` must hold: members inside
their proxy, excluded points outside every proxy, star-shapedness along rays,
reference point in CH(K) and K inside, kernel admissible by the exact ray test, Γ
consistent with containment, outward normals, pairwise disjoint proxies (unless
the status reports an overlap fallback), and identical output on repeated calls.
"""

from __future__ import annotations

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_starworld_scenes import available_kinds, check_invariants, random_scene, same_world

from swqp.starworld import StarWorld

FAST = settings(
    max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)
SLOW = settings(
    max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


def _run(seed: int, dim: int, count: int, spheres_only: bool) -> None:
    kinds = ["sphere"] if spheres_only else available_kinds(dim)
    obstacles, robot, goal = random_scene(seed, dim, count, kinds)
    world = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    check_invariants(world, obstacles, robot, goal, seed)
    again = StarWorld.build(obstacles, robot=robot, goal=goal, margin=0.1)
    assert same_world(world, again)


scene = st.tuples(st.integers(0, 2**31 - 1), st.integers(1, 8), st.booleans())


@pytest.mark.parametrize("dim", [2, 3])
@FAST
@given(case=scene)
def test_invariants(dim: int, case: tuple[int, int, bool]) -> None:
    seed, count, spheres_only = case
    _run(seed, dim, count, spheres_only)


@pytest.mark.slow
@pytest.mark.parametrize("dim", [2, 3])
@SLOW
@given(case=st.tuples(st.integers(0, 2**31 - 1), st.integers(1, 15), st.booleans()))
def test_invariants_many(dim: int, case: tuple[int, int, bool]) -> None:
    seed, count, spheres_only = case
    _run(seed, dim, count, spheres_only)
