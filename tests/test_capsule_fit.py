"""Capsule fitting (``swqp.robots.capsule_fit``) and its disk cache (``swqp.robots.mesh_files``)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from swqp.robots.capsule_fit import (
    FitParams,
    FittedCapsule,
    capsule_excess,
    capsule_volume,
    fit_capsule,
    fit_capsules,
    fit_cylinder,
    min_enclosing_circle,
)
from swqp.robots.mesh_files import FIT_VERSION, cache_dir, mesh_capsules, mujoco_mesh

trimesh = pytest.importorskip("trimesh")


def _capsule_surface_points(p0, p1, radius, count=400, seed=0) -> np.ndarray:
    """Points on the surface of a capsule (its axis points pushed out by the radius)."""
    rng = np.random.default_rng(seed)
    t = rng.uniform(-0.3, 1.3, count)
    axis = np.clip(t, 0.0, 1.0)[:, None] * (p1 - p0) + p0
    direction = rng.normal(size=(count, 3))
    seg = (p1 - p0) / np.linalg.norm(p1 - p0)
    inside = (t > 0.0) & (t < 1.0)
    direction[inside] -= (direction[inside] @ seg)[:, None] * seg  # cylinder part: radial
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    return axis + radius * direction


def test_min_enclosing_circle_holds_every_point_and_touches_the_boundary():
    rng = np.random.default_rng(1)
    for _ in range(20):
        points = rng.normal(size=(int(rng.integers(1, 60)), 2)) * rng.uniform(0.01, 1.0, 2)
        center, radius = min_enclosing_circle(points)
        gaps = np.linalg.norm(points - center, axis=1)
        assert gaps.max() <= radius + 1e-9
        # the smallest circle: two or three points on it (one for a single point)
        assert np.sum(np.abs(gaps - radius) < 1e-7) >= min(2, len(points))
        # and no smaller circle about a nearby centre holds them all
        for offset in rng.normal(size=(10, 2)) * 1e-3 * max(radius, 1e-3):
            assert np.linalg.norm(points - center - offset, axis=1).max() >= radius - 1e-12


def test_fit_recovers_a_capsule_from_its_surface():
    p0, p1, radius = np.array([0.1, -0.2, 0.3]), np.array([0.3, 0.1, 0.2]), 0.05
    points = _capsule_surface_points(p0, p1, radius)
    fit = fit_capsule(points)
    assert capsule_excess((fit,), points).max() <= 0.0
    truth = capsule_volume(float(np.linalg.norm(p1 - p0)), radius)
    assert fit.volume <= 1.02 * truth  # sampled surface: a little smaller or equal
    assert fit.radius == pytest.approx(radius, rel=0.02)


def test_cylinder_fit_beats_the_capsule_on_its_axis_and_is_a_ball_when_flat():
    tall = fit_cylinder(radius=0.05, half_length=0.2)
    # a slightly larger radius shortens the segment by sqrt(R^2 - r^2), which wins at first
    assert 0.05 < tall.radius < 0.052
    assert tall.volume < capsule_volume(0.4, 0.05)
    assert tall.p0[:2] == pytest.approx([0, 0]) and tall.p1[:2] == pytest.approx([0, 0])
    flat = fit_cylinder(radius=0.1, half_length=0.01)
    assert flat.length == pytest.approx(0.0, abs=1e-9)
    assert flat.radius == pytest.approx(math.hypot(0.1, 0.01), rel=1e-4)
    # both hold the rims
    for capsule, (r, h) in ((tall, (0.05, 0.2)), (flat, (0.1, 0.01))):
        a = np.linspace(0, 2 * np.pi, 64)
        rim = np.concatenate([np.column_stack([r * np.cos(a), r * np.sin(a), np.full(64, z)])
                              for z in (-h, h)])  # fmt: skip
        assert capsule_excess((capsule,), rim).max() <= 1e-9


def _l_shape(seed: int = 0) -> np.ndarray:
    """Vertices of two boxes forming an L: one capsule would be about 3x their hull."""
    long_bar = np.array(np.meshgrid([0, 0.4], [0, 0.04], [0, 0.04])).reshape(3, -1).T
    foot = np.array(np.meshgrid([0, 0.04], [0, 0.04], [0, 0.3])).reshape(3, -1).T
    rot = Rotation.from_rotvec([0.3, -0.2, 0.5]).as_matrix()
    return np.vstack([long_bar, foot]) @ rot.T + [0.1, 0.2, -0.1]


def test_a_shape_one_capsule_fits_badly_is_split_and_still_contained():
    points = _l_shape()
    single = fit_capsules(points, FitParams(max_pieces=1))
    split = fit_capsules(points, FitParams(max_pieces=3))
    assert len(single.capsules) == 1
    assert len(split.capsules) >= 2
    assert split.capsule_volume < 0.6 * single.capsule_volume
    assert split.hull_volume == pytest.approx(single.hull_volume)
    # the pieces hold the whole convex hull, not only its vertices: random convex
    # combinations of the vertices are inside their union
    rng = np.random.default_rng(0)
    weights = rng.dirichlet(np.full(points.shape[0], 0.3), size=3000)
    assert capsule_excess(split.capsules, weights @ points).max() <= 0.0
    assert capsule_excess(split.capsules, points).max() <= -0.5 * FitParams().radius_pad_m


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    count=st.integers(1, 120),
    flat=st.sampled_from([None, 0, 1, 2]),
)
def test_every_point_is_inside_its_capsules(seed: int, count: int, flat: int | None):
    """Any cloud (flat, single point, elongated) ends up inside its capsules."""
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(count, 3)) * rng.uniform(0.005, 0.5, 3)
    if flat is not None:
        points[:, flat] = 0.0  # a planar shape: no hull volume
    fit = fit_capsules(points)
    assert 1 <= len(fit.capsules) <= FitParams().max_pieces
    assert capsule_excess(fit.capsules, points).max() <= 0.0
    assert all(np.isfinite(c.radius) and c.radius >= 0.0 for c in fit.capsules)


def test_transformed_capsule_moves_with_its_frame():
    capsule = FittedCapsule(np.zeros(3), np.array([0.0, 0.0, 0.1]), 0.02)
    rot = Rotation.from_rotvec([0.0, np.pi / 2, 0.0]).as_matrix()
    moved = capsule.transformed(rot, np.array([1.0, 0.0, 0.0]))
    np.testing.assert_allclose(moved.p1, [1.1, 0.0, 0.0], atol=1e-12)
    assert moved.radius == capsule.radius


# ---------------------------------------------------------------------- the cache
@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("SWQP_CACHE_DIR", str(tmp_path / "cache"))
    return tmp_path / "cache"


def _box_file(path, extents=(0.1, 0.04, 0.3)):
    trimesh.creation.box(extents=extents).export(str(path))
    return path


def test_mesh_fit_is_cached_by_the_file_hash_and_a_corrupt_entry_is_refitted(cache, tmp_path):
    mesh = _box_file(tmp_path / "box.stl")
    first = mesh_capsules(mesh)
    assert cache_dir() == cache
    entries = list((cache / "capsules").glob("*.json"))
    assert len(entries) == 1
    vertices = np.asarray(trimesh.load(str(mesh)).vertices)
    assert capsule_excess(first.capsules, vertices).max() <= 0.0
    assert first.hull_volume == pytest.approx(0.1 * 0.04 * 0.3)

    again = mesh_capsules(mesh)  # from the cache: the same values
    assert [c.radius for c in again.capsules] == [c.radius for c in first.capsules]

    for garbage in ("not json", json.dumps({"version": FIT_VERSION, "capsules": [[1, 2]]}),
                    json.dumps({"version": FIT_VERSION, "hull_volume": 1.0,
                                "capsules": [[[0, 0, 0], [0, 0, 1], -1.0]]})):  # fmt: skip
        entries[0].write_text(garbage)
        refit = mesh_capsules(mesh)
        np.testing.assert_allclose(refit.capsules[0].p0, first.capsules[0].p0)
        assert json.loads(entries[0].read_text())["version"] == FIT_VERSION  # written again

    # another file (another hash) gets its own entry; a scale is part of the key
    _box_file(mesh, extents=(0.2, 0.04, 0.3))
    bigger = mesh_capsules(mesh)
    scaled = mesh_capsules(mesh, scale=np.array([0.5, 1.0, 1.0]))
    assert len(list((cache / "capsules").glob("*.json"))) == 3
    assert bigger.hull_volume == pytest.approx(2 * first.hull_volume)
    assert scaled.hull_volume == pytest.approx(first.hull_volume)


def test_meshes_mujoco_cannot_read_are_converted_to_stl_once(cache, tmp_path):
    obj = _box_file(tmp_path / "box.obj")
    assert mujoco_mesh(obj) == obj  # MuJoCo reads OBJ itself
    ply = _box_file(tmp_path / "box.ply")
    stl = mujoco_mesh(ply)
    assert stl.suffix == ".stl" and stl.parent == cache / "meshes"
    np.testing.assert_allclose(trimesh.load(str(stl)).bounds, trimesh.load(str(ply)).bounds)
    stl.write_bytes(stl.read_bytes()[:100])  # a cut file is converted again
    assert mujoco_mesh(ply) == stl and stl.stat().st_size > 100
