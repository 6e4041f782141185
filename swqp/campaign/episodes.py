"""Episodes of a campaign: ``(family, seed, method)``, planned (:func:`plan_episodes`) and
run one at a time (:func:`run_episode`: generate the instance, simulate it, one row)."""

from __future__ import annotations

import datetime
import functools
import socket
import time
import traceback
from collections.abc import Iterable, Sequence
from importlib import metadata
from typing import Any, NamedTuple

from swqp.campaign.generators import FAMILIES, generate_instance
from swqp.campaign.stats import step_histogram
from swqp.campaign.store import EpisodeKey
from swqp.errors import InvalidInputError

#: every method: controller mode x execution layer (+ the global guide), and the peer NEO
#: (:mod:`swqp.peers.neo`)
METHODS = ("raw+qp", "raw+apf", "starworld+qp", "starworld+apf", "starworld+qp+guide", "neo")
#: a method ending so runs with the global guide (``ControllerConfig(guide="ompl")``)
GUIDED = "+guide"
#: peer methods: a controller of their own, no mode or execution layer of swqp's
PEERS = ("neo",)


class Episode(NamedTuple):
    """One run: the instance ``generate(family, seed)`` under ``method``."""

    family: str
    seed: int
    method: str

    @property
    def key(self) -> EpisodeKey:
        """The storage key ``(family, seed, method)``."""
        return (self.family, self.seed, self.method)


def parse_method(method: str) -> tuple[str, str]:
    """``"starworld+qp"`` -> ``("starworld", "qp")`` (the guide of
    ``"starworld+qp+guide"`` is the method's :data:`GUIDED` suffix); a peer: ``"neo"`` ->
    ``("neo", "neo")``.

    Raises:
        InvalidInputError: not one of :data:`METHODS`.
    """
    if method not in METHODS:
        raise InvalidInputError(f"unknown method {method!r}; valid methods: {', '.join(METHODS)}")
    if method in PEERS:
        return method, method
    mode, ik = method.removesuffix(GUIDED).split("+")
    return mode, ik


def plan_episodes(
    families: Sequence[str], seeds: Iterable[int], methods: Sequence[str]
) -> list[Episode]:
    """Every episode, seed by seed, so that paired results arrive together.

    Raises:
        InvalidInputError: an unknown family or method (the message lists the valid ones).
    """
    bad = [f for f in families if f not in FAMILIES]
    if bad:
        raise InvalidInputError(f"unknown family {bad}; valid families: {', '.join(FAMILIES)}")
    for method in methods:
        parse_method(method)
    return [Episode(f, int(s), m) for s in seeds for f in families for m in methods]


class _StepTimer:
    """A controller wrapper that keeps every tick's ``timings["total"]``, s."""

    def __init__(self, controller: Any) -> None:
        self.inner = controller
        self.robot = controller.robot
        self.config = controller.config
        self.mode = controller.mode
        self.guide = getattr(controller, "guide", None)
        self.samples: list[float] = []

    def reset(self) -> None:
        self.samples.clear()
        self.inner.reset()

    def step(self, q: Any, goal: Any, obstacles: list, dt: float, **pose: Any) -> Any:
        cmd = self.inner.step(q, goal, obstacles, dt, **pose)
        self.samples.append(float(cmd.timings["total"]))
        return cmd


def run_episode(episode: Episode, timeout_s: float | None = None) -> dict[str, Any]:
    """Generate and simulate one episode; never raises.

    Args:
        episode: what to run.
        timeout_s: trial length override, s; ``None`` keeps the family's (60 s).

    Returns:
        a JSON-ready row: the key, ``status`` (``"ok"`` or ``"error"``), ``error``
        (the exception text, or ``None``), the metrics of
        :meth:`swqp.SimResult.to_dict`, ``collision`` (``min_clearance < 0``),
        generator statistics (``gen_attempts``, ``gen_rejections``), step-time
        statistics (``step_median_s``, ``step_p99_s``, ``step_hist``) and
        bookkeeping (``episode_wall_s``, ``host``, ``finished_at``,
        ``swqp_version``).
    """
    from swqp.controller import Controller  # noqa: PLC0415
    from swqp.robots import Panda  # noqa: PLC0415
    from swqp.simulation import simulate  # noqa: PLC0415

    start = time.perf_counter()
    row: dict[str, Any] = {
        "family": episode.family,
        "seed": int(episode.seed),
        "method": episode.method,
        "timeout_override": timeout_s,
    }
    try:
        mode, ik = parse_method(episode.method)
        row.update(mode=mode, ik=ik)
        robot = Panda()
        instance = generate_instance(episode.family, episode.seed, robot)
        scenario = instance.scenario
        if timeout_s is not None:
            scenario = scenario.with_(timeout_s=timeout_s)
        row.update(
            scenario=scenario.name,
            num_obstacles=scenario.num_obstacles,
            timeout_s=scenario.timeout_s,
            gen_attempts=instance.attempts,
            gen_rejections=instance.rejections,
        )
        # the configuration swqp.simulate builds for a scenario
        guided = episode.method.endswith(GUIDED)
        config = scenario.controller_config(**({"guide": "ompl"} if guided else {}))
        if mode == "neo":
            from swqp.peers import NeoController  # noqa: PLC0415

            controller = NeoController(robot, config=config)
        else:
            controller = Controller(robot, mode=mode, config=config, ik=ik)
        timer = _StepTimer(controller)
        result = simulate(scenario, controller=timer, config=config, robot=robot, record=False)
        metrics = result.to_dict()
        metrics.pop("mode", None)
        metrics.pop("scenario", None)
        timings = metrics.pop("timings")
        row.update(metrics)
        row.update(
            status="ok",
            error=None,
            collision=result.min_clearance < 0.0,
            step_median_s=(timings.get("total") or {}).get("median"),
            step_p99_s=(timings.get("total") or {}).get("p99"),
            starworld_median_s=(timings.get("starworld") or {}).get("median")
            if mode == "starworld"
            else None,
            step_hist=step_histogram(timer.samples),
        )
        if timer.guide is not None:
            row.update(
                guide_counts=dict(timer.guide.counters),
                guide_plan_s=[round(t, 4) for t in timer.guide.plan_times],
                guide_failures=list(timer.guide.failures),
            )
    except Exception as exc:  # noqa: BLE001  (an episode failure must not stop the campaign)
        row.update(
            status="error",
            error=f"{type(exc).__name__}: {exc}",
            traceback=traceback.format_exc(limit=8),
            success=False,
        )
    row.update(
        episode_wall_s=time.perf_counter() - start,
        host=socket.gethostname(),
        finished_at=datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        swqp_version=_version(),
    )
    return row


@functools.lru_cache(maxsize=1)
def _version() -> str:
    """The swqp that ran the episode: its version and, in a git checkout, its commit."""
    from swqp.reporting import revision  # noqa: PLC0415

    try:
        version = metadata.version("swqp")
    except metadata.PackageNotFoundError:
        version = "unknown"
    where = revision()
    return f"{version} ({where})" if where.startswith("commit") else version


def crash_row(episode: Episode, timeout_s: float | None, message: str) -> dict[str, Any]:
    return {
        "family": episode.family,
        "seed": int(episode.seed),
        "method": episode.method,
        "timeout_override": timeout_s,
        "status": "error",
        "error": message,
        "success": False,
        "host": socket.gethostname(),
        "finished_at": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "swqp_version": _version(),
    }
