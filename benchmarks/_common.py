"""What the benchmarks share: where their results go, the machine they ran on, timing, table rows.

The scripts run as ``python benchmarks/<name>.py``, so this module is importable as ``_common``.
"""

from __future__ import annotations

import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

T = TypeVar("T")

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"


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


def write_results(name: str, lines: list[str]) -> Path:
    """Write ``lines`` to ``benchmarks/results/<name>.md`` and say where."""
    out = RESULTS / f"{name}.md"
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text("\n".join(lines) + "\n")
    print(f"wrote {out}")
    return out
