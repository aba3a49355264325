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
        raise OutputError(f"--out {given}: cannot open {path} ({exc.strerror})") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        os.close(fd)
        raise OutputError(
            f"--out {given}: another vanet process is writing there; wait for it to end or "
            "name another directory"
        ) from None
    _held[path] = [fd, 1]
    try:
        yield
    finally:
        _held[path][1] -= 1
        if not _held[path][1]:
            del _held[path]
            os.close(fd)  # releases the lock


def free(path: Path) -> bool:
    """Whether no process holds the lock of directory ``path``."""
    if path in _held:
        return False
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return False
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except BlockingIOError:
        return False
    finally:
        os.close(fd)
    return True


__all__ = ["free", "locked"]
