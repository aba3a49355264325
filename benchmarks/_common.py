"""What the benchmarks share: their command line, where results go, the machine, timing, rows.

The scripts run as ``python benchmarks/<name>.py``, so this module is importable as ``_common``.
Every script's ``--help`` (:func:`parser`) says which optional extra it needs, and the script
stops with that one line when it is missing (:func:`need`). Results go only where ``--out``
says: by default ``runs/benchmarks/<name>.md`` under the current directory, never the
committed ``benchmarks/results/<name>.md`` unless ``--out`` names it.
"""

from __future__ import annotations

import argparse
import importlib
import platform
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

ROOT = Path(__file__).resolve().parents[1]


def machine() -> str:
    """The CPU model, from /proc/cpuinfo where there is one, else what ``platform`` says."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def timed(fn: Callable[[], T], repeats: int = 3) -> tuple[T, float, float]:
    """(result, median wall [s], median CPU [s]) of ``fn()``: one warm-up call, then ``repeats``
    timed ones unless the warm-up took over 2 s (then it is the measurement)."""
    w, c = time.perf_counter(), time.process_time()
    result = fn()
    walls, cpus = [time.perf_counter() - w], [time.process_time() - c]
    if walls[0] > 2.0:
        return result, walls[0], cpus[0]
    walls, cpus = [], []
    for _ in range(repeats):
        w, c = time.perf_counter(), time.process_time()
        result = fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return result, statistics.median(walls), statistics.median(cpus)


def emit(lines: list[str], row: str) -> None:
    """Append a table row to ``lines`` and show it at once (long benchmarks report as they go)."""
    lines.append(row)
    print(row, flush=True)


def default_out(name: str) -> Path:
    """``runs/benchmarks/<name>.md`` under the current directory."""
    return Path("runs") / "benchmarks" / f"{name}.md"


def parser(name: str, doc: str | None, extra: str | None = None) -> argparse.ArgumentParser:
    """The argument parser of ``benchmarks/<name>.py``, with ``--out`` and the extra it needs.

    Args:
        name: The script's name (its results are ``<name>.md``).
        doc: The script's docstring (its first line is the description).
        extra: The optional dependencies it needs (``bench``: ``pip install -e ".[bench]"``).
    """
    needs = f'needs the optional extra [{extra}]: pip install -e ".[{extra}]". ' if extra else ""
    p = argparse.ArgumentParser(
        prog=f"python benchmarks/{name}.py",
        description=(doc or name).splitlines()[0],
        epilog=f"{needs}The committed table is benchmarks/results/{name}.md: refresh it with "
        f"--out benchmarks/results/{name}.md.",
    )
    p.add_argument(
        "--out",
        type=Path,
        default=default_out(name),
        help=f"the results file (default: {default_out(name)})",
    )
    return p


def need(module: str, extra: str, script: str) -> None:
    """Stop with one line naming the extra to install if ``module`` cannot be imported."""
    try:
        importlib.import_module(module)
    except ImportError as exc:
        print(
            f'python benchmarks/{script}.py: needs {module} ({exc}): pip install -e ".[{extra}]"',
            file=sys.stderr,
        )
        raise SystemExit(2) from None


def write_results(name: str, lines: list[str], out: Path | None = None) -> Path:
    """Write ``lines`` to ``out`` (default :func:`default_out`) and say where."""
    out = default_out(name) if out is None else Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
    return out
