"""Scenarios (the six of the paper), the TOML loader, and obstacle motion models."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest

import swqp
from swqp.errors import InvalidInputError, ScenarioError
from swqp.motion import (
    LinearMotion,
    SinusoidalMotion,
    StaticMotion,
    WaypointMotion,
    obstacle_at,
)
from swqp.scenario import Scenario, list_scenarios, load_scenario, scenario_path

#: straight start-goal end-effector distances of the paper's Table (m)
PAPER_STRAIGHT_M = {
    "test": 0.384,
    "overlap": 0.420,
    "simple": 0.843,
    "moderate": 0.910,
    "corridor": 1.040,
    "wall": 0.640,
}
#: (obstacles, moving obstacles) per scenario, from the paper's descriptions
PAPER_COUNTS = {
    "test": (1, 0),
    "overlap": (2, 0),
    "simple": (4, 2),
    "moderate": (6, 3),
    "corridor": (7, 1),
    "wall": (3, 0),
}
NAMES = sorted(PAPER_STRAIGHT_M)
TIMES = np.arange(0.0, 60.0 + 1e-9, 0.05)


@pytest.fixture(scope="module")
def panda() -> swqp.Panda:
    return swqp.Panda()


def _start_state(panda: swqp.Panda, sc: Scenario) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    panda.forward(sc.start_q)
    p0, p1 = panda.capsule_segments()
    return panda.ee_position().copy(), p0.copy(), p1.copy()


# ------------------------------------------------------------------ the six files
def test_the_six_paper_scenarios_are_shipped() -> None:
    assert set(NAMES) <= set(list_scenarios())


@pytest.mark.parametrize("name", NAMES)
def test_scenario_loads_with_the_paper_settings(name: str) -> None:
    sc = load_scenario(name)
    assert sc.name == name
    assert sc.description
    assert sc.margin_m == pytest.approx(0.10)
    assert sc.timeout_s == pytest.approx(60.0)
    assert sc.success_tol_m == pytest.approx(0.02)
    n, n_moving = PAPER_COUNTS[name]
    assert sc.num_obstacles == n
    assert sum(not m.is_static for _, m in sc.obstacles) == n_moving
    assert all(isinstance(o, swqp.Sphere) for o, _ in sc.obstacles)


@pytest.mark.parametrize("name", NAMES)
def test_straight_distance_matches_the_paper(panda: swqp.Panda, name: str) -> None:
    sc = load_scenario(name)
    ee, _, _ = _start_state(panda, sc)
    assert np.linalg.norm(sc.goal - ee) == pytest.approx(PAPER_STRAIGHT_M[name], abs=0.01)


@pytest.mark.parametrize("name", NAMES)
def test_start_is_comfortable_and_clear(panda: swqp.Panda, name: str) -> None:
    sc = load_scenario(name)
    assert np.all(sc.start_q > panda.q_min + 0.1)
    assert np.all(sc.start_q < panda.q_max - 0.1)
    ee, p0, p1 = _start_state(panda, sc)
    assert ee[2] >= 0.2
    for obs in sc.inflated_obstacles_at(0.0):
        assert obs.signed_distance(ee)[0] > 0.02
        caps = obs.segment_distance(p0, p1).distance - panda.capsule_radii
        assert np.min(caps) > 0.0, f"{name}: a start link capsule is inside {obs}"


@pytest.mark.parametrize("name", NAMES)
def test_goal_is_reachable_and_clear_at_all_times(name: str) -> None:
    sc = load_scenario(name)
    g = sc.goal
    assert 0.3 <= g[0] <= 0.7 and g[2] >= 0.2
    shoulder = np.array([0.0, 0.0, 0.333])
    assert np.linalg.norm(g - shoulder) < 0.78  # Panda reach ~0.855 m
    for t in TIMES:
        for obs in sc.inflated_obstacles_at(float(t)):
            assert obs.signed_distance(g)[0] >= 0.03, f"{name}: goal inside {obs} at t={t}"


@pytest.mark.parametrize("name", NAMES)
def test_obstacles_block_the_straight_path(panda: swqp.Panda, name: str) -> None:
    sc = load_scenario(name)
    ee, _, _ = _start_state(panda, sc)
    line = ee + np.linspace(0.0, 1.0, 400)[:, None] * (sc.goal - ee)
    blocked_at_start = any(np.any(o.contains(line)) for o in sc.obstacles_at(0.0))
    assert blocked_at_start, f"{name}: the straight path misses every uninflated obstacle"


def test_corridor_has_a_navigable_gap_that_inflation_nearly_closes() -> None:
    sc = load_scenario("corridor")
    walls = [o for o, m in sc.obstacles if m.is_static]
    near = [o for o in walls if o.center[0] < sc.goal[0]]
    far = [o for o in walls if o.center[0] > sc.goal[0]]
    assert len(near) == len(far) == 3
    gap = min(f.center[0] - f.radius for f in far) - max(n.center[0] + n.radius for n in near)
    assert 0.2 <= gap <= 0.3
    inflated_gap = gap - 2 * sc.margin_m
    assert 0.0 < inflated_gap < 0.1
    # the spheres of each wall overlap once inflated: each wall is one cluster
    for wall in (near, far):
        wall = sorted(wall, key=lambda o: o.center[1])
        for a, b in zip(wall[:-1], wall[1:], strict=True):
            assert np.linalg.norm(a.center - b.center) < a.radius + b.radius + 2 * sc.margin_m


def test_overlap_spheres_overlap_and_simple_static_pair_merges_only_inflated() -> None:
    a, b = (o for o, _ in load_scenario("overlap").obstacles)
    assert np.linalg.norm(a.center - b.center) < a.radius + b.radius
    sc = load_scenario("simple")
    static = [o for o, m in sc.obstacles if m.is_static]
    assert len(static) == 2
    gap = np.linalg.norm(static[0].center - static[1].center) - static[0].radius - static[1].radius
    assert 0.0 < gap < 2 * sc.margin_m


def test_moderate_pairs_cluster_and_separate_as_they_move() -> None:
    sc = load_scenario("moderate")
    merged_counts = set()
    for t in np.arange(0.0, 30.0, 0.5):
        obs = sc.inflated_obstacles_at(float(t))
        pairs = sum(
            np.linalg.norm(a.center - b.center) < a.radius + b.radius
            for i, a in enumerate(obs)
            for b in obs[i + 1 :]
        )
        merged_counts.add(int(pairs))
    assert len(merged_counts) > 1  # the overlap structure changes over time


# -------------------------------------------------------------------- the loader
def test_unknown_name_lists_valid_names() -> None:
    with pytest.raises(ScenarioError, match="valid names: .*wall"):
        load_scenario("no_such_scenario")


def test_missing_path_is_a_scenario_error(tmp_path) -> None:
    with pytest.raises(ScenarioError, match="does not exist"):
        load_scenario(tmp_path / "missing.toml")


GOOD = """
name = "mine"
description = "d"
start_q = [0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]
goal = [0.5, 0.0, 0.4]
control_rate_hz = 50.0

[[obstacles]]
type = "sphere"
center = [0.5, 0.2, 0.4]
radius = 0.05
[obstacles.motion]
type = "linear"
velocity = [0.0, 0.1, 0.0]
lower = [-inf, 0.1, -inf]
upper = [inf, 0.3, inf]

[[obstacles]]
type = "ellipsoid"
center = [0.5, -0.2, 0.4]
axes = [0.05, 0.1, 0.07]
rpy_deg = [0.0, 0.0, 30.0]
[obstacles.motion]
type = "waypoints"
points = [[0.5, -0.3, 0.4], [0.6, -0.3, 0.4]]
speed_mps = 0.05
loop = true

[[obstacles]]
type = "box"
center = [0.3, 0.3, 0.2]
half_extents = [0.05, 0.05, 0.1]

[[obstacles]]
type = "cylinder"
center = [0.3, -0.3, 0.2]
radius = 0.05
half_height = 0.1
rotation = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
[obstacles.motion]
type = "sinusoidal"
amplitude = [0.0, 0.0, 0.1]
frequency_hz = 0.2
"""


def _write(tmp_path, text: str):
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_every_shape_and_motion_loads_from_toml(tmp_path) -> None:
    sc = load_scenario(_write(tmp_path, GOOD))
    assert sc.name == "mine" and sc.control_rate_hz == 50.0
    kinds = [type(o).__name__ for o, _ in sc.obstacles]
    assert kinds == ["Sphere", "Ellipsoid", "Box", "Cylinder"]
    motions = [type(m).__name__ for _, m in sc.obstacles]
    assert motions == ["LinearMotion", "WaypointMotion", "StaticMotion", "SinusoidalMotion"]
    ell = sc.obstacles[1][0]
    assert np.allclose(ell.rotation[:, 0], [math.cos(math.pi / 6), math.sin(math.pi / 6), 0.0])
    moved = sc.obstacles_at(1.5)  # the linear one bounced off y = 0.3 at t = 1
    assert np.allclose(moved[0].center, [0.5, 0.25, 0.4])
    assert np.allclose(moved[0].velocity, [0.0, -0.1, 0.0])


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda s: s.replace("goal = [0.5, 0.0, 0.4]", ""), "missing required key 'goal'"),
        (lambda s: s.replace("goal = [0.5, 0.0, 0.4]", "goal = [0.5, 0.0]"), "goal must have 3"),
        (lambda s: s.replace('type = "box"', 'type = "torus"'), r"obstacles\[2\]: 'type'"),
        (
            lambda s: s.replace(
                'radius = 0.05\n[obstacles.motion]\ntype = "linear"',
                'radius = -0.05\n[obstacles.motion]\ntype = "linear"',
            ),
            r"obstacles\[0\]",
        ),
        (
            lambda s: s.replace("speed_mps = 0.05", "speed = 0.05"),
            r"obstacles\[1\]\.motion: unknown key",
        ),
        (
            lambda s: s.replace("frequency_hz = 0.2", 'frequency_hz = "fast"'),
            "frequency_hz must be",
        ),
        (
            lambda s: s.replace('type = "sinusoidal"', 'type = "teleport"'),
            r"obstacles\[3\]\.motion",
        ),
        (lambda s: s + "\ncolour = 3\n", "unknown key"),
        (lambda s: s.replace("half_extents", "half_extent"), "half_extent"),
        (lambda s: s.replace("[[obstacles]]", "[[obstacles]", 1), "not valid TOML"),
    ],
)
def test_malformed_files_say_what_is_wrong(tmp_path, edit, match: str) -> None:
    with pytest.raises(ScenarioError, match=match):
        load_scenario(_write(tmp_path, edit(GOOD)))


def _binary(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_bytes(b"\x7fELF\x02\x01\x01\x00\x00\x00\x00")
    return path


def _latin1(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_bytes(GOOD.replace('description = "d"', 'description = "caf\xe9"').encode("latin-1"))
    return path


def _folder(tmp_path):
    path = tmp_path / "scene.toml"
    path.mkdir()
    return path


@pytest.mark.parametrize(
    ("make", "problem"),
    [
        (_binary, "is a binary file, not TOML text"),
        (_latin1, r"is not UTF-8 text \(byte 0xe9 at offset \d+\)"),
        (_folder, "is a directory"),
    ],
    ids=["binary", "not-utf8", "directory"],
)
def test_files_that_are_not_toml_text_are_scenario_errors(tmp_path, make, problem) -> None:
    path = make(tmp_path)
    with pytest.raises(
        ScenarioError, match=f"scenario file {re.escape(repr(str(path)))} {problem}"
    ):
        load_scenario(path)


@pytest.mark.skipif(not Path("/dev/null").exists(), reason="needs /dev/null")
def test_a_device_is_not_read_as_a_scenario() -> None:
    with pytest.raises(ScenarioError, match="'/dev/null' is not a regular file"):
        load_scenario("/dev/null")


def test_an_unreadable_file_is_a_scenario_error(tmp_path, monkeypatch) -> None:
    path = _write(tmp_path, GOOD)

    def denied(self):
        raise PermissionError(13, "Permission denied", str(self))

    # chmod cannot make a file unreadable for root, who runs the tests in CI
    monkeypatch.setattr(Path, "read_bytes", denied)
    with pytest.raises(
        ScenarioError, match=f"cannot read scenario file '{path}': Permission denied$"
    ):
        load_scenario(path)


def test_names_resolve_to_files_in_the_scenario_directory() -> None:
    assert scenario_path("wall").name == "wall.toml"


# ------------------------------------------------------------- in-code scenarios
def test_scenario_in_code_normalises_obstacles() -> None:
    sphere = swqp.Sphere([0.5, 0.0, 0.4], 0.05)
    moving = swqp.Sphere([0.5, 0.2, 0.4], 0.05)
    motion = SinusoidalMotion(moving.center, [0.0, 0.1, 0.0], 0.5)
    sc = Scenario("s", "", np.zeros(7), [0.5, 0.0, 0.5], [sphere, (moving, motion), (sphere, None)])
    assert [type(m) for _, m in sc.obstacles] == [StaticMotion, SinusoidalMotion, StaticMotion]
    assert sc.is_dynamic
    assert np.allclose(sc.obstacles_at(0.5)[1].center, [0.5, 0.3, 0.4])
    assert sc.with_(timeout_s=5.0).timeout_s == 5.0


def test_scenario_rejects_a_motion_that_does_not_start_at_the_obstacle() -> None:
    sphere = swqp.Sphere([0.5, 0.0, 0.4], 0.05)
    with pytest.raises(InvalidInputError, match="must start at the obstacle"):
        Scenario("s", "", np.zeros(7), [0.5, 0.0, 0.5], [(sphere, StaticMotion([0.0, 0.0, 0.0]))])


# ---------------------------------------------------------------- motion models
MOTIONS = [
    StaticMotion([0.1, 0.2, 0.3]),
    LinearMotion([0.0, 0.0, 0.0], [0.1, -0.2, 0.05]),
    LinearMotion([0.0, 0.0, 0.0], [0.1, -0.2, 0.05], [-0.1, -0.15, -1], [0.2, 0.1, 1], bounce=True),
    LinearMotion([0.0, 0.0, 0.0], [0.1, -0.2, 0.0], [-0.1, -0.15, -1], [0.2, 0.1, 1], bounce=False),
    SinusoidalMotion([0.4, 0.0, 0.3], [0.1, 0.0, 0.05], 0.3, 0.7),
    WaypointMotion([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.3, 0.1]], 0.1, loop=False),
    WaypointMotion([[0.0, 0.0, 0.0], [0.2, 0.0, 0.0], [0.2, 0.3, 0.1]], 0.1, loop=True),
]


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: type(m).__name__)
def test_velocity_is_the_derivative_of_position(motion) -> None:
    h = 1e-6
    for t in np.linspace(0.013, 20.0, 157):
        fd = (motion.position(t + h) - motion.position(t - h)) / (2 * h)
        v = motion.velocity(t)
        # skip the kinks (bounces, waypoints), where the one-sided velocities differ
        fwd = (motion.position(t + h) - motion.position(t)) / h
        bwd = (motion.position(t) - motion.position(t - h)) / h
        if np.allclose(fwd, bwd, atol=1e-6):
            assert np.allclose(v, fd, atol=1e-5), (t, v, fd)


@pytest.mark.parametrize("motion", MOTIONS, ids=lambda m: type(m).__name__)
def test_motion_starts_at_its_start(motion) -> None:
    start = motion.points[0] if isinstance(motion, WaypointMotion) else motion.start
    assert np.allclose(motion.position(0.0), start)


def test_bounded_linear_motion_stays_inside_and_bounces() -> None:
    m = MOTIONS[2]
    pos = np.array([m.position(t) for t in np.linspace(0, 30, 3001)])
    assert np.all(pos >= m.lower - 1e-12) and np.all(pos <= m.upper + 1e-12)
    assert np.isclose(pos[:, 0].max(), 0.2, atol=1e-3) and np.isclose(
        pos[:, 0].min(), -0.1, atol=1e-3
    )
    stop = MOTIONS[3]
    assert np.allclose(stop.position(100.0)[:2], [0.2, -0.15])
    assert np.allclose(stop.velocity(100.0), 0.0)


def test_sinusoid_and_waypoints_periodicity() -> None:
    s = MOTIONS[4]
    assert np.allclose(s.position(0.0), s.position(1.0 / s.frequency_hz))
    assert np.allclose(s.mean, s.start - s.amplitude * math.sin(s.phase_rad))
    stop, loop = MOTIONS[5], MOTIONS[6]
    assert np.allclose(stop.position(1e3), [0.2, 0.3, 0.1]) and np.allclose(stop.velocity(1e3), 0)
    lap = loop.path_length / loop.speed_mps
    assert np.allclose(loop.position(0.37), loop.position(0.37 + 3 * lap))
    assert np.linalg.norm(loop.velocity(1.0)) == pytest.approx(0.1)


def test_obstacle_at_carries_the_current_velocity() -> None:
    sphere = swqp.Sphere([0.4, 0.0, 0.3], 0.05)
    m = SinusoidalMotion(sphere.center, [0.0, 0.1, 0.0], 0.5)
    moved = obstacle_at(sphere, m, 0.25)
    assert np.allclose(moved.center, m.position(0.25))
    assert np.allclose(moved.velocity, m.velocity(0.25))
    assert moved.radius == sphere.radius
    assert obstacle_at(sphere, None, 3.0) is sphere


def test_motion_rejects_bad_parameters() -> None:
    with pytest.raises(InvalidInputError):
        SinusoidalMotion([0, 0, 0], [0, 0, 1], 0.0)
    with pytest.raises(InvalidInputError):
        WaypointMotion([[0, 0, 0]], 0.1)
    with pytest.raises(InvalidInputError):
        LinearMotion([1.0, 0, 0], [0.1, 0, 0], [-1, -1, -1], [0.5, 1, 1])
