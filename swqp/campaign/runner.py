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

import os
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

from swqp.campaign.backends import run_inline, run_pool, run_ray
from swqp.campaign.episodes import METHODS, Episode, plan_episodes, run_episode
from swqp.campaign.generators import FAMILIES
from swqp.campaign.progress import Progress
from swqp.campaign.store import EpisodeKey, EpisodeStore, export_csv, row_key
from swqp.errors import CampaignError, InvalidInputError, PathError

#: backends of :func:`run_campaign`
BACKENDS = ("local", "ray")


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
            run_ray(todo, run_episode, timeout_s, workers, address, sink)
        elif workers == 1:
            run_inline(todo, run_episode, timeout_s, sink)
        else:
            run_pool(todo, run_episode, timeout_s, min(workers, max(1, len(todo))), sink)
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
