"""Output files and folders named on the command line, checked before the work starts.

A run takes up to a minute and a campaign hours: a mistyped ``--json`` or
``--out`` must be reported at once, not when the results are ready. Each check
raises :class:`~swqp.errors.PathError` naming the path and what is wrong.

Missing folders are not created above the path given: the folder of an output
file must exist, and :func:`output_folder` creates only the folder it is given,
inside an existing one. A typo such as ``--json /reslts/a.json`` is then an
error instead of a new ``/reslts`` folder.
"""

from __future__ import annotations

import os
from pathlib import Path

from swqp.errors import PathError


def output_file(path: str | Path, what: str) -> Path:
    """``path``, once it is known that a file can be written there.

    Args:
        path: the file to be written (it may exist: it is not changed here).
        what: what the file is, for the message (e.g. ``"metrics file"``).

    Raises:
        PathError: ``path`` is a directory, its folder does not exist or is not
            a folder, or the file cannot be opened for writing (no permission, a
            read-only or virtual file system such as ``/proc``).
    """
    path = Path(path)
    try:
        if path.is_dir():
            raise PathError(f"{what} {path} is a directory; give a file path")
        folder = path.parent
        if not folder.is_dir():
            problem = "is not a folder" if folder.exists() else "does not exist"
            raise PathError(
                f"cannot write {what} {path}: folder {folder} {problem}; create it first or "
                "choose another path"
            )
        # opening is the only reliable test: permission bits say nothing for root or
        # /proc; a file made for the test is removed (through a symlink: its target)
        target = Path(os.path.realpath(path))
        existed = target.exists()
        with open(target, "a" if existed else "x"):
            pass
        if not existed:
            target.unlink()
    except OSError as exc:
        raise PathError(f"cannot write {what} {path}: {exc.strerror or exc}") from exc
    return path


def output_folder(path: str | Path, what: str) -> Path:
    """``path``, created if missing (not its parents), once it is known to be a folder.

    Raises:
        PathError: ``path`` is a file, its parent folder does not exist, or it
            cannot be created (no permission, a virtual file system such as ``/proc``).
    """
    path = Path(path)
    try:
        path.mkdir(exist_ok=True)
    except FileExistsError:
        raise PathError(f"{what} {path} is a file, not a folder") from None
    except FileNotFoundError as exc:
        if not path.parent.is_dir():
            raise PathError(
                f"cannot create {what} {path}: folder {path.parent} does not exist; create it "
                "first or choose another path"
            ) from exc
        raise PathError(f"cannot create {what} {path}: {exc.strerror}") from exc
    except OSError as exc:
        raise PathError(f"cannot create {what} {path}: {exc.strerror or exc}") from exc
    return path


def write_text(path: Path, text: str, what: str) -> Path:
    """Write ``text`` (UTF-8) to ``path``.

    Raises:
        PathError: the file cannot be written (e.g. the disk is full).
    """
    try:
        path.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise PathError(f"cannot write {what} {path}: {exc.strerror or exc}") from exc
    return path
