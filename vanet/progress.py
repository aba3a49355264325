"""Progress of a long loop on stderr: a tqdm bar on a terminal, a plain line now and then in a log.

A tqdm bar redraws itself with carriage returns, which a log file (stderr redirected, a batch
job, CI) keeps as one long line of ~120 updates. :func:`bar` therefore gives a tqdm bar only when
stderr is a terminal (or a Jupyter kernel, where tqdm draws a widget), and otherwise a
:class:`Lines` progress that prints one newline-terminated line every :data:`PERIOD` seconds and
one at the end. Disabled (``--quiet``), nothing is drawn but :meth:`Lines.write` still prints.

Either way a bar used as a context manager whose block ends normally ends at its total: a run that
stops early (a simulation at rest before ``t_final``) is done, at 100 %, not at 36 %. A bar over
an iterable of known length (the figures of ``vanet reproduce``) has that length as its total, so
its lines show the share done and the time left.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Iterator
from typing import IO, Any

from tqdm import tqdm

#: Seconds between two plain lines when stderr is not a terminal.
PERIOD = 5.0


class Lines:
    """Progress as plain lines: one every ``period`` s of :meth:`update` calls, and one at the end.

    Has the part of tqdm's interface vanet uses (``n``, :meth:`update`, :meth:`set_postfix`,
    :meth:`set_postfix_str`, :meth:`write`, :meth:`close`, iteration, ``with``).

    Args:
        iterable: Items to iterate over (each counts one), or None.
        desc: What progresses (the line's prefix).
        total: The count at the end, or None if unknown.
        initial: The count at the start (a resumed run).
        unit: What is counted.
        decimals: Show the count with this many decimals (a float count, e.g. simulated time).
        file: Where lines go (default: ``sys.stderr`` at construction).
        enabled: False: print no progress lines (:meth:`write` still prints).
        period: Seconds between lines [s] (default :data:`PERIOD`).
        clock: Monotonic time [s] (for tests).
    """

    def __init__(
        self,
        iterable: Iterable[Any] | None = None,
        desc: str = "",
        total: float | None = None,
        initial: float = 0,
        unit: str = "it",
        decimals: int | None = None,
        file: IO[str] | None = None,
        enabled: bool = True,
        period: float | None = None,
        clock: Callable[[], float] = time.monotonic,
    ):
        if total is None and hasattr(iterable, "__len__"):
            total = len(iterable)  # type: ignore[arg-type]
        self.iterable, self.desc, self.total, self.unit = iterable, desc, total, unit
        self.n, self.initial, self.decimals = initial, initial, decimals
        self.file = sys.stderr if file is None else file
        self.enabled, self.clock = enabled, clock
        self.period = PERIOD if period is None else period
        self.postfix = ""
        self.start = self.last = clock()
        self.shown: float | None = None  # the count of the last line printed
        self.closed = False

    def update(self, n: float = 1) -> None:
        """Count ``n`` more; print a line if ``period`` s have passed since the last one."""
        self.n += n
        if self.enabled and self.clock() - self.last >= self.period:
            self._show()

    def set_postfix(self, **values: Any) -> None:
        """Append ``key=value`` pairs to the next lines."""
        self.postfix = ", ".join(f"{k}={v}" for k, v in values.items())

    def set_postfix_str(self, text: str) -> None:
        """Append ``text`` to the next lines."""
        self.postfix = text

    def write(self, text: str, file: IO[str] | None = None) -> None:
        """Print a message line (also when disabled)."""
        print(text, file=self.file if file is None else file, flush=True)

    def close(self) -> None:
        """Print the final line (unless the last line already showed this count)."""
        if self.closed:
            return
        self.closed = True
        if self.enabled and self.shown != self.n:
            self._show()

    def line(self) -> str:
        """``desc: n/total unit (p%) [elapsed<remaining] postfix``, as tqdm's words."""
        now = self.clock()
        elapsed = now - self.start
        count = self._number(self.n)
        if self.total is None:
            text = f"{self.desc}: {count} {self.unit} [{tqdm.format_interval(elapsed)}]"
        else:
            pct = 100.0 * self.n / self.total if self.total else 100.0
            done = self.n - self.initial
            left = elapsed * (self.total - self.n) / done if done > 0 else None
            eta = "?" if left is None else tqdm.format_interval(left)
            text = (
                f"{self.desc}: {count}/{self._number(self.total)} {self.unit} ({pct:.0f}%) "
                f"[{tqdm.format_interval(elapsed)}<{eta}]"
            )
        return f"{text} {self.postfix}" if self.postfix else text

    def _number(self, x: float) -> str:
        return f"{x:.{self.decimals}f}" if self.decimals is not None else f"{x:g}"

    def _show(self) -> None:
        print(self.line(), file=self.file, flush=True)
        self.last, self.shown = self.clock(), self.n

    def __iter__(self) -> Iterator[Any]:
        if self.iterable is None:
            raise TypeError("Lines: nothing to iterate over (no iterable given)")
        try:
            for item in self.iterable:
                yield item
                self.update(1)
        finally:
            self.close()

    def __enter__(self) -> Lines:
        return self

    def __exit__(self, kind: object, *exc: object) -> None:
        if kind is None:
            _finish(self)
        self.close()


def _finish(bar: Any) -> None:
    """Count a bar up to its total (its block ended normally: the loop is done)."""
    if bar.total is not None and bar.n < bar.total:
        bar.update(bar.total - bar.n)


class _Finishing:
    """A tqdm bar that ends at its total when its ``with`` block ends normally."""

    def __exit__(self, kind: Any, value: Any, traceback: Any) -> Any:
        if kind is None:
            _finish(self)
        return super().__exit__(kind, value, traceback)  # type: ignore[misc]


def _terminal(file: IO[str]) -> bool:
    try:
        return bool(file.isatty())
    except (AttributeError, ValueError):  # no isatty, or a closed file
        return False


def _notebook() -> bool:
    """Whether this process is a Jupyter kernel (where tqdm draws a widget)."""
    ipython = sys.modules.get("IPython")
    shell = ipython.get_ipython() if ipython is not None else None
    return shell is not None and "IPKernelApp" in getattr(shell, "config", {})


def bar(
    iterable: Iterable[Any] | None = None,
    *,
    desc: str,
    total: float | None = None,
    initial: float = 0,
    unit: str = "it",
    decimals: int | None = None,
    enabled: bool = True,
    leave: bool = False,
) -> Any:
    """The progress of a loop on stderr: tqdm on a terminal or in a notebook, else :class:`Lines`.

    Args:
        iterable: Items to iterate over (each counts one), or None (count with ``update``).
        desc: What progresses.
        total: The count at the end, or None if unknown.
        initial: The count at the start (a resumed run).
        unit: What is counted.
        decimals: Show the count with this many decimals (a float count, e.g. simulated time).
        enabled: False (``--quiet``): draw nothing; ``write`` still prints.
        leave: Keep the finished tqdm bar on the terminal.

    Returns:
        A tqdm bar or a :class:`Lines`, both with ``n``, ``update``, ``set_postfix``,
        ``set_postfix_str``, ``write``, ``close``, iteration and ``with``.
    """
    file = sys.stderr
    live = enabled and (_terminal(file) or _notebook())
    if not live:
        return Lines(iterable, desc, total, initial, unit, decimals, file, enabled)
    fmt = None
    if decimals is not None:
        count = f"{{n:.{decimals}f}}/{{total:.{decimals}f}} {unit}"
        fmt = f"{{l_bar}}{{bar}}| {count} [{{elapsed}}<{{remaining}}{{postfix}}]"
    cls: Any = tqdm
    if _notebook():
        from tqdm.auto import tqdm as auto  # a widget where ipywidgets is installed

        cls = auto
    cls = type("Bar", (_Finishing, cls), {})
    return cls(
        iterable,
        desc=desc,
        total=total,
        initial=initial,
        unit=unit,
        file=file,
        leave=leave,
        bar_format=fmt,
    )


__all__ = ["PERIOD", "Lines", "bar"]
