"""SIGTERM and SIGHUP end a command as Ctrl-C does: the exception unwinds, staging is removed.

``kill``, ``timeout``, CI cancellation and ``docker stop`` send SIGTERM; closing a terminal sends
SIGHUP. Python's default for both is to die on the spot, which leaves a run's staging directory
and an unfinished marker behind. :func:`installed` makes both raise :class:`Terminated`, a
:class:`KeyboardInterrupt`, so every ``finally`` and ``except BaseException`` that cleans up after
Ctrl-C cleans up after them too. Lines that must not be cut in half run inside
:func:`vanet.uninterruptible.uninterruptible`, which holds all three back.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

from vanet.uninterruptible import SIGNALS


class Terminated(KeyboardInterrupt):
    """A command was ended by a signal; :attr:`signum` says which (the exit status is 128 + it)."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum


def _handler(signum: int, frame: FrameType | None) -> None:
    raise Terminated(signum)


@contextlib.contextmanager
def installed() -> Iterator[None]:
    """Make SIGINT, SIGTERM and SIGHUP raise :class:`Terminated` in the block (main thread only).

    The previous handlers are restored when the block ends (``vanet.app.cli.main`` may run
    inside another program: a test, a notebook).
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {signum: signal.signal(signum, _handler) for signum in SIGNALS}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def exit_status(exc: KeyboardInterrupt) -> int:
    """128 + the signal's number, as a shell reports a process a signal ended (Ctrl-C: 130)."""
    return 128 + getattr(exc, "signum", signal.SIGINT)


__all__ = ["Terminated", "exit_status", "installed"]
