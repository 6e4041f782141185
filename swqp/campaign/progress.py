"""The one-line progress report of a campaign (:class:`Progress`)."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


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
