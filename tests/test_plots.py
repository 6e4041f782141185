"""Per-run and campaign figures (``swqp.plots``, extra ``plot``)."""

from __future__ import annotations

import sys

import numpy as np
import pytest

import swqp
from swqp.errors import InvalidInputError, ViewerError
from swqp.motion import LinearMotion
from swqp.plots import (
    capsule_surface,
    footprint,
    plot_campaign,
    plot_capsules,
    plot_run,
)
from swqp.scenario import load_scenario
from swqp.simulation import simulate

pytest.importorskip("matplotlib", reason="needs the extra swqp[plot]")
from matplotlib.image import imread  # noqa: E402


@pytest.fixture(scope="module")
def run():
    scenario = load_scenario("test").with_(timeout_s=1.5)
    return scenario, simulate(scenario, mode="starworld")


def _assert_picture(path) -> np.ndarray:
    assert path.exists() and path.stat().st_size > 20_000
    image = imread(path)[..., :3]
    assert image.std() > 0.1  # not blank
    assert len(np.unique((image * 15).astype(int).reshape(-1, 3), axis=0)) > 20
    return image


def test_plot_run_writes_a_figure_with_content(tmp_path, run):
    scenario, result = run
    assert result.clearance is not None and len(result.clearance) == len(result.t)
    path = plot_run(result, tmp_path / "sub" / "run.png", scenario=scenario)
    image = _assert_picture(path)
    # the obstacle (red) and the proxy (blue) are drawn somewhere
    red = (image[..., 0] > 0.75) & (image[..., 1] < 0.45) & (image[..., 2] < 0.4)
    blue = (image[..., 2] > 0.85) & (image[..., 0] < 0.35)
    assert red.sum() > 200 and blue.sum() > 100


def test_plot_run_without_scenario_and_with_moving_boxes(tmp_path):
    box = swqp.Box([0.45, 0.0, 0.55], [0.05, 0.08, 0.04])
    moving = (
        swqp.Sphere([0.3, 0.3, 0.3], 0.05),
        LinearMotion(start=[0.3, 0.3, 0.3], velocity_mps=[0.0, -0.05, 0.0]),
    )
    scenario = load_scenario("test").with_(obstacles=(box, moving), timeout_s=0.5)
    result = simulate(scenario, mode="raw")
    _assert_picture(plot_run(result, tmp_path / "a.png", scenario=scenario))
    _assert_picture(plot_run(result, tmp_path / "b.png", title="only the path"))


def test_plot_run_needs_the_trajectory(tmp_path):
    result = simulate(load_scenario("test").with_(timeout_s=0.05), record=False)
    with pytest.raises(InvalidInputError, match="record=True"):
        plot_run(result, tmp_path / "x.png")


def test_footprint_of_a_sphere_is_its_circle():
    sphere = swqp.Sphere([0.1, -0.2, 0.7], 0.3)
    outline = footprint(sphere)
    np.testing.assert_allclose(np.linalg.norm(outline - [0.1, -0.2], axis=1), 0.3, atol=1e-12)
    np.testing.assert_allclose(outline[0], outline[-1])  # closed
    grown = footprint(sphere.inflated(0.1))
    np.testing.assert_allclose(np.linalg.norm(grown - [0.1, -0.2], axis=1), 0.4, atol=1e-12)


def test_plot_campaign_writes_bars_with_intervals(tmp_path):
    rows = [
        {"family": "static", "method": "starworld", "successes": 18, "n": 20},
        {"family": "static", "method": "raw", "successes": 9, "n": 20},
        {
            "family": "moving",
            "method": "starworld",
            "successes": 14,
            "n": 20,
            "lo": 0.48,
            "hi": 0.85,
        },
        {"family": "moving", "method": "raw", "successes": 0, "n": 20},
    ]
    _assert_picture(plot_campaign(rows, tmp_path / "campaign.png"))
    with pytest.raises(InvalidInputError, match="lacks"):
        plot_campaign([{"family": "a", "method": "b", "n": 3}], tmp_path / "x.png")
    with pytest.raises(InvalidInputError, match="successes <= n"):
        plot_campaign([{"family": "a", "method": "b", "successes": 4, "n": 3}], tmp_path / "x.png")
    with pytest.raises(InvalidInputError, match="at least one"):
        plot_campaign([], tmp_path / "x.png")


def test_missing_extra_raises_viewer_error(monkeypatch, tmp_path, run):
    monkeypatch.setitem(sys.modules, "matplotlib.figure", None)
    with pytest.raises(ViewerError, match=r"swqp\[plot\]"):
        plot_run(run[1], tmp_path / "x.png")


def test_capsule_surface_lies_on_the_capsule():
    p0, p1, radius = np.array([0.1, 0.2, 0.3]), np.array([0.3, 0.1, 0.5]), 0.04
    points = np.column_stack([a.ravel() for a in capsule_surface(p0, p1, radius)])
    seg = p1 - p0
    t = np.clip((points - p0) @ seg / (seg @ seg), 0.0, 1.0)
    gaps = np.linalg.norm(points - p0 - t[:, None] * seg, axis=1)
    np.testing.assert_allclose(gaps, radius, atol=1e-12)


def test_plot_capsules_draws_the_capsules_over_the_mesh_points(tmp_path):
    from swqp.robots.library import example_arm  # noqa: PLC0415

    robot = example_arm("ur5")
    path = plot_capsules(robot, tmp_path / "capsules.png", links=["upper_arm_link", "base_link"])
    image = _assert_picture(path)
    red = (image[..., 0] > 0.75) & (image[..., 1] < 0.6) & (image[..., 2] < 0.6)
    blue = (image[..., 2] > 0.45) & (image[..., 0] < 0.3)
    assert red.sum() > 200 and blue.sum() > 200
    with pytest.raises(InvalidInputError, match="no collision points"):
        plot_capsules(robot, tmp_path / "x.png", links=["nope"])
    with pytest.raises(InvalidInputError, match="collision_points"):
        plot_capsules(swqp.Panda(), tmp_path / "x.png")
