"""Figures of one simulated trial (:func:`plot_run`), of a campaign (:func:`plot_campaign`)
and of a robot's collision capsules over its collision shapes (:func:`plot_capsules`).

Needs the optional extra ``plot`` (``pip install "swqp[plot]"``: matplotlib). The
figures are drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas and
written to a file; ``matplotlib.pyplot`` and its global backend state are never
touched, so this works headless and inside other programs' figures.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from swqp.campaign.stats import wilson_interval
from swqp.errors import InvalidInputError, PathError, ViewerError
from swqp.metrics import SimResult
from swqp.output_paths import output_file
from swqp.scenario import Scenario

#: colours shared by the figures (matplotlib colour names / hex)
PATH_COLOR = "#1f3a93"
OBSTACLE_COLOR = "#d9412e"
INFLATED_COLOR = "#f0962e"
PROXY_COLOR = "#3371f2"
GOAL_COLOR = "#1a9c3a"


def _figure(width_in: float, height_in: float) -> Any:
    try:
        from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
        from matplotlib.figure import Figure  # noqa: PLC0415
    except ImportError as exc:
        raise ViewerError(
            'swqp.plots needs the optional extra "plot" (matplotlib is missing): '
            'pip install "swqp[plot]"  (or: pip install matplotlib)'
        ) from exc
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def figure_file(path: str | Path) -> Path:
    """``path``, once it is known that a figure can be saved there.

    Raises:
        ViewerError: matplotlib is missing.
        PathError: the suffix names no format matplotlib writes (the message
            lists them), or the file cannot be written (see
            :func:`swqp.output_paths.output_file`).
    """
    path = output_file(path, "figure")
    formats = _figure(1.0, 1.0).canvas.get_supported_filetypes()
    if path.suffix.lstrip(".").lower() not in formats:
        raise PathError(
            f"figure {path}: its suffix names no image format matplotlib writes; use one "
            f"of .{', .'.join(sorted(formats))}"
        )
    return path


def _save(fig: Any, path: str | Path, dpi: int) -> Path:
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi)
    return out


# --------------------------------------------------------------------- one run
def _horizontal_directions(count: int) -> np.ndarray:
    angle = np.linspace(0.0, 2.0 * math.pi, count, endpoint=False)
    return np.column_stack([np.cos(angle), np.sin(angle), np.zeros(count)])


def footprint(obstacle: Any, count: int = 96) -> np.ndarray:
    """(count + 1, 2) closed outline of the top view (projection on x-y) of a convex set, m.

    The projection of a convex set has, for a horizontal direction u, the support
    point of the set along u projected: the outline is those points in order.
    """
    pts = np.asarray(obstacle.support_point(_horizontal_directions(count)), dtype=float)[:, :2]
    return np.vstack([pts, pts[:1]])


def _sphere_grid(count: int) -> tuple[np.ndarray, tuple[int, int]]:
    polar = np.linspace(0.0, math.pi, count // 2 + 1)
    azim = np.linspace(0.0, 2.0 * math.pi, count + 1)
    p, a = np.meshgrid(polar, azim, indexing="ij")
    u = np.stack([np.sin(p) * np.cos(a), np.sin(p) * np.sin(a), np.cos(p)], axis=-1)
    return u.reshape(-1, 3), p.shape


def _radial_surface(shape: Any, count: int = 24) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """X, Y, Z grids of the boundary of a set star-shaped about ``reference_point``."""
    u, grid = _sphere_grid(count)
    rho = np.asarray(shape.radial(u), dtype=float)
    pts = np.asarray(shape.reference_point, dtype=float) + rho[:, None] * u
    return tuple(pts[:, k].reshape(grid) for k in range(3))  # type: ignore[return-value]


def _section_grid(
    shapes: Sequence[Any], height: float, resolution: int = 160
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An x-y grid at z = ``height`` covering the bounding balls of ``shapes``."""
    lo = np.full(2, np.inf)
    hi = np.full(2, -np.inf)
    for s in shapes:
        center, radius = s.bounding_ball()
        lo = np.minimum(lo, np.asarray(center)[:2] - radius)
        hi = np.maximum(hi, np.asarray(center)[:2] + radius)
    pad = 0.02 * float(np.max(hi - lo))
    xs = np.linspace(lo[0] - pad, hi[0] + pad, resolution)
    ys = np.linspace(lo[1] - pad, hi[1] + pad, resolution)
    gx, gy = np.meshgrid(xs, ys)
    pts = np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, height)])
    return gx, gy, pts


def default_world(result: SimResult, scenario: Scenario) -> Any:
    """The star world of the scenario at t = 0, rebuilt for the run's start.

    The controller excludes the whole arm (points on its link capsules) and its
    world changes every tick; this rebuild excludes only the recorded start
    end-effector position and the goal, so it is representative, not identical.
    Pass the controller's ``cmd.world`` to :func:`plot_run` for the exact one.
    """
    from swqp.starworld import StarWorld  # noqa: PLC0415

    if result.ee is None:
        raise InvalidInputError("the result has no trajectory: simulate with record=True")
    return StarWorld.build(
        scenario.inflated_obstacles_at(0.0),
        robot=result.ee[0],
        goal=scenario.goal,
        margin=scenario.margin_m,
    )


def plot_run(
    result: SimResult,
    path: str | Path,
    scenario: Scenario | None = None,
    world: Any | None = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Write a 2 x 2 figure of one trial to ``path`` (PNG, PDF, SVG by suffix).

    Panels: (a) the end-effector path in 3-D with the obstacles; (b) the top view:
    path, obstacles' footprints (solid), inflated footprints (dashed), and the
    proxies' sections through the path's mean height (blue); (c) clearance
    (robot collision capsules vs uninflated obstacles) over time; (d)
    end-effector speed over time.

    Args:
        result: a :class:`SimResult` run with ``record=True``.
        path: output file.
        scenario: the scenario that was run, for the obstacles and the goal;
            ``None``: only the path is drawn.
        world: a star world to draw (e.g. a ``cmd.world``); ``None`` in
            ``"starworld"`` mode: :func:`default_world`; in ``"raw"`` mode none.
        title: figure title; default scenario, mode and outcome.
        dpi: resolution of raster output.

    Returns:
        the path written.

    Raises:
        InvalidInputError: the result has no trajectory.
        ViewerError: matplotlib is not installed.
    """
    if result.ee is None or result.t is None:
        raise InvalidInputError("plot_run needs the trajectory: simulate with record=True")
    t = np.asarray(result.t, dtype=float)
    ee = np.asarray(result.ee, dtype=float)
    fig = _figure(11.0, 8.5)
    obstacles = scenario.obstacles_at(0.0) if scenario is not None else []
    inflated = [o.inflated(scenario.margin_m) for o in obstacles] if scenario else []
    goal = np.asarray(scenario.goal) if scenario is not None else None
    if world is None and scenario is not None and result.mode == "starworld":
        world = default_world(result, scenario)
    proxies = list(getattr(world, "proxies", ()) or ())

    # (a) 3-D path
    ax3 = fig.add_subplot(2, 2, 1, projection="3d")
    for obstacle in obstacles:
        ax3.plot_surface(*_radial_surface(obstacle), color=OBSTACLE_COLOR, alpha=0.35, lw=0)
    for proxy in proxies:
        ax3.plot_wireframe(*_radial_surface(proxy), color=PROXY_COLOR, alpha=0.25, lw=0.5)
    ax3.plot(*ee.T, color=PATH_COLOR, lw=2.0, label="end-effector")
    ax3.scatter(*ee[0], color="k", s=20, label="start")
    if goal is not None:
        ax3.scatter(*goal, color=GOAL_COLOR, marker="*", s=120, label="goal")
    if result.obstacle_centers is not None and scenario is not None and scenario.is_dynamic:
        for k in range(result.obstacle_centers.shape[1]):
            ax3.plot(*result.obstacle_centers[:, k, :].T, color=OBSTACLE_COLOR, ls=":", lw=1.0)
    ax3.set_xlabel("x (m)")
    ax3.set_ylabel("y (m)")
    ax3.set_zlabel("z (m)")
    ax3.set_aspect("equal")
    ax3.legend(loc="upper left", fontsize="small")
    ax3.set_title("end-effector path")

    # (b) top view
    ax = fig.add_subplot(2, 2, 2)
    for k, (obstacle, grown) in enumerate(zip(obstacles, inflated, strict=True)):
        fp = footprint(obstacle)
        ax.fill(fp[:, 0], fp[:, 1], color=OBSTACLE_COLOR, alpha=0.35, lw=0)
        ax.plot(
            fp[:, 0], fp[:, 1], color=OBSTACLE_COLOR, lw=1.2, label="obstacle" if k == 0 else None
        )
        fi = footprint(grown)
        label = "inflated" if k == 0 else None
        ax.plot(fi[:, 0], fi[:, 1], color=INFLATED_COLOR, lw=1.0, ls="--", label=label)
    height = float(np.mean(ee[:, 2]))
    if proxies:
        gx, gy, pts = _section_grid(proxies, height)
        for k, proxy in enumerate(proxies):
            d = np.asarray(proxy.distance(pts), dtype=float).reshape(gx.shape)
            if np.nanmin(d) < 0.0 < np.nanmax(d):
                ax.contour(gx, gy, d, levels=[0.0], colors=PROXY_COLOR, linewidths=1.4)
                ax.plot(
                    [],
                    [],
                    color=PROXY_COLOR,
                    label=f"proxy at z = {height:.2f} m" if k == 0 else None,
                )
    ax.plot(ee[:, 0], ee[:, 1], color=PATH_COLOR, lw=2.0, label="end-effector")
    ax.plot(*ee[0, :2], "o", color="k", ms=5)
    if goal is not None:
        ax.plot(*goal[:2], "*", color=GOAL_COLOR, ms=14, label="goal")
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize="small")
    ax.set_title("top view")

    # (c) clearance
    ax = fig.add_subplot(2, 2, 3)
    if result.clearance is not None and np.any(np.isfinite(result.clearance)):
        clearance = np.asarray(result.clearance, dtype=float)
        ax.plot(t, clearance * 100.0, color=PATH_COLOR, lw=1.5)
        ax.axhline(0.0, color=OBSTACLE_COLOR, lw=1.0, label="contact")
        if scenario is not None and scenario.margin_m > 0:
            label = f"margin {scenario.margin_m * 100:.0f} cm"
            ax.axhline(
                scenario.margin_m * 100.0, color=INFLATED_COLOR, ls="--", lw=1.0, label=label
            )
        k = int(np.nanargmin(clearance))
        label = f"min {clearance[k] * 100:.1f} cm at {t[k]:.2f} s"
        ax.plot(t[k], clearance[k] * 100.0, "v", color="k", label=label)
        ax.legend(loc="best", fontsize="small")
    else:
        ax.text(0.5, 0.5, "no obstacles", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("t (s)")
    ax.set_ylabel("clearance (cm)")
    ax.grid(alpha=0.3)
    ax.set_title("arm clearance to the obstacles")

    # (d) speed
    ax = fig.add_subplot(2, 2, 4)
    if len(t) > 1:
        dt = np.diff(t)
        speed = np.linalg.norm(np.diff(ee, axis=0), axis=1) / np.where(dt > 0, dt, np.nan)
        ax.plot(0.5 * (t[1:] + t[:-1]), speed, color=PATH_COLOR, lw=1.5)
    if result.time_to_goal is not None:
        ax.axvline(result.time_to_goal, color=GOAL_COLOR, ls="--", lw=1.0, label="goal reached")
        ax.legend(loc="best", fontsize="small")
    ax.set_xlabel("t (s)")
    ax.set_ylabel("speed (m/s)")
    ax.grid(alpha=0.3)
    ax.set_title("end-effector speed")

    if title is None:
        outcome = "success" if result.success else f"failure ({result.stop_reason})"
        title = (
            f"{result.scenario} ({result.mode}): {outcome}, path ratio {result.path_ratio:.2f}, "
            f"final error {result.final_error * 100:.1f} cm"
        )
    fig.suptitle(title)
    return _save(fig, path, dpi)


# ------------------------------------------------------------------- capsules
CAPSULE_COLOR = "#d9412e"
POINT_COLOR = "#1f3a93"


def capsule_surface(
    p0: np.ndarray, p1: np.ndarray, radius: float, count: int = 16
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(X, Y, Z) grids of a capsule's surface, m: a half ball at ``p0``, the cylinder,
    a half ball at ``p1`` (for ``plot_wireframe`` / ``plot_surface``)."""
    a, b = np.asarray(p0, dtype=float), np.asarray(p1, dtype=float)
    axis = b - a
    length = float(np.linalg.norm(axis))
    u = axis / length if length > 0.0 else np.array([0.0, 0.0, 1.0])
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(u, e1)
    polar = np.linspace(0.0, math.pi, count + 1)  # 0 at p0's pole, pi at p1's
    azimuth = np.linspace(0.0, 2.0 * math.pi, 2 * count + 1)
    pol, azi = np.meshgrid(polar, azimuth, indexing="ij")
    along = -radius * np.cos(pol) + np.where(pol > 0.5 * math.pi, length, 0.0)
    ring = radius * np.sin(pol)
    points = (
        a[None, None, :]
        + along[..., None] * u
        + (ring * np.cos(azi))[..., None] * e1
        + (ring * np.sin(azi))[..., None] * e2
    )
    return points[..., 0], points[..., 1], points[..., 2]


def plot_capsules(
    robot: Any,
    path: str | Path,
    links: Sequence[str] | None = None,
    max_points: int = 2500,
    title: str | None = None,
    dpi: int = 110,
) -> Path:
    """Write a figure of a robot's capsules over its collision shapes, link by link.

    One 3-D panel per link (in the link's frame): the points of its collision shapes
    (``robot.collision_points``: mesh vertices, box corners, samples of round
    shapes; at most ``max_points``, evenly subsampled) and the wireframes of its
    capsules, titled with the volume the capsules add (``robot.geometry_fits``).

    Args:
        robot: a :class:`swqp.UrdfRobot`.
        path: output file (PNG, PDF, SVG by suffix).
        links: the links to draw; default every link with collision geometry.
        max_points: points drawn per link.
        title: figure title; default the robot's name.
        dpi: resolution of raster output.

    Returns:
        the path written.

    Raises:
        InvalidInputError: the robot has no collision points, or a link is unknown.
        ViewerError: matplotlib is not installed.
    """
    clouds = getattr(robot, "collision_points", None)
    if not clouds:
        raise InvalidInputError("plot_capsules needs a robot with collision_points (UrdfRobot)")
    names = list(clouds) if links is None else list(links)
    unknown = [n for n in names if n not in clouds]
    if unknown:
        raise InvalidInputError(f"no collision points for links {unknown}; known: {list(clouds)}")
    fits: dict[str, list[Any]] = {}
    for fit in getattr(robot, "geometry_fits", ()):
        fits.setdefault(fit.link, []).append(fit)
    columns = min(4, len(names))
    rows = math.ceil(len(names) / columns)
    fig = _figure(3.2 * columns, 3.2 * rows)
    for k, link in enumerate(names):
        ax = fig.add_subplot(rows, columns, k + 1, projection="3d")
        points = np.asarray(clouds[link], dtype=float)
        step = max(1, math.ceil(points.shape[0] / max_points))
        shown = points[::step]
        ax.scatter(*shown.T, s=1.0, color=POINT_COLOR, alpha=0.6, depthshade=False)
        ends = [shown]
        for capsule in robot.capsules:
            if capsule.body != link:
                continue
            surface = capsule_surface(capsule.p0, capsule.p1, capsule.radius)
            ax.plot_wireframe(*surface, color=CAPSULE_COLOR, alpha=0.35, lw=0.5)
            ends.append(np.column_stack([s.ravel() for s in surface]))
        box = np.vstack(ends)
        ax.set_xlim(box[:, 0].min(), box[:, 0].max())
        ax.set_ylim(box[:, 1].min(), box[:, 1].max())
        ax.set_zlim(box[:, 2].min(), box[:, 2].max())
        ax.set_aspect("equal")
        ax.tick_params(labelsize="x-small")
        parts = fits.get(link, [])
        shape = sum(f.shape_volume for f in parts)
        caps = sum(f.capsule_volume for f in parts)
        added = f", +{100 * (caps / shape - 1):.0f} % volume" if shape > 0 else ""
        count = sum(f.capsules for f in parts)
        ax.set_title(f"{link}: {count} capsule{'s' if count != 1 else ''}{added}",
                     fontsize="small")  # fmt: skip
    fig.suptitle(title or f"{getattr(robot, 'name', 'robot')}: collision capsules over the shapes")
    return _save(fig, path, dpi)


# -------------------------------------------------------------------- campaign
def plot_campaign(
    summary_rows: Sequence[Mapping[str, Any]],
    path: str | Path,
    title: str = "success rate (Wilson 95% interval)",
    dpi: int = 120,
) -> Path:
    """Write a grouped bar chart of success rates per scenario family and method.

    Args:
        summary_rows: one mapping per (family, method) with keys ``family``,
            ``method``, ``successes``, ``n`` and optionally ``lo``, ``hi`` (the
            interval bounds as rates in [0, 1]; computed with
            :func:`wilson_interval` when absent).
        path: output file.
        title: figure title.
        dpi: resolution of raster output.

    Returns:
        the path written.

    Raises:
        InvalidInputError: no rows, a missing key, or counts that are not
            ``0 <= successes <= n``, ``n >= 1``.
        ViewerError: matplotlib is not installed.
    """
    if not summary_rows:
        raise InvalidInputError("plot_campaign needs at least one summary row")
    families: list[str] = []
    methods: list[str] = []
    table: dict[tuple[str, str], tuple[int, int, float, float]] = {}
    for i, row in enumerate(summary_rows):
        missing = [key for key in ("family", "method", "successes", "n") if key not in row]
        if missing:
            raise InvalidInputError(f"summary row {i} lacks {missing}")
        family, method = str(row["family"]), str(row["method"])
        k, n = int(row["successes"]), int(row["n"])
        if n < 1 or not 0 <= k <= n:
            raise InvalidInputError(f"summary row {i}: need 0 <= successes <= n, n >= 1")
        lo, hi = wilson_interval(k, n)
        lo, hi = float(row.get("lo", lo)), float(row.get("hi", hi))
        table[(family, method)] = (k, n, lo, hi)
        if family not in families:
            families.append(family)
        if method not in methods:
            methods.append(method)

    fig = _figure(max(5.0, 1.2 + 0.55 * len(families) * len(methods)), 4.2)
    ax = fig.add_subplot(1, 1, 1)
    width = 0.8 / len(methods)
    x = np.arange(len(families), dtype=float)
    colors = [f"C{j % 10}" for j in range(len(methods))]
    for j, method in enumerate(methods):
        xs, rates, err_lo, err_hi, labels = [], [], [], [], []
        for i, family in enumerate(families):
            if (family, method) not in table:
                continue
            k, n, lo, hi = table[(family, method)]
            rate = k / n
            xs.append(x[i] + (j - (len(methods) - 1) / 2) * width)
            rates.append(rate)
            err_lo.append(max(0.0, rate - lo))
            err_hi.append(max(0.0, hi - rate))
            labels.append(f"{k}/{n}")
        bars = ax.bar(
            xs,
            rates,
            width * 0.92,
            color=colors[j],
            label=method,
            yerr=[err_lo, err_hi],
            error_kw={"capsize": 3, "ecolor": "k"},
        )
        for bar, label, rate, up in zip(bars, labels, rates, err_hi, strict=True):
            x_mid = bar.get_x() + bar.get_width() / 2
            ax.annotate(
                label, (x_mid, rate + up + 0.01), ha="center", va="bottom", fontsize="x-small"
            )
    ax.set_xticks(x, families)
    ax.set_ylim(0.0, 1.1)
    ax.set_ylabel("success rate")
    ax.grid(axis="y", alpha=0.3)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize="small")
    ax.set_title(title)
    return _save(fig, path, dpi)
