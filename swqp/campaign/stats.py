"""Statistics of a campaign: Wilson intervals, pooled step-time quantiles, the summary table.

Definitions used by :func:`summarize` (one group = one family and one method):

* success rate: successes / episodes, where an episode that raised counts as a
  failure; with its Wilson score interval (:func:`wilson_interval`). A success is
  the episode's own (:func:`succeeded`): the position within the scenario's
  ``success_tol_m`` and, for a pose goal, the orientation within its
  ``success_tol_rad``;
* collision rate: episodes with ``min_clearance < 0`` (link capsules vs the
  uninflated obstacles) over the episodes that ran;
* joint-limit violations: episodes whose worst joint excursion exceeds
  :data:`JOINT_LIMIT_TOL_RAD`;
* path ratio (median, p90) and time to goal (median): over the successful
  episodes only (a timed-out path length measures the timeout, not the method);
* step time (median, p99): pooled over every control tick of the group, from the
  per-episode log histograms of :func:`step_histogram` (resolution
  :data:`STEP_BINS_PER_DECADE` bins per decade, about 12 %).
"""

from __future__ import annotations

import math
from collections import Counter, defaultdict
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from statistics import NormalDist
from typing import Any

import numpy as np

#: an episode violates the joint limits when it left them by more than this, rad
JOINT_LIMIT_TOL_RAD = 1e-6
#: resolution of the step-time histograms, bins per decade of seconds
STEP_BINS_PER_DECADE = 20


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    r"""Wilson score interval of a binomial proportion.

    .. math::
        \frac{\hat p + z^2/2n \pm z\sqrt{\hat p(1-\hat p)/n + z^2/4n^2}}{1 + z^2/n},
        \quad \hat p = k / n,\ z = \Phi^{-1}\big(\tfrac{1 + c}{2}\big).

    Unlike the normal (Wald) interval it stays inside [0, 1] and is not empty
    for k = 0 or k = n.

    Args:
        successes: k, 0 <= k <= n.
        n: number of trials; ``n = 0`` gives the uninformative ``(0, 1)``.
        confidence: c in (0, 1).

    Returns:
        ``(low, high)`` with 0 <= low <= k/n <= high <= 1.
    """
    if n < 0 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must be in (0, 1), got {confidence}")
    if n == 0:
        return 0.0, 1.0
    z = NormalDist().inv_cdf(0.5 + confidence / 2.0)
    p = successes / n
    z2n = z * z / n
    center = (p + z2n / 2.0) / (1.0 + z2n)
    half = z * math.sqrt(p * (1.0 - p) / n + z2n / (4.0 * n)) / (1.0 + z2n)
    # clamp the rounding error at k = 0 and k = n
    return max(0.0, center - half), min(1.0, center + half)


# --------------------------------------------------------------- step times
def step_histogram(samples_s: Iterable[float]) -> dict[str, int]:
    """Log histogram of durations (s): ``{bin: count}`` with string keys (JSON-ready).

    Bin ``b`` holds durations in ``[10^(b/B), 10^((b+1)/B))``, B =
    :data:`STEP_BINS_PER_DECADE`; non-positive or non-finite samples are dropped.
    """
    arr = np.asarray(list(samples_s), dtype=float)
    arr = arr[np.isfinite(arr) & (arr > 0.0)]
    bins = np.floor(np.log10(arr) * STEP_BINS_PER_DECADE).astype(int)
    values, counts = np.unique(bins, return_counts=True)
    return {str(int(v)): int(c) for v, c in zip(values, counts, strict=True)}


def merge_histograms(histograms: Iterable[Mapping[str, int]]) -> dict[int, int]:
    """Sum of :func:`step_histogram` results, keyed by integer bin."""
    total: Counter[int] = Counter()
    for hist in histograms:
        for key, count in hist.items():
            total[int(key)] += int(count)
    return dict(total)


def histogram_quantile(histogram: Mapping[int, int], q: float) -> float:
    """The ``q`` quantile (0 <= q <= 1) of a merged histogram, s (NaN when empty).

    Returns the geometric centre of the bin holding the quantile.
    """
    if not histogram:
        return math.nan
    bins = sorted(histogram)
    counts = np.array([histogram[b] for b in bins], dtype=float)
    cum = np.cumsum(counts)
    k = int(np.searchsorted(cum, q * cum[-1], side="left"))
    k = min(k, len(bins) - 1)
    return 10.0 ** ((bins[k] + 0.5) / STEP_BINS_PER_DECADE)


# ------------------------------------------------------------------ summary
@dataclass(frozen=True)
class GroupSummary:
    """Statistics of one (family, method) group of a campaign; see the module docstring.

    Attributes:
        family, method: the group (``"all"`` for a pooled row).
        episodes: episodes recorded; errors: of which raised.
        successes, success_rate, success_low, success_high: with the Wilson 95 % interval.
        collisions, collision_rate: ``min_clearance < 0``, over episodes that ran.
        joint_limit_violations: episodes beyond :data:`JOINT_LIMIT_TOL_RAD`.
        path_ratio_median, path_ratio_p90: over successful episodes.
        time_to_goal_median_s: over successful episodes, s (simulated).
        step_median_s, step_p99_s: pooled over every control tick, s.
        wall_time_mean_s: mean wall-clock time of an episode, s.
    """

    family: str
    method: str
    episodes: int
    errors: int
    successes: int
    success_rate: float
    success_low: float
    success_high: float
    collisions: int
    collision_rate: float
    joint_limit_violations: int
    path_ratio_median: float
    path_ratio_p90: float
    time_to_goal_median_s: float
    step_median_s: float
    step_p99_s: float
    wall_time_mean_s: float


def _quantile(values: Sequence[float], q: float) -> float:
    return float(np.quantile(values, q)) if len(values) else math.nan


#: the orientation tolerance of a pose goal's success in rows written before episodes
#: recorded their own (``success_tol_rad``; their ``success`` was the position's), rad
POSE_TOLERANCE_RAD = 0.1


def succeeded(row: Mapping[str, Any]) -> bool:
    """Whether an episode succeeded: its ``success`` (the position within the scenario's
    ``success_tol_m`` and, for a pose goal, the orientation within ``success_tol_rad``).
    A pose-goal row written before episodes recorded ``success_tol_rad`` counted the
    position alone; it needs the orientation within :data:`POSE_TOLERANCE_RAD` too."""
    if not row.get("success"):
        return False
    turn = row.get("final_orientation_error")
    if turn is not None and "success_tol_rad" not in row:
        return float(turn) < POSE_TOLERANCE_RAD
    return True


def position_reached(row: Mapping[str, Any]) -> bool:
    """Whether an episode ended with the position within its ``success_tol_m`` (for a
    row that does not record it, its ``success``, which was then the position's)."""
    tol, error = row.get("success_tol_m"), row.get("final_error")
    if tol is None or error is None:
        return bool(row.get("success"))
    return float(error) < float(tol)


def summarize_group(family: str, method: str, rows: Sequence[Mapping[str, Any]]) -> GroupSummary:
    """The :class:`GroupSummary` of campaign rows (all of one family and method)."""
    ran = [r for r in rows if r.get("status") == "ok"]
    ok = [r for r in ran if succeeded(r)]
    collisions = sum(1 for r in ran if r.get("collision"))
    violations = sum(
        1 for r in ran if (r.get("joint_limit_violation") or 0.0) > JOINT_LIMIT_TOL_RAD
    )
    low, high = wilson_interval(len(ok), len(rows))
    ratios = [r["path_ratio"] for r in ok if r.get("path_ratio") is not None]
    times = [r["time_to_goal"] for r in ok if r.get("time_to_goal") is not None]
    steps = merge_histograms(r.get("step_hist") or {} for r in ran)
    walls = [r["episode_wall_s"] for r in rows if r.get("episode_wall_s") is not None]
    return GroupSummary(
        family=family,
        method=method,
        episodes=len(rows),
        errors=len(rows) - len(ran),
        successes=len(ok),
        success_rate=len(ok) / len(rows) if rows else math.nan,
        success_low=low,
        success_high=high,
        collisions=collisions,
        collision_rate=collisions / len(ran) if ran else math.nan,
        joint_limit_violations=violations,
        path_ratio_median=_quantile(ratios, 0.5),
        path_ratio_p90=_quantile(ratios, 0.9),
        time_to_goal_median_s=_quantile(times, 0.5),
        step_median_s=histogram_quantile(steps, 0.5),
        step_p99_s=histogram_quantile(steps, 0.99),
        wall_time_mean_s=float(np.mean(walls)) if walls else math.nan,
    )


def summarize(rows: Iterable[Mapping[str, Any]], pooled: bool = True) -> list[GroupSummary]:
    """One :class:`GroupSummary` per (family, method), in first-seen order.

    Args:
        rows: campaign rows (:func:`swqp.campaign.run_episode` output).
        pooled: also add one row per method over all families (family ``"all"``)
            when there is more than one family.
    """
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = defaultdict(list)
    by_method: dict[str, list[Mapping[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(row["family"], row["method"])].append(row)
        by_method[row["method"]].append(row)
    out = [summarize_group(f, m, g) for (f, m), g in groups.items()]
    if pooled and len({f for f, _ in groups}) > 1:
        out += [summarize_group("all", m, g) for m, g in by_method.items()]
    return out


def rejection_counts(rows: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, int]]:
    """Rejected generator draws per family, counted once per (family, seed).

    Returns:
        ``{family: {"instances": n, "rejected": total, reason: count, ...}}``.
    """
    seen: dict[tuple[str, int], Mapping[str, Any]] = {}
    for row in rows:
        if row.get("gen_attempts") is not None:
            seen.setdefault((row["family"], int(row["seed"])), row)
    out: dict[str, Counter[str]] = defaultdict(Counter)
    for (family, _), row in seen.items():
        out[family]["instances"] += 1
        out[family]["rejected"] += int(row["gen_attempts"]) - 1
        out[family].update(row.get("gen_rejections") or {})
    return {family: dict(counts) for family, counts in out.items()}


def _fmt(value: float, spec: str, scale: float = 1.0) -> str:
    return "---" if value is None or not math.isfinite(value) else format(value * scale, spec)


#: what the columns of :func:`format_table` mean (for a written report)
TABLE_NOTES = (
    "n: episodes; err: episodes that raised (counted as failures). success: rate with its "
    "Wilson 95 % score interval. coll.: episodes whose link capsules touched an uninflated "
    "obstacle. jl: episodes with a joint-limit excursion above 1e-6 rad. ratio med/p90: "
    "path length over straight distance, successful episodes. t goal: median time to the "
    "goal, s. step med/p99 ms: Controller.step over all ticks. wall s: mean wall time of "
    "an episode. Every method runs the same instances (paired)."
)


def format_table(summaries: Sequence[GroupSummary]) -> str:
    """The campaign table: one line per group, fixed-width columns."""
    header = (
        f"{'family':<11} {'method':<18} {'n':>4} {'err':>3} {'success [95% CI]':>20} "
        f"{'coll.':>6} {'jl':>3} {'ratio med/p90':>13} {'t goal':>7} "
        f"{'step med/p99 ms':>16} {'wall s':>7}"
    )
    lines = [header, "-" * len(header)]
    for s in summaries:
        success = (
            f"{s.success_rate * 100:5.1f}% [{s.success_low * 100:4.1f},{s.success_high * 100:5.1f}]"
            if s.episodes
            else "---"
        )
        ratio = f"{_fmt(s.path_ratio_median, '.2f')}/{_fmt(s.path_ratio_p90, '.2f')}"
        step = f"{_fmt(s.step_median_s, '.2f', 1e3)}/{_fmt(s.step_p99_s, '.2f', 1e3)}"
        lines.append(
            f"{s.family:<11} {s.method:<18} {s.episodes:>4} {s.errors:>3} {success:>20} "
            f"{_fmt(s.collision_rate, '5.1%'):>6} {s.joint_limit_violations:>3} {ratio:>13} "
            f"{_fmt(s.time_to_goal_median_s, '6.2f'):>7} {step:>16} "
            f"{_fmt(s.wall_time_mean_s, '7.1f'):>7}"
        )
    return "\n".join(lines)


#: the failure classes of :func:`failure_class`, in the order of the table
FAILURE_CLASSES = ("local_minimum", "unreachable", "timeout", "error")


def failure_class(row: Mapping[str, Any]) -> str | None:
    """Why an episode failed, or ``None`` for a success: ``"error"`` (it raised),
    ``"unreachable"`` (a tick flagged the goal unreachable), ``"local_minimum"`` (the
    controller reported stagnation: no progress while every row held it) or
    ``"timeout"`` (still making progress when the trial ended)."""
    if row.get("status") != "ok":
        return "error"
    if succeeded(row):
        return None
    flags = "+".join((row.get("statuses") or {}).keys())
    if "unreachable" in flags:
        return "unreachable"
    if "stagnation" in flags:
        return "local_minimum"
    return "timeout"


def format_failures(rows: Iterable[Mapping[str, Any]]) -> str:
    """One line per (family, method) with failures: the count per class, the median
    final distance to the goal of the failures, and the first failing seed of each class."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for row in rows:
        groups[(row["family"], row["method"])].append(row)
    lines = []
    for (family, method), group in groups.items():
        failed = [(c, r) for c, r in ((failure_class(r), r) for r in group) if c is not None]
        if not failed:
            continue
        parts = []
        for cls in FAILURE_CLASSES:
            seeds = [r["seed"] for c, r in failed if c == cls]
            if seeds:
                parts.append(f"{cls} {len(seeds)} (e.g. seed {seeds[0]})")
        errors = [r.get("final_error") for _, r in failed if r.get("final_error") is not None]
        far = f"; median final error {100 * float(np.median(errors)):.1f} cm" if errors else ""
        lines.append(f"{family:<11} {method:<18} {len(failed):>3} failed: {', '.join(parts)}{far}")
    return "\n".join(lines) if lines else "no failures"


def format_orientations(rows: Iterable[Mapping[str, Any]]) -> str:
    """One line per (family, method) with pose goals: the successes (position and
    orientation within the scenario's tolerances, :func:`succeeded`, as in the table),
    the episodes that reached the position but not the orientation, and the median /
    p90 orientation error at the end of the episodes that reached the position, rad."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for row in rows:
        if row.get("final_orientation_error") is not None:
            groups[(row["family"], row["method"])].append(row)
    lines = []
    for (family, method), group in groups.items():
        placed = [r for r in group if position_reached(r)]
        posed = sum(1 for r in group if succeeded(r))
        turns = [float(r["final_orientation_error"]) for r in placed]
        spread = (
            f"; orientation error where the position was reached median "
            f"{_quantile(turns, 0.5):.3f}, p90 {_quantile(turns, 0.9):.3f} rad"
            if turns
            else ""
        )
        lines.append(
            f"{family:<11} {method:<18} position and orientation reached {posed}/{len(group)}, "
            f"position alone {len(placed) - posed}{spread}"
        )
    return "\n".join(lines) if lines else "no pose goals"


def format_guide(rows: Iterable[Mapping[str, Any]]) -> str:
    """One line per (family, method) with the global guide: plans asked, found, failed
    (and why), and the plan time (IK + planning + smoothing) median / p95, s."""
    groups: dict[tuple[str, str], list[Mapping[str, Any]]] = defaultdict(list)
    for row in rows:
        if row.get("guide_counts") is not None:
            groups[(row["family"], row["method"])].append(row)
    lines = []
    for (family, method), group in groups.items():
        counts: Counter[str] = Counter()
        reasons: Counter[str] = Counter()
        times: list[float] = []
        for r in group:
            counts.update(r["guide_counts"])
            reasons.update(r.get("guide_failures") or [])
            times.extend(r.get("guide_plan_s") or [])
        why = f" ({', '.join(f'{k} {v}' for k, v in sorted(reasons.items()))})" if reasons else ""
        lines.append(
            f"{family:<11} {method:<18} plans asked {counts['asked']}, found {counts['found']}, "
            f"failed {counts['failed']}{why}; plan time median {_quantile(times, 0.5):.2f} s, "
            f"p95 {_quantile(times, 0.95):.2f} s"
        )
    return "\n".join(lines) if lines else "no guided episodes"


def format_rejections(counts: Mapping[str, Mapping[str, int]]) -> str:
    """One line per family: instances, rejected draws and the reasons."""
    lines = []
    for family, c in counts.items():
        reasons = ", ".join(
            f"{k} {v}" for k, v in sorted(c.items()) if k not in ("instances", "rejected")
        )
        lines.append(
            f"{family:<11} {c.get('instances', 0):>4} instances, "
            f"{c.get('rejected', 0):>4} rejected draws" + (f" ({reasons})" if reasons else "")
        )
    return "\n".join(lines)
