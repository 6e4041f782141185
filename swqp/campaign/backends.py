"""Where a campaign's episodes run: in this process, on a process pool whose workers
end with the campaign process however it dies, or on a Ray cluster. Each backend
hands every finished row to a sink; a worker that dies is retried, then recorded."""

from __future__ import annotations

import concurrent.futures as cf
import contextlib
import ctypes
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from swqp.campaign.episodes import Episode, crash_row
from swqp.errors import CampaignError

#: a worker crash is retried this many times before the episode is recorded as failed
MAX_CRASH_RETRIES = 1
#: how often a worker checks that the campaign process is still its parent, s
PARENT_POLL_S = 0.5
#: prctl option: a signal the kernel sends this process when its parent dies (linux/prctl.h)
_PR_SET_PDEATHSIG = 1

#: where each finished row goes
RowSink = Callable[[dict[str, Any]], None]
#: what runs one episode (:func:`swqp.campaign.run_episode`): (episode, timeout_s) -> row
EpisodeRunner = Callable[[Episode, float | None], dict[str, Any]]


def run_inline(
    episodes: Sequence[Episode], run: EpisodeRunner, timeout_s: float | None, sink: RowSink
) -> None:
    """Run in this process, one episode after the other."""
    for episode in episodes:
        sink(run(episode, timeout_s))


def run_pool(
    episodes: Sequence[Episode],
    run: EpisodeRunner,
    timeout_s: float | None,
    workers: int,
    sink: RowSink,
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
                        running[pool.submit(run, episode, timeout_s)] = episode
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
                            sink(crash_row(episode, timeout_s, f"{type(exc).__name__}: {exc}"))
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
                sink(crash_row(episode, timeout_s, "worker process died (e.g. a segfault)"))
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


def run_ray(
    episodes: Sequence[Episode],
    run: EpisodeRunner,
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
    remote = ray.remote(num_cpus=1)(run)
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
                sink(crash_row(episode, timeout_s, f"{type(exc).__name__}: {exc}"))
