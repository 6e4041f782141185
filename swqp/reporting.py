"""Measured tables as Markdown, stamped with where and how they were measured.

The benchmarks, ``swqp compare``, ``swqp campaign`` and the arm examples print their
tables as text; with ``--markdown FILE`` they also write them with the date, the
machine, the command and the commit that produced them, so that a table in ``docs/``
is never typed by hand (docs/design.md §8).
"""

from __future__ import annotations

import contextlib
import datetime
import io
import os
import platform
import shlex
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

from swqp.output_paths import output_file, write_text

_REPOSITORY = Path(__file__).resolve().parent.parent


def machine() -> str:
    """One line on the machine: CPU model, cores, OS and Python."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"Python {platform.python_version()}"
    )


def revision() -> str:
    """The commit of the swqp source that runs (``+ changes`` when its tree is not
    clean), or its version when it is not a git checkout."""
    from importlib.metadata import PackageNotFoundError, version  # noqa: PLC0415

    try:
        head = subprocess.run(
            ["git", "-C", str(_REPOSITORY), "rev-parse", "--short", "HEAD"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        dirty = subprocess.run(
            ["git", "-C", str(_REPOSITORY), "status", "--porcelain", "--untracked-files=no"],
            capture_output=True, text=True, timeout=5, check=True,
        ).stdout.strip()  # fmt: skip
        return f"commit {head}" + (" + changes" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        try:
            return f"swqp {version('swqp')}"
        except PackageNotFoundError:
            return "swqp (unknown version)"


def command_line(argv: list[str] | None = None) -> str:
    """The command that is running, as a user would type it."""
    argv = sys.argv if argv is None else argv
    name = Path(argv[0]).name if argv else "python"
    program = "swqp" if name in ("swqp", "__main__.py", "cli.py") else f"python {argv[0]}"
    return " ".join([program, *(shlex.quote(a) for a in argv[1:])])


def markdown(
    title: str, table: str, notes: str = "", command: str | None = None, fenced: bool = True
) -> str:
    """``table`` under a heading and a line saying when, where, with which command and on
    which commit it was measured; ``fenced``: the table is fixed-width text (put in a
    code block), else Markdown already."""
    when = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    stamp = (
        f"Measured {when} with `{command or command_line()}` on {revision()}; machine: {machine()}."
    )
    body = ["```text", table.rstrip("\n"), "```"] if fenced else [table.rstrip("\n")]
    parts = [f"## {title}", "", stamp, "", *body, ""]
    if notes:
        parts += [notes.rstrip("\n"), ""]
    return "\n".join(parts)


def write_markdown(
    path: Path | str, title: str, table: str, notes: str = "", fenced: bool = True
) -> Path:
    """Write :func:`markdown` to ``path`` (its folder must exist); returns the path."""
    path = output_file(path, "Markdown report")
    write_text(path, markdown(title, table, notes, fenced=fenced), "Markdown report")
    print(f"table written to {path}")
    return path


class Tee(io.TextIOBase):
    """A text stream that writes to ``stream`` (default: the current stdout) and keeps
    a copy (:meth:`getvalue`)."""

    def __init__(self, stream: io.TextIOBase | None = None) -> None:
        self._stream = stream if stream is not None else sys.stdout
        self._copy = io.StringIO()

    def write(self, text: str) -> int:
        self._copy.write(text)
        return self._stream.write(text)

    def flush(self) -> None:
        self._stream.flush()

    def getvalue(self) -> str:
        return self._copy.getvalue()


@contextlib.contextmanager
def markdown_output(path: Path | str | None, title: str, notes: str = "") -> Iterator[None]:
    """Everything printed inside the block also goes to the Markdown report ``path``
    (checked before the block runs); ``None`` writes nothing."""
    if path is None:
        yield
        return
    path = output_file(path, "Markdown report")
    tee = Tee()
    with contextlib.redirect_stdout(tee):
        yield
    write_markdown(path, title, tee.getvalue(), notes)
