"""Campaigns: seeds x families x methods, run in parallel, stored row by row, resumable.

One *episode* is ``(family, seed, method)``: the instance
:func:`~swqp.campaign.generate` (family, seed), simulated with one method. Every
method runs on the same seeds, so results are paired. A *method* is a
controller mode and an execution layer, named ``"{mode}+{ik}"``
(:data:`METHODS`).

Episodes run on a :class:`concurrent.futures.ProcessPoolExecutor` (the default,
every core), in this process (``workers=1``), or on a Ray cluster
(``backend="ray"``, ``pip install swqp[cluster]``). Each finished episode is
appended to the output file at once (:class:`~swqp.campaign.store.EpisodeStore`);
a rerun with the same file runs only the missing episodes. An episode that
raises is recorded as a failure with its error text; a worker process that dies
is replaced and its episodes retried once, then recorded as failures. Worker
processes end when the campaign process dies, however it dies (SIGKILL included).
"""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import datetime
import multiprocessing
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any, NamedTuple, TextIO

from swqp.campaign.generators import FAMILIES, generate_instance
from swqp.campaign.stats import step_histogram
from swqp.campaign.store import EpisodeKey, EpisodeStore, export_csv, row_key
from swqp.errors import InvalidInputError, PathError, SwqpError

#: every method: controller mode x execution layer
METHODS = ("raw+qp", "raw+apf", "starworld+qp", "starworld+apf")
#: backends of :func:`run_campaign`
BACKENDS = ("local", "ray")
#: a worker crash is retried this many times before the episode is recorded as failed
MAX_CRASH_RETRIES = 1
#: how often a worker checks that the campaign process is still its parent, s
PARENT_POLL_S = 0.5
#: prctl option: a signal the kernel sends this process when its parent dies (linux/prctl.h)
_PR_SET_PDEATHSIG = 1


class CampaignError(SwqpError):
    """A campaign cannot run as asked (bad names, a mismatched output file, no Ray)."""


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
    """``"starworld+qp"`` -> ``("starworld", "qp")``.

    Raises:
        InvalidInputError: not one of :data:`METHODS`.
    """
    if method not in METHODS:
        raise InvalidInputError(f"unknown method {method!r}; valid methods: {', '.join(METHODS)}")
    mode, ik = method.split("+")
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


# ------------------------------------------------------------------ episodes
class _StepTimer:
    """A controller wrapper that keeps every tick's ``timings["total"]``, s."""

    def __init__(self, controller: Any) -> None:
        self.inner = controller
        self.robot = controller.robot
        self.config = controller.config
        self.mode = controller.mode
        self.samples: list[float] = []

    def reset(self) -> None:
        self.samples.clear()
        self.inner.reset()

    def step(self, q: Any, goal: Any, obstacles: list, dt: float) -> Any:
        cmd = self.inner.step(q, goal, obstacles, dt)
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
        config = scenario.controller_config()
        timer = _StepTimer(Controller(robot, mode=mode, config=config, ik=ik))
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


def _version() -> str:
    try:
        return metadata.version("swqp")
    except metadata.PackageNotFoundError:
        return "unknown"


def _crash_row(episode: Episode, timeout_s: float | None, message: str) -> dict[str, Any]:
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


# ------------------------------------------------------------------ progress
class Progress:
    """A one-line progress report on a stream (stderr by default), no dependency.

    On a terminal the line is redrawn in place; otherwise a line is printed at
    most every ``interval_s`` seconds and at the end.
    """

    def __init__(
        self,
        total: int,
        stream: TextIO | None = None,
        enabled: bool = True,
        interval_s: float = 10.0,
    ) -> None:
        self.total = total
        self.done = 0
        self.errors = 0
        self.successes = 0
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled and total > 0
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.interval_s = interval_s
        self._start = time.monotonic()
        self._last = -float("inf")

    def update(self, row: dict[str, Any]) -> None:
        """Count one finished episode and redraw."""
        self.done += 1
        self.errors += row.get("status") != "ok"
        self.successes += bool(row.get("success"))
        now = time.monotonic()
        due = self.tty or now - self._last >= self.interval_s or self.done == self.total
        if self.enabled and due:
            self._last = now
            self._draw(now)

    def _draw(self, now: float) -> None:
        elapsed = now - self._start
        eta = elapsed / self.done * (self.total - self.done) if self.done else float("nan")
        width = 24
        filled = int(width * self.done / self.total)
        text = (
            f"[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} episodes, "
            f"{self.successes} reached, {self.errors} errors, "
            f"{_duration(elapsed)} elapsed, eta {_duration(eta)}"
        )
        end = "" if self.tty and self.done < self.total else "\n"
        self.stream.write(("\r" + text + "\x1b[K" if self.tty else text) + end)
        self.stream.flush()

    def close(self) -> None:
        """End the line on a terminal if the run stopped early."""
        if self.enabled and self.tty and self.done < self.total:
            self.stream.write("\n")
            self.stream.flush()


def _duration(seconds: float) -> str:
    if seconds != seconds or seconds == float("inf"):  # NaN / inf
        return "--"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}h{m:02d}m{s:02d}s" if h else f"{m}m{s:02d}s"


# ------------------------------------------------------------------ backends
RowSink = Callable[[dict[str, Any]], None]


def _run_inline(episodes: Sequence[Episode], timeout_s: float | None, sink: RowSink) -> None:
    for episode in episodes:
        sink(run_episode(episode, timeout_s))


def _run_pool(
    episodes: Sequence[Episode], timeout_s: float | None, workers: int, sink: RowSink
) -> None:
    """Run on a process pool; at most ``2 workers`` episodes are queued at a time.

    Workers are started with ``spawn`` (no fork of a process holding MuJoCo and
    BLAS threads). A dead worker breaks the pool: a new pool is started and the
    episodes that were in flight are retried, :data:`MAX_CRASH_RETRIES` times.
    """
    queue = list(reversed(episodes))
    crashes: dict[Episode, int] = {}
    context = multiprocessing.get_context("spawn")
    while queue:
        broken: list[Episode] = []
        with (
            cf.ProcessPoolExecutor(
                max_workers=workers,
                mp_context=context,
                initializer=_end_with_parent,
                initargs=(os.getpid(),),
            ) as pool,
            _sigterm_as_exit(),
        ):
            running: dict[cf.Future, Episode] = {}
            try:
                while queue or running:
                    while queue and len(running) < 2 * workers and not broken:
                        episode = queue.pop()
                        running[pool.submit(run_episode, episode, timeout_s)] = episode
                    if not running:
                        break
                    done, _ = cf.wait(running, return_when=cf.FIRST_COMPLETED)
                    for future in done:
                        episode = running.pop(future)
                        try:
                            sink(future.result())
                        except cf.process.BrokenProcessPool:
                            broken.append(episode)
                        except Exception as exc:  # noqa: BLE001  (e.g. an unpicklable result)
                            sink(_crash_row(episode, timeout_s, f"{type(exc).__name__}: {exc}"))
            except BaseException:
                # interrupted (Ctrl-C, SIGTERM): the rows written so far stay, the
                # episodes in flight are dropped (a rerun runs them) and the workers
                # stop now instead of finishing them
                for future in running:
                    future.cancel()
                _stop_workers(pool)
                raise
        for episode in broken:
            crashes[episode] = crashes.get(episode, 0) + 1
            if crashes[episode] > MAX_CRASH_RETRIES:
                sink(_crash_row(episode, timeout_s, "worker process died (e.g. a segfault)"))
            else:
                queue.append(episode)


@contextlib.contextmanager
def _sigterm_as_exit() -> Iterator[None]:
    """Within the block, SIGTERM raises SystemExit (main thread only), so that an
    interrupted campaign stops its worker processes instead of leaving them behind."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _exit(signum: int, frame: object) -> None:
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, _exit)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def _end_with_parent(parent_pid: int) -> None:
    """Worker initializer: end this worker when the campaign process ``parent_pid`` dies.

    An idle worker waits on its task queue, whose write end it holds itself, so
    it never sees the parent go: after a SIGKILL of the campaign (which runs no
    clean-up) the workers would wait for ever, and the resource tracker with
    them, as it waits for every holder of its pipe. On Linux the kernel kills
    the worker with its parent (``PR_SET_PDEATHSIG``); a thread that watches
    the parent id covers the other systems and the cases prctl misses.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            ctypes.CDLL(None).prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL))
    if os.getppid() != parent_pid:  # the parent died before prctl took effect
        os._exit(1)
    threading.Thread(
        target=_exit_when_orphaned, args=(parent_pid,), name="end-with-parent", daemon=True
    ).start()


def _exit_when_orphaned(parent_pid: int, poll_s: float = PARENT_POLL_S) -> None:
    """Exit the process at once when its parent is no longer ``parent_pid``."""
    # an orphan is adopted by init or a subreaper: its parent id changes
    while os.getppid() == parent_pid:
        time.sleep(poll_s)
    os._exit(1)


def _stop_workers(pool: cf.ProcessPoolExecutor) -> None:
    """Cancel what is queued and terminate the pool's worker processes."""
    # the executor has no public way to stop running workers before Python 3.14
    # (and forgets them on shutdown: take them first)
    processes = list((getattr(pool, "_processes", None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    for process in processes:
        process.join(timeout=5.0)


def _run_ray(
    episodes: Sequence[Episode],
    timeout_s: float | None,
    workers: int | None,
    address: str | None,
    sink: RowSink,
) -> None:
    """Run on Ray: the cluster at ``address``, or a local one of ``workers`` CPUs.

    An already initialised Ray (``ray.init(...)`` by the caller, e.g. local mode
    in tests) is used as it is. Every node needs swqp installed.
    """
    try:
        import ray  # noqa: PLC0415  (optional dependency: pip install swqp[cluster])
    except ImportError as exc:
        raise CampaignError(
            "backend 'ray' needs Ray: pip install 'swqp[cluster]' (or pip install ray)"
        ) from exc
    if not ray.is_initialized():
        kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
        if address is None:
            kwargs["num_cpus"] = workers
        ray.init(address=address, **kwargs)
    remote = ray.remote(num_cpus=1)(run_episode)
    capacity = max(1, int(ray.cluster_resources().get("CPU", 1)))
    queue = list(reversed(episodes))
    running: dict[Any, Episode] = {}
    while queue or running:
        while queue and len(running) < 2 * capacity:
            episode = queue.pop()
            running[remote.remote(episode, timeout_s)] = episode
        done, _ = ray.wait(list(running), num_returns=1)
        for ref in done:
            episode = running.pop(ref)
            try:
                sink(ray.get(ref))
            except Exception as exc:  # noqa: BLE001  (a lost worker or node)
                sink(_crash_row(episode, timeout_s, f"{type(exc).__name__}: {exc}"))


# ------------------------------------------------------------------ campaign
@dataclass(frozen=True)
class CampaignResult:
    """What :func:`run_campaign` did.

    Attributes:
        rows: every row of the planned episodes (earlier runs' included), in plan order.
        ran: episodes run now; skipped: episodes found in the file and not rerun.
        path: the JSON-lines file; csv_path: the CSV export.
        elapsed_s: wall-clock time of this call, s.
    """

    rows: list[dict[str, Any]]
    ran: int
    skipped: int
    path: Path
    csv_path: Path
    elapsed_s: float


def run_campaign(
    out: str | Path,
    families: Sequence[str] = FAMILIES,
    n: int = 10,
    methods: Sequence[str] = METHODS,
    seed_start: int = 0,
    workers: int | None = None,
    timeout_s: float | None = None,
    resume: bool = True,
    retry_errors: bool = False,
    backend: str = "local",
    address: str | None = None,
    csv_path: str | Path | None = None,
    progress: bool | TextIO = True,
) -> CampaignResult:
    """Run ``n`` seeds x ``families`` x ``methods`` and store one row per episode.

    Args:
        out: JSON-lines file of rows (created; appended to when resuming).
        families: names from :data:`~swqp.campaign.FAMILIES`.
        n: seeds per family, ``seed_start, ..., seed_start + n - 1``.
        methods: names from :data:`METHODS`.
        seed_start: first seed.
        workers: processes (local) or CPUs of a new local Ray; default every core.
            ``1`` runs in this process.
        timeout_s: trial length override, s (``None``: the family's, 60 s). Rows
            remember it; resuming a file written with another value is refused.
        resume: skip the episodes already in ``out``; ``False`` moves an existing
            ``out`` to ``out.bak`` and starts afresh.
        retry_errors: when resuming, run again the episodes recorded as errors.
        backend: ``"local"`` or ``"ray"``.
        address: Ray cluster address (``"auto"``, ``"ray://host:10001"``); ``None``
            starts a local Ray.
        csv_path: CSV export, default ``out`` with suffix ``.csv``; rewritten at the end.
        progress: show the progress line on stderr (``True``), not (``False``), or
            on the given stream.

    Raises:
        InvalidInputError: unknown family, method or backend, or ``n < 0``.
        CampaignError: another campaign is writing to ``out`` (through any
            symlink to it); the file holds rows of another timeout; Ray missing.
        PathError: ``out`` is a directory, cannot be read or written, or is not
            a campaign file.
    """
    if backend not in BACKENDS:
        raise InvalidInputError(f"unknown backend {backend!r}; valid: {', '.join(BACKENDS)}")
    if n < 0:
        raise InvalidInputError(f"n must be >= 0, got {n}")
    plan = plan_episodes(families, range(seed_start, seed_start + n), methods)
    # the file itself, not a symlink to it: the lock and a --no-resume rename must
    # act on what every writer shares
    path = Path(out).resolve()
    if path.is_dir():
        raise PathError(f"campaign file {out} is a directory; give a file path")
    csv_out = Path(csv_path) if csv_path is not None else Path(out).with_suffix(".csv")
    workers = max(1, int(workers if workers is not None else (os.cpu_count() or 1)))
    started = time.perf_counter()

    lock = _lock_output(path)
    try:
        return _run_locked(
            plan,
            path,
            csv_out,
            workers,
            started,
            timeout_s,
            resume,
            retry_errors,
            backend,
            address,
            progress,
        )
    finally:
        lock.close()  # closing the file releases the lock


def _lock_output(path: Path) -> Any:
    """An exclusive advisory lock on the ``.lock`` file of the resolved ``path``, or CampaignError.

    Two campaigns writing to one file would each run the episodes the other
    has not yet written, and store them twice; a symlink to the file names the
    same lock.
    """
    path = Path(path).resolve()
    lock = path.with_name(path.name + ".lock")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        handle = open(lock, "a")  # noqa: SIM115 - held until done
    except OSError as exc:
        raise PathError(f"cannot create the lock file {lock}: {exc.strerror or exc}") from exc
    try:
        import fcntl  # noqa: PLC0415 - POSIX only; elsewhere no lock is taken

        fcntl.flock(handle.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
    except ImportError:
        pass
    except OSError as exc:
        handle.close()
        raise CampaignError(
            f"another campaign is writing to {path}; wait for it or use another --out"
        ) from exc
    return handle


def _run_locked(
    plan: list[Episode],
    path: Path,
    csv_out: Path,
    workers: int,
    started: float,
    timeout_s: float | None,
    resume: bool,
    retry_errors: bool,
    backend: str,
    address: str | None,
    progress: Any,
) -> CampaignResult:
    if not resume and path.exists():
        os.replace(path, path.with_name(path.name + ".bak"))
    store = EpisodeStore(path)
    existing = store.load()
    _check_settings(existing.values(), timeout_s, path)
    wanted = {e.key for e in plan}
    if retry_errors:
        existing = {k: r for k, r in existing.items() if r.get("status") == "ok"}
    todo = [e for e in plan if e.key not in existing]

    stream = progress if not isinstance(progress, bool) else None
    bar = Progress(len(todo), stream=stream, enabled=progress is not False)
    fresh: dict[EpisodeKey, dict[str, Any]] = {}

    def sink(row: dict[str, Any]) -> None:
        store.append(row)
        fresh[row_key(row)] = row
        bar.update(row)

    try:
        if backend == "ray":
            _run_ray(todo, timeout_s, workers, address, sink)
        elif workers == 1:
            _run_inline(todo, timeout_s, sink)
        else:
            _run_pool(todo, timeout_s, min(workers, max(1, len(todo))), sink)
    finally:
        bar.close()
        rows_now = {**existing, **fresh}
        ordered = [rows_now[e.key] for e in plan if e.key in rows_now]
        export_csv(ordered + [r for k, r in rows_now.items() if k not in wanted], csv_out)
    return CampaignResult(
        rows=ordered,
        ran=len(fresh),
        skipped=len(plan) - len(todo),
        path=path,
        csv_path=csv_out,
        elapsed_s=time.perf_counter() - started,
    )


def _check_settings(rows: Iterable[dict[str, Any]], timeout_s: float | None, path: Path) -> None:
    found = {r.get("timeout_override") for r in rows}
    other = found - {timeout_s}
    if other:
        raise CampaignError(
            f"{path} holds episodes run with timeout override {sorted(other, key=str)} s, "
            f"but this campaign uses {timeout_s}; pass the same --timeout to resume, "
            "or another --out (or --no-resume) to start afresh"
        )


def load_rows(path: str | Path) -> list[dict[str, Any]]:
    """Every row of a campaign file, in file order of first appearance."""
    return list(EpisodeStore(path).load().values())
