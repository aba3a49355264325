"""Blocks that Ctrl-C, SIGTERM and SIGHUP do not cut in half.

:func:`uninterruptible` replaces the handlers of the three signals for its block by one that only
notes a signal, then restores them and delivers the first signal noted to its own handler: a
``KeyboardInterrupt``, a command's own handler (``vanet.app.signals``) or the default. Used where
an interruption would leave a mess that no ``finally`` can undo: moving a finished run into place,
starting a rank process (one interrupted between its start and its arguments would be left to
print ``EOFError`` on its own).
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator

#: The signals that end a run.
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


@contextlib.contextmanager
def uninterruptible() -> Iterator[None]:
    """Hold the signals of :data:`SIGNALS` until the block ends, then deliver the first.

    Only the main thread can set handlers: elsewhere the block runs as is. A signal whose handler
    was not set from Python (``signal.getsignal`` gives ``None``) cannot be restored and is not
    held.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pending: list[int] = []
    held = [s for s in SIGNALS if signal.getsignal(s) is not None]
    previous = {s: signal.signal(s, lambda signum, frame: pending.append(signum)) for s in held}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        if pending:
            signal.raise_signal(pending[0])


__all__ = ["SIGNALS", "uninterruptible"]
