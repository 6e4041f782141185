"""Crash-safe storage of campaign episodes: one JSON line per episode, and a CSV export.

Each row is written as one complete line with a single ``write`` on a file
opened in append mode, then flushed to disk (``fsync``) before the next episode
is recorded. A crash (or a kill) therefore loses at most the episode being
written; a line cut short by the crash is the only one without a trailing
newline, and :meth:`EpisodeStore.load` drops it (and truncates it away before
appending), so the file stays valid JSON lines.

Episodes are keyed by ``(family, seed, method)``; a rerun with the same file
skips the keys already present (resume). A file that is not a campaign file
(binary, not UTF-8, no line a row) is refused rather than appended to.
"""

from __future__ import annotations

import csv
import json
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from swqp.errors import PathError

#: the key of an episode: (family, seed, method)
EpisodeKey = tuple[str, int, str]

#: columns of the CSV export, in order (the dict-valued fields stay in the JSON lines)
CSV_COLUMNS = (
    "family",
    "seed",
    "method",
    "mode",
    "ik",
    "scenario",
    "status",
    "error",
    "success",
    "collision",
    "stop_reason",
    "final_error",
    "final_orientation_error",
    "success_tol_m",
    "success_tol_rad",
    "path_length",
    "straight_distance",
    "path_ratio",
    "time_to_goal",
    "sim_time",
    "min_clearance",
    "joint_limit_violation",
    "max_tracking_error",
    "num_ticks",
    "num_obstacles",
    "timeout_s",
    "gen_attempts",
    "step_median_s",
    "step_p99_s",
    "starworld_median_s",
    "wall_time",
    "episode_wall_s",
    "host",
    "finished_at",
)


def row_key(row: Mapping[str, Any]) -> EpisodeKey:
    """The ``(family, seed, method)`` key of a row."""
    return str(row["family"]), int(row["seed"]), str(row["method"])


class EpisodeStore:
    """An append-only JSON-lines file of campaign rows.

    Args:
        path: the ``.jsonl`` file; created (with its directory) on first append.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        #: complete lines that were not valid JSON rows when last loaded
        self.skipped_lines = 0

    def load(self) -> dict[EpisodeKey, dict[str, Any]]:
        """Every complete row in the file, by key (a later duplicate wins).

        A last line without its newline (a write cut short) is ignored and
        removed from the file, so that the next append starts on a fresh line.

        Raises:
            PathError: the file is a directory or cannot be read, or is not a
                campaign file (it is then left as it is): it holds binary data or
                text that is not UTF-8, none of its lines is a row, or its last
                line without a newline is not the start of a row.
        """
        self.skipped_lines = 0
        where = f"campaign file {self.path}"
        try:
            data = self.path.read_bytes()
        except FileNotFoundError:
            return {}
        except IsADirectoryError:
            raise PathError(f"{where} is a directory; give a file path") from None
        except OSError as exc:
            raise PathError(f"cannot read {where}: {exc.strerror or exc}") from exc
        complete = data.rfind(b"\n") + 1
        tail = data[complete:]
        # a write cut short leaves the start of a row, or zeros after a power cut
        if tail and not tail.startswith(b"{") and tail.strip(b"\0"):
            raise self._not_ours("its last line is not the start of a row")
        rows = self._parse(data[:complete])
        if tail:
            with open(self.path, "r+b") as handle:
                handle.truncate(complete)
                handle.flush()
                os.fsync(handle.fileno())
        return rows

    def _parse(self, data: bytes) -> dict[EpisodeKey, dict[str, Any]]:
        # rows are ASCII JSON: json.dumps escapes the rest
        if b"\0" in data:
            raise self._not_ours("it holds binary data")
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            reason = f"it is not UTF-8 text (byte 0x{data[exc.start]:02x} at offset {exc.start})"
            raise self._not_ours(reason) from exc
        rows: dict[EpisodeKey, dict[str, Any]] = {}
        for line in data.splitlines():
            if not line.strip():
                continue
            try:
                row = json.loads(line)
                rows[row_key(row)] = row
            except (ValueError, KeyError, TypeError):
                self.skipped_lines += 1
        if self.skipped_lines and not rows:
            raise self._not_ours(
                f"none of its {self.skipped_lines} lines is a row (JSON with family, seed "
                "and method)"
            )
        return rows

    def _not_ours(self, reason: str) -> PathError:
        return PathError(f"{self.path} is not a campaign file: {reason}; give another file")

    def append(self, row: Mapping[str, Any]) -> None:
        """Write ``row`` as one line and flush it to disk before returning.

        Raises:
            PathError: the line cannot be written (e.g. the disk is full).
        """
        line = (json.dumps(row, allow_nan=False, separators=(",", ":")) + "\n").encode("utf-8")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
            try:
                view = memoryview(line)
                while view:
                    view = view[os.write(fd, view) :]
                os.fsync(fd)
            finally:
                os.close(fd)
        except OSError as exc:
            raise PathError(
                f"cannot append to campaign file {self.path}: {exc.strerror or exc}"
            ) from exc


def export_csv(rows: Iterable[Mapping[str, Any]], path: str | Path) -> Path:
    """Write the scalar columns :data:`CSV_COLUMNS` of ``rows`` to ``path`` atomically.

    The file is written next to its destination and renamed over it, so a
    reader never sees half a CSV. Missing values are empty cells.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=CSV_COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row.get(k)) for k in CSV_COLUMNS})
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    return path
