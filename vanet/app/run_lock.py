"""One writer per run directory: a lock held for the whole run, refused in one line when taken.

The lock is ``flock`` on the directory itself (no lock file: nothing is added to the user's
tree), held by an open descriptor, so it ends with the process however it ends (``kill -9``
included). Within a process it is re-entrant: a run that opens the nested runs of a comparison,
or a recipe called by a command, takes it again without waiting on itself.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from vanet.errors import OutputError

_held: dict[Path, list[int]] = {}  # directory -> [fd, depth]: this process's locks


@contextlib.contextmanager
def locked(path: Path, given: str | Path) -> Iterator[None]:
    """Hold the lock of directory ``path`` for the block.

    Args:
        path: The directory, resolved.
        given: The directory as the user named it (for the message).

    Raises:
        OutputError: Another process holds it, or the directory cannot be opened.
    """
    if path in _held:
        _held[path][1] += 1
        try:
            yield
        finally:
            _held[path][1] -= 1
        return
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError as exc:
        raise OutputError(given, f"cannot open {path} ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise _busy(given) from None
    _held[path] = [fd, 1]
    try:
        yield
    finally:
        _held[path][1] -= 1
        if not _held[path][1]:
            del _held[path]
            os.close(fd)  # releases the lock


def _busy(given: str | Path) -> OutputError:
    return OutputError(
        given,
        "another vanet process is writing there; wait for it to end or name another directory",
    )


def _taken(path: Path) -> bool | None:
    """Whether another process holds the lock of directory ``path`` (None: cannot open it)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(fd)
    return False


def free(path: Path) -> bool:
    """Whether no process, this one included, holds the lock of directory ``path``."""
    return path not in _held and _taken(path) is False


def check_unlocked(path: Path, given: str | Path) -> None:
    """Refuse, up front, a directory that another process holds the lock of.

    Raises:
        OutputError: Another process holds it.
    """
    if path not in _held and _taken(path):
        raise _busy(given)


__all__ = ["check_unlocked", "free", "locked"]
