"""Metrics of a simulated trial and the value that carries them, :class:`SimResult`.

The definitions follow the seed paper's Evaluation Metrics, with the additions of
docs/design.md §8.2 (clearance of the whole arm, joint limits, per-stage timings):

* success: ``||x(T) - x_g|| < success_tol_m`` at the end of the trial and, for a
  pose goal, the angle of ``R_g^T R(T)`` below ``success_tol_rad``;
* path length: :math:`L = \\sum_t \\|x_{t+1} - x_t\\|` of the end-effector, summed
  at the control ticks; path ratio :math:`L / \\|x_g - x_0\\|`;
* minimum clearance: the smallest signed distance between any link collision
  capsule and any *uninflated* obstacle over all control ticks (negative =
  collision);
* joint-limit violation: the largest amount by which a joint left
  ``[q_min, q_max]``, rad.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from swqp.geometry.base import Obstacle
from swqp.geometry.table import ShapeTable


def path_length(points: np.ndarray) -> float:
    """Length of the polyline through (k, n) ``points``, m (0 for k < 2)."""
    pts = np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[0] < 2:
        return 0.0
    return float(np.sum(np.linalg.norm(np.diff(pts, axis=0), axis=1)))


class CapsuleClearance:
    """Smallest signed distance between capsules and a fixed list of obstacles, m.

    The obstacles' shape table is made once, so a simulation of static obstacles
    measures every tick without rebuilding it.

    Args:
        obstacles: the sets to measure against (pass the uninflated obstacles).
    """

    #: the pairs within this are measured first; only if there are none, all of them, m
    NEAR_M = 0.3

    def __init__(self, obstacles: Iterable[Obstacle]) -> None:
        obstacles = list(obstacles)
        self._table = ShapeTable(obstacles) if obstacles else None

    def __call__(self, p0: np.ndarray, p1: np.ndarray, radii: np.ndarray) -> float:
        """min over capsules i and obstacles j of ``dist(segment_i, O_j) - r_i``.

        Args:
            p0, p1: (c, 3) capsule segment end points, m.
            radii: (c,) capsule radii, m.

        Returns:
            negative when a capsule penetrates an obstacle; ``inf`` without obstacles.
        """
        if self._table is None:
            return math.inf
        a = np.ascontiguousarray(p0, dtype=float)
        b = np.ascontiguousarray(p1, dtype=float)
        r = np.ascontiguousarray(radii, dtype=float)
        for reach in (self.NEAR_M, math.inf):
            dist = self._table.capsule_pairs(a, b, r, reach)[2]
            if dist.size:
                return float(dist.min())
        return math.inf


def capsule_clearance(
    p0: np.ndarray, p1: np.ndarray, radii: np.ndarray, obstacles: Iterable[Obstacle]
) -> float:
    """Smallest signed distance between capsules and obstacles, m.

    Args:
        p0, p1: (c, 3) capsule segment end points, m.
        radii: (c,) capsule radii, m.
        obstacles: the sets to measure against (pass the uninflated obstacles).

    Returns:
        min over capsules i and obstacles j of ``dist(segment_i, O_j) - r_i``;
        negative when a capsule penetrates an obstacle; ``inf`` without obstacles.
    """
    return CapsuleClearance(obstacles)(p0, p1, radii)


def joint_limit_violation(q: np.ndarray, q_min: np.ndarray, q_max: np.ndarray) -> float:
    """Worst amount by which any row of ``q`` ((k, n) or (n,)) leaves [q_min, q_max], rad, >= 0."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    excess = np.maximum(np.asarray(q_min) - q, q - np.asarray(q_max))
    return float(max(0.0, np.max(excess))) if excess.size else 0.0


@dataclass(frozen=True)
class StageTiming:
    """Wall-clock statistics of one controller stage over a trial, s.

    Attributes:
        mean, median, p99, max: of the per-tick durations, s.
        count: number of ticks that reported the stage.
    """

    mean: float
    median: float
    p99: float
    max: float
    count: int

    @classmethod
    def from_samples(cls, samples: Sequence[float]) -> StageTiming:
        """Statistics of per-tick durations (s); NaN statistics for no samples."""
        arr = np.asarray(samples, dtype=float)
        if arr.size == 0:
            return cls(math.nan, math.nan, math.nan, math.nan, 0)
        return cls(
            mean=float(np.mean(arr)),
            median=float(np.median(arr)),
            p99=float(np.percentile(arr, 99)),
            max=float(np.max(arr)),
            count=int(arr.size),
        )

    def to_dict(self) -> dict[str, float | int]:
        """Plain dict, seconds."""
        return {
            "mean": self.mean,
            "median": self.median,
            "p99": self.p99,
            "max": self.max,
            "count": self.count,
        }


def summarize_timings(samples: Mapping[str, Sequence[float]]) -> dict[str, StageTiming]:
    """Per-stage :class:`StageTiming` of ``{stage: [seconds per tick, ...]}``."""
    return {stage: StageTiming.from_samples(values) for stage, values in sorted(samples.items())}


@dataclass(frozen=True)
class SimResult:
    """Outcome and metrics of one simulated trial (:func:`swqp.simulate`).

    Attributes:
        scenario: scenario name.
        mode: controller mode (``"raw"``, ``"starworld"``, or the controller's).
        success: the tool within the scenario's success tolerances at the end
            (:meth:`swqp.Scenario.reached`): the position within ``success_tol_m``
            and, for a pose goal, the rotation within ``success_tol_rad``.
        stop_reason: ``"goal_reached"`` (within tolerance and settled),
            ``"timeout"`` or ``"viewer_closed"``.
        final_error: ``||x(T) - x_g||`` at the end, m.
        final_orientation_error: for a pose goal (``Scenario.goal_rotation``), the
            angle between the tool's rotation at the end and the goal's, rad; else
            ``None``.
        success_tol_m: the scenario's position tolerance of ``success``, m.
        success_tol_rad: its orientation tolerance, rad, for a pose goal; else ``None``.
        path_length: end-effector path length summed at control ticks, m.
        straight_distance: ``||x_g - x_0||``, m.
        path_ratio: path_length / straight_distance.
        time_to_goal: first time the tool was within the success tolerances, s;
            ``None`` if never.
        sim_time: simulated duration, s.
        wall_time: real duration of the loop, s.
        min_clearance: min signed distance between link capsules and uninflated
            obstacles over the control ticks, m (negative = collision, ``inf``
            without obstacles).
        joint_limit_violation: worst excursion of q outside [q_min, q_max] over
            every physics step, rad, >= 0.
        max_tracking_error: worst |q_ref - q| of the joint tracking law, rad.
        max_joint_speed_ratio: worst |qdot_j| / v_max_j of the simulated joints
            over every physics step (1 = a joint at its velocity limit).
        timings: per controller stage, from ``cmd.timings``.
        statuses: how many ticks reported each ``cmd.status``.
        control_rate_hz: controller rate, Hz; physics_rate_hz: physics rate, Hz.
        num_ticks: number of controller calls.
        t: (k,) tick times, s; q: (k, 7) joint positions, rad; ee: (k, 3)
            end-effector positions, m; clearance: (k,) min clearance per tick, m;
            obstacle_centers: (k, n_obstacles, 3) simulated obstacle centres, m;
            all ``None`` when the trial was run with ``record=False``.
    """

    scenario: str
    mode: str
    success: bool
    stop_reason: str
    final_error: float
    path_length: float
    straight_distance: float
    path_ratio: float
    time_to_goal: float | None
    sim_time: float
    wall_time: float
    min_clearance: float
    joint_limit_violation: float
    max_tracking_error: float
    max_joint_speed_ratio: float
    timings: dict[str, StageTiming]
    statuses: dict[str, int]
    control_rate_hz: float
    physics_rate_hz: float
    num_ticks: int
    final_orientation_error: float | None = None
    success_tol_m: float | None = None
    success_tol_rad: float | None = None
    t: np.ndarray | None = field(default=None, repr=False)
    q: np.ndarray | None = field(default=None, repr=False)
    ee: np.ndarray | None = field(default=None, repr=False)
    clearance: np.ndarray | None = field(default=None, repr=False)
    obstacle_centers: np.ndarray | None = field(default=None, repr=False)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    def to_dict(self, arrays: bool = False) -> dict[str, Any]:
        """JSON-serialisable dict; non-finite floats become ``None``.

        Args:
            arrays: include the trajectory arrays (as nested lists) if recorded.
        """
        out: dict[str, Any] = {
            "scenario": self.scenario,
            "mode": self.mode,
            "success": bool(self.success),
            "stop_reason": self.stop_reason,
            "final_error": _finite(self.final_error),
            "final_orientation_error": _finite(self.final_orientation_error),
            "success_tol_m": _finite(self.success_tol_m),
            "success_tol_rad": _finite(self.success_tol_rad),
            "path_length": _finite(self.path_length),
            "straight_distance": _finite(self.straight_distance),
            "path_ratio": _finite(self.path_ratio),
            "time_to_goal": _finite(self.time_to_goal),
            "sim_time": _finite(self.sim_time),
            "wall_time": _finite(self.wall_time),
            "real_time_factor": _finite(self.real_time_factor),
            "min_clearance": _finite(self.min_clearance),
            "joint_limit_violation": _finite(self.joint_limit_violation),
            "max_tracking_error": _finite(self.max_tracking_error),
            "max_joint_speed_ratio": _finite(self.max_joint_speed_ratio),
            "timings": {
                k: {kk: _finite(vv) for kk, vv in v.to_dict().items()}
                for k, v in self.timings.items()
            },
            "statuses": {k: int(v) for k, v in self.statuses.items()},
            "control_rate_hz": self.control_rate_hz,
            "physics_rate_hz": self.physics_rate_hz,
            "num_ticks": self.num_ticks,
        }
        if arrays:
            for name in ("t", "q", "ee", "clearance", "obstacle_centers"):
                value = getattr(self, name)
                out[name] = None if value is None else _finite_list(np.asarray(value).tolist())
        return out


def _finite_list(value: Any) -> Any:
    if isinstance(value, list):
        return [_finite_list(v) for v in value]
    return _finite(value)


def _finite(value: float | int | None) -> float | int | None:
    if value is None:
        return None
    if isinstance(value, int):
        return value
    return float(value) if math.isfinite(value) else None


# ------------------------------------------------------------------ formatting
def format_summary(result: SimResult) -> str:
    """A readable multi-line summary of one trial (what ``swqp run`` prints)."""
    reached = "never" if result.time_to_goal is None else f"{result.time_to_goal:.2f} s"
    statuses = ", ".join(f"{k}: {v}" for k, v in sorted(result.statuses.items()))
    lines = [
        f"scenario        {result.scenario} ({result.mode})",
        f"success         {'yes' if result.success else 'no'} ({result.stop_reason}, "
        f"final error {result.final_error * 100:.1f} cm)",
        f"time to goal    {reached}   (simulated {result.sim_time:.2f} s, "
        f"real-time factor {result.real_time_factor:.1f})",
        f"path            {result.path_length:.3f} m, straight {result.straight_distance:.3f} m, "
        f"ratio {result.path_ratio:.2f}",
        f"min clearance   {result.min_clearance * 100:.1f} cm "
        "(link capsules vs uninflated obstacles)",
        f"joint limits    worst violation {result.joint_limit_violation:.2e} rad",
        f"statuses        {statuses}",
    ]
    if result.final_orientation_error is not None:
        lines.insert(2, f"orientation     {result.final_orientation_error:.3f} rad from the goal's")
    lines.append("step timings")
    lines += [
        f"  {stage:<12}  median {t.median * 1e3:7.3f} ms   p99 {t.p99 * 1e3:7.3f} ms"
        for stage, t in result.timings.items()
    ]
    return "\n".join(lines)


#: header of :func:`format_comparison_row` (the columns of the paper's Table I, and more)
COMPARISON_HEADER = (
    f"{'scenario':<9} {'mode':<9} {'ok':<3} {'path m':>7} {'str. m':>7} {'ratio':>6} "
    f"{'t goal s':>8} {'SW mean/p99 ms':>15} {'step med/p99 ms':>16} "
    f"{'clear cm':>8} {'jl rad':>7}"
)

#: what the columns of :data:`COMPARISON_HEADER` mean (for a written report)
COMPARISON_NOTES = (
    "One deterministic run per row. ok: the end effector came within the scenario's "
    "success tolerance. path m: the end effector's path length; str. m: the straight "
    "distance; ratio: their quotient. t goal s: simulated time to the goal. SW mean/p99 "
    "ms: the star-world stage of the step; step med/p99 ms: the whole Controller.step, "
    "timed inside the simulation loop. clear cm: the least signed distance between the "
    "link capsules and the uninflated obstacles over the run (negative = collision). "
    "jl rad: the worst joint-limit excursion."
)


def format_comparison_row(result: SimResult) -> str:
    """One line of the scenario x mode table under :data:`COMPARISON_HEADER`.

    Columns: success, path length, straight distance, path ratio, time to goal
    (simulated), mean / p99 star-world update, median / p99 control step, min
    clearance to the uninflated obstacles, worst joint-limit violation.
    """
    sw = result.timings.get("starworld")
    total = result.timings.get("total")
    sw_text = (
        f"{sw.mean * 1e3:6.2f}/{sw.p99 * 1e3:6.2f}"
        if sw is not None and result.mode == "starworld"
        else "---"
    )
    step_text = f"{total.median * 1e3:7.2f}/{total.p99 * 1e3:7.2f}" if total else "---"
    t_goal = f"{result.time_to_goal:8.2f}" if result.time_to_goal is not None else "     ---"
    return (
        f"{result.scenario:<9} {result.mode:<9} {'yes' if result.success else 'no':<3} "
        f"{result.path_length:7.3f} {result.straight_distance:7.3f} {result.path_ratio:6.2f} "
        f"{t_goal} {sw_text:>15} {step_text:>16}  "
        f"{result.min_clearance * 100:8.1f} {result.joint_limit_violation:7.0e}"
    )
