"""How long ``vanet reproduce`` takes, figure by figure, in the quick and the full mode.

Run ``python benchmarks/reproduce.py`` (``--quick-only`` to skip the full mode); writes
``benchmarks/results/reproduce.md``. Targets: the quick mode under 2 minutes on 2 cores, the full
run under 15. Each figure runs alone (Fig. 13 compares the runs of Fig. 12 and costs only its
picture). The machine is shared, so beside the wall time the table gives the process's CPU time
(one thread: what the run costs on an idle core) and the load average.
"""

from __future__ import annotations

import argparse
import os
import platform
import tempfile
import time
from pathlib import Path

import torch
from _common import ROOT, write_results

from vanet import reproduce as rp


def timings(quick: bool, images: Path) -> list[tuple[str, float, float]]:
    """(figure, wall [s], CPU [s]) of every figure that runs a config."""
    rows = []
    for fig in rp.FIGURES:
        if fig.config is None:
            continue
        wall, cpu = time.perf_counter(), time.process_time()
        rp.reproduce([fig], ROOT / "configs", images, quick=quick, progress=False)
        rows.append((fig.label, time.perf_counter() - wall, time.process_time() - cpu))
        print(f"{'quick' if quick else 'full'} {rows[-1][0]}: {rows[-1][1]:.1f} s", flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick-only", action="store_true", help="skip the full mode")
    args = parser.parse_args()
    modes = (True,) if args.quick_only else (True, False)
    load = os.getloadavg()[0]
    with tempfile.TemporaryDirectory() as tmp:
        table = {quick: timings(quick, Path(tmp)) for quick in modes}
    lines = [
        "# `vanet reproduce` benchmark",
        "",
        f"`python benchmarks/reproduce.py` on {platform.machine()} ({os.cpu_count()} cores, shared "
        f"with other work: load average {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the "
        f"end), torch {torch.__version__}, one thread (as `reproduce` sets). CPU time is the "
        "process's own: what each run costs on an idle core.",
        "",
        "| figure | "
        + " | ".join(f"{m} wall [s] | {m} CPU [s]" for m in ("quick", "full")[: len(modes)])
        + " |",
        "|---|" + "---:|---:|" * len(modes),
    ]
    for i, (label, *_) in enumerate(table[True]):
        cells = [f"{table[q][i][1]:.1f} | {table[q][i][2]:.1f}" for q in modes]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    totals = [
        f"**{sum(r[1] for r in table[q]):.0f}** | **{sum(r[2] for r in table[q]):.0f}**"
        for q in modes
    ]
    lines.append("| all | " + " | ".join(totals) + " |")
    write_results("reproduce", lines)


if __name__ == "__main__":
    main()
