"""``viewer="video"``: an MP4 rendered offscreen that shows the arm, obstacles, proxies, trace."""

from __future__ import annotations

import math
import sys

import mujoco
import numpy as np
import pytest
import trimesh

import swqp
from swqp.errors import InvalidInputError, ViewerError
from swqp.scenario import load_scenario
from swqp.sim_world import build_world
from swqp.simulation import simulate
from swqp.video import VideoOptions, VideoRecorder, gl_backend, proxy_surface

iio = pytest.importorskip("imageio.v2", reason="needs the extra swqp[video]")
pytest.importorskip("imageio_ffmpeg", reason="needs the extra swqp[video]")

FPS = 30.0


@pytest.fixture(scope="module")
def test_scenario() -> swqp.Scenario:
    return load_scenario("test").with_(timeout_s=2.0)


@pytest.fixture(scope="module")
def video(tmp_path_factory, test_scenario):
    """A 2 s starworld run of the ``test`` scenario written as a video."""
    path = tmp_path_factory.mktemp("video") / "test.mp4"
    result = simulate(
        test_scenario,
        mode="starworld",
        viewer="video",
        video_path=path,
        video_options=VideoOptions(fps=FPS),
    )
    reader = iio.get_reader(str(path))
    frames = [np.asarray(f) for f in reader]
    meta = reader.get_meta_data()
    reader.close()
    return path, result, frames, meta


@pytest.fixture(scope="module")
def world_state(test_scenario):
    """The compiled world at the start pose of the scenario, and the star world of tick 0."""
    robot = swqp.Panda()
    model = build_world(test_scenario, robot.xml_path)
    data = mujoco.MjData(model)
    for name, q in zip(robot.joint_names, test_scenario.start_q, strict=True):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        data.qpos[model.jnt_qposadr[jid]] = q
    mujoco.mj_forward(model, data)
    tcp = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "tcp")
    ee = data.site_xpos[tcp].copy()
    cmd = swqp.Controller(robot, mode="starworld").step(
        test_scenario.start_q, test_scenario.goal, test_scenario.obstacles_at(0.0), 0.01
    )
    return robot, model, data, ee, cmd.world


def _recorder(tmp_path, model, data, test_scenario, ee, camera=None, **options) -> VideoRecorder:
    return VideoRecorder(
        model,
        tmp_path / "probe.mp4",
        camera=camera,
        options=VideoOptions(show_text=False, **options),
        start=ee,
        goal=test_scenario.goal,
        points=data.xpos[1:],
    )


def _changed(a: np.ndarray, b: np.ndarray) -> float:
    """Fraction of pixels whose colour differs by more than 30 (of 255) in some channel."""
    return float(np.mean(np.max(np.abs(a.astype(int) - b.astype(int)), axis=2) > 30))


# ------------------------------------------------------------------ the video
def test_video_has_one_frame_per_frame_period_of_simulated_time(video):
    path, result, frames, meta = video
    assert path.stat().st_size > 10_000
    assert result.sim_time == pytest.approx(2.0, abs=1e-6)
    assert len(frames) == math.floor(result.sim_time * FPS + 1e-6) + 1 == 61
    assert meta["fps"] == pytest.approx(FPS)
    assert frames[0].shape == (480, 640, 3)


def test_video_frames_show_a_scene_that_moves(video):
    _, _, frames, _ = video
    for k in (0, 30, 60):
        frame = frames[k].astype(float)
        assert frame.std() > 20.0  # not a blank or uniform image
        assert len(np.unique(frames[k].reshape(-1, 3) // 16, axis=0)) > 50
    # the arm moves during the run: late frames differ from the first one
    assert _changed(frames[0], frames[60]) > 0.01


def test_video_records_without_trajectory_arrays(tmp_path):
    scenario = load_scenario("test").with_(timeout_s=0.2)
    path = tmp_path / "raw.mp4"
    result = simulate(
        scenario,
        mode="raw",
        viewer="video",
        video_path=path,
        record=False,
        video_options=VideoOptions(width=160, height=120, fps=20.0),
    )
    assert result.ee is None
    reader = iio.get_reader(str(path))
    assert sum(1 for _ in reader) == math.floor(result.sim_time * 20.0 + 1e-6) + 1
    reader.close()


# ---------------------------------------------------------------- the content
def test_frame_shows_the_arm(tmp_path, world_state, test_scenario):
    _, model, data, ee, world = world_state
    rec = _recorder(tmp_path, model, data, test_scenario, ee)
    try:
        with_arm = rec.render(0.0, data, ee, world)
        rec._renderer.option.geomgroup[2] = 0  # the Panda's visual geoms are group 2
        without_arm = rec.render(0.0, data, ee, world)
    finally:
        rec.close()
    assert _changed(with_arm, without_arm) > 0.05


def test_frame_shows_the_capsules_when_asked(tmp_path, world_state, test_scenario):
    """``show_capsules``: the arm's collision capsules (geom group 3) are drawn; a
    URDF arm's MJCF has its fitted capsules in that group too."""
    _, model, data, ee, world = world_state
    shown = _recorder(tmp_path, model, data, test_scenario, ee, show_capsules=True)
    hidden = _recorder(tmp_path, model, data, test_scenario, ee)
    try:
        with_capsules = shown.render(0.0, data, ee, world)
        without = hidden.render(0.0, data, ee, world)
    finally:
        shown.close()
        hidden.close()
    assert _changed(with_capsules, without) > 0.02
    from swqp.robots.library import example_arm  # noqa: PLC0415

    ur5 = mujoco.MjModel.from_xml_path(str(example_arm("ur5").xml_path))
    assert np.sum(ur5.geom_group == 3) == len(example_arm("ur5").capsules)


def test_frame_shows_the_obstacles_and_the_proxies(tmp_path, world_state, test_scenario):
    robot, model, data, ee, world = world_state
    rec = _recorder(tmp_path, model, data, test_scenario, ee)
    try:
        full = rec.render(0.0, data, ee, world)
        no_proxies = rec.render(0.0, data, ee, None)
        camera = rec.camera
    finally:
        rec.close()
    empty_model = build_world(test_scenario.with_(obstacles=()), robot.xml_path)
    empty_data = mujoco.MjData(empty_model)
    empty_data.qpos[:] = data.qpos
    mujoco.mj_forward(empty_model, empty_data)
    rec = _recorder(tmp_path, empty_model, empty_data, test_scenario, ee, camera)
    try:
        no_obstacles = rec.render(0.0, empty_data, ee, None)
    finally:
        rec.close()
    assert len(world.proxies) == 1
    assert _changed(full, no_proxies) > 0.005
    assert _changed(no_proxies, no_obstacles) > 0.01


def test_trace_is_drawn(tmp_path, world_state, test_scenario):
    _, model, data, ee, _ = world_state
    rec = _recorder(tmp_path, model, data, test_scenario, ee, show_proxies=False)
    try:
        for k in range(60):  # a 30 cm trace toward the goal
            rec.on_tick(0.0, data, ee + (test_scenario.goal - ee) * k / 60.0)
        traced = rec.render(0.0, data, ee)
        rec._trace.clear()
        plain = rec.render(0.0, data, ee)
    finally:
        rec.close()
    changed = np.max(np.abs(traced.astype(int) - plain.astype(int)), axis=2) > 30
    assert changed.sum() > 100  # a 4 px wide line, more than 25 px long
    red, green, blue = traced[changed].astype(float).mean(axis=0)
    assert red > 150 and green > 120 and blue < 100  # in the trace's yellow


def test_proxy_surface_lies_on_the_proxy_boundary(world_state):
    world = swqp.StarWorld.build(
        [swqp.Sphere([0.4, 0.0, 0.4], 0.15), swqp.Sphere([0.4, 0.18, 0.4], 0.15)],
        robot=np.array([0.0, 0.0, 0.4]),
        goal=np.array([0.8, 0.0, 0.4]),
    )
    directions = trimesh.creation.icosphere(subdivisions=2).vertices
    assert world.proxies and not world.proxies[0].is_exact
    for proxy in world.proxies:
        surface = proxy_surface(proxy, directions)
        np.testing.assert_allclose(proxy.gamma(surface), 1.0, atol=1e-9)


# ------------------------------------------------------------------- failures
def test_missing_extra_raises_viewer_error_before_simulating(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "imageio", None)
    monkeypatch.setitem(sys.modules, "imageio.v2", None)
    scenario = load_scenario("test").with_(timeout_s=60.0)
    with pytest.raises(ViewerError, match=r"swqp\[video\]"):
        simulate(scenario, viewer="video", video_path=tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_opengl_failure_raises_viewer_error_before_simulating(monkeypatch, tmp_path):
    def no_context(backend, width, height):
        raise RuntimeError("no EGL device")

    monkeypatch.setattr("swqp.video._gl_context", no_context)
    with pytest.raises(ViewerError, match="no EGL device.*MUJOCO_GL"):
        simulate(load_scenario("test"), viewer="video", video_path=tmp_path / "x.mp4")
    assert not (tmp_path / "x.mp4").exists()


def test_mujoco_gl_defaults_to_egl_without_display(monkeypatch):
    for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.setenv(name, "placeholder")  # so that monkeypatch restores the original
        monkeypatch.delenv(name)
    assert gl_backend() == "egl"
    import os

    assert os.environ["MUJOCO_GL"] == "egl"
    monkeypatch.delenv("MUJOCO_GL")
    monkeypatch.setenv("DISPLAY", ":0")
    assert gl_backend() == "glfw"
    monkeypatch.setenv("MUJOCO_GL", "OSMesa")
    assert gl_backend() == "osmesa"
    monkeypatch.setenv("MUJOCO_GL", "bogus")
    with pytest.raises(ViewerError, match="MUJOCO_GL"):
        gl_backend()


def test_invalid_video_options():
    with pytest.raises(InvalidInputError, match="width"):
        VideoOptions(width=641)
    with pytest.raises(InvalidInputError, match="fps"):
        VideoOptions(fps=0.0)
    with pytest.raises(InvalidInputError, match="viewer"):
        simulate(load_scenario("test"), viewer="movie")
