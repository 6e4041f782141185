"""The seed paper's Fig. 1 idea in 2-D: two overlapping circles across the approach axis.

Raw modulation treats the two inflated circles as separate obstacles; on the axis
their normals cancel and the flow runs into the notch between them, where it stops
(a saddle of the modulated field). The star world replaces the pair by one proxy
with an off-axis kernel, and the flow goes around it.

Run::

    python examples/fig1_2d.py --out out/fig1_2d.png
"""

from __future__ import annotations

import argparse
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

import swqp  # noqa: E402
from swqp.modulation import ModulationParams, modulate  # noqa: E402
from swqp.starworld import StarWorld, StarWorldUpdater  # noqa: E402

MARGIN_M = 0.1
START = np.array([-1.2, 0.0])
GOAL = np.array([1.2, 0.0])


def scene() -> list[swqp.Obstacle]:
    """Two circles of radius 0.22 m, 0.3 m apart, across the axis; inflated by 0.1 m."""
    return [
        swqp.Sphere([0.0, 0.15], 0.22).inflated(MARGIN_M),
        swqp.Sphere([0.0, -0.15], 0.22).inflated(MARGIN_M),
    ]


def integrate(
    mode: str,
    obstacles: list[swqp.Obstacle],
    params: ModulationParams,
    dt: float = 0.02,
    steps: int = 600,
):
    """Euler-integrated end-effector path (m, 2) of the modulated DS, and the worlds used."""
    x = START.copy()
    path = [x.copy()]
    updater = StarWorldUpdater(margin=MARGIN_M)
    for _ in range(steps):
        sets = (
            updater.update(obstacles, robot=x, goal=GOAL).proxies
            if mode == "starworld"
            else obstacles
        )
        v = modulate(x, GOAL, sets, params).velocity
        x = x + dt * v
        path.append(x.copy())
        if np.linalg.norm(x - GOAL) < 0.01:
            break
    return np.array(path)


def field(
    sets, params: ModulationParams, xs: np.ndarray, ys: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Velocity components on the grid (ys, xs)."""
    u = np.zeros((ys.size, xs.size))
    w = np.zeros_like(u)
    for r, y in enumerate(ys):
        for c, x in enumerate(xs):
            p = np.array([x, y])
            if any(s.contains(p)[0] for s in sets):
                u[r, c] = w[r, c] = np.nan
                continue
            v = modulate(p, GOAL, sets, params).velocity
            u[r, c], w[r, c] = v
    return u, w


def draw_sets(ax, sets, color: str, fill: bool = True) -> None:
    """Outline every set by ray casting its Γ = 1 boundary from its reference point."""
    ang = np.linspace(0, 2 * np.pi, 361)
    u = np.stack([np.cos(ang), np.sin(ang)], axis=1)
    for s in sets:
        ref = s.reference_point
        rho = s.radial(u)
        pts = ref + rho[:, None] * u
        if fill:
            ax.fill(pts[:, 0], pts[:, 1], color=color, alpha=0.35, lw=1.5, ec=color)
            ax.plot(*ref, "k+", ms=8)
        else:
            ax.plot(pts[:, 0], pts[:, 1], color=color, lw=2.0)
        if not getattr(s, "is_exact", True):
            ax.plot(*ref, "g^", ms=9, label="kernel (reference point)")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/fig1_2d.png", help="PNG path")
    args = parser.parse_args()
    obstacles = scene()
    params = ModulationParams(max_speed_mps=0.5, attractor_gain=2.0)
    world = StarWorld.build(obstacles, robot=START, goal=GOAL, margin=MARGIN_M)
    xs = np.linspace(-1.4, 1.4, 57)
    ys = np.linspace(-1.0, 1.0, 41)
    fig, axes = plt.subplots(1, 2, figsize=(13, 5.2), sharey=True)
    for ax, mode, sets in ((axes[0], "raw", obstacles), (axes[1], "starworld", world.proxies)):
        u, w = field(sets, params, xs, ys)
        ax.streamplot(xs, ys, u, w, density=1.3, color="0.55", linewidth=0.7, arrowsize=0.8)
        if mode == "starworld":
            draw_sets(ax, obstacles, "tab:orange")
            draw_sets(ax, sets, "tab:blue", fill=False)
        else:
            draw_sets(ax, sets, "tab:orange")
        for o in obstacles:
            uninflated = swqp.Sphere(o.center, o.radius - MARGIN_M)
            draw_sets(ax, [uninflated], "tab:red")
        path = integrate(mode, obstacles, params)
        reached = np.linalg.norm(path[-1] - GOAL) < 0.01
        ax.plot(
            path[:, 0],
            path[:, 1],
            "b-",
            lw=2.2,
            label=f"path ({'reaches goal' if reached else 'stuck'})",
        )
        ax.plot(*START, "ko", ms=7, label="start")
        ax.plot(*GOAL, "r*", ms=14, label="goal")
        title = (
            "raw modulation (inflated circles)" if mode == "raw" else f"star world ({world.status})"
        )
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.set_xlim(xs[0], xs[-1])
        ax.set_ylim(ys[0], ys[-1])
        ax.legend(loc="lower left", fontsize=8)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    print(f"saved {out}")


if __name__ == "__main__":
    main()
