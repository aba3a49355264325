"""How long ``vanet reproduce`` takes, figure by figure, in the quick and the full mode.

Run ``python benchmarks/reproduce.py`` (``--quick-only`` to skip the full mode; ``--report DIR`` to
also write the full run's report there, as ``vanet reproduce --out DIR`` does); writes
``--out`` (the committed table: ``benchmarks/results/reproduce.md``). Targets: the quick mode well under 2 minutes on 2 cores, the
full run under 15. The figures run in order in one run, as the command runs them (a figure's time
includes its scene family, sweeps and learned-network runs; Fig. 8(a)'s includes training the
learned networks once). The machine is shared, so beside the wall time the table gives the
process's CPU time (one thread: what the run costs on an idle core) and the load average.
"""

from __future__ import annotations

import os
import platform
import tempfile
import time
from pathlib import Path

import torch
from _common import ROOT, parser, write_results

from vanet.app import reproduce as rp


def timings(quick: bool, out: Path) -> list[tuple[str, float, float, float]]:
    """(figure, wall [s], CPU [s], load average) of every figure; the report into ``out``."""
    rows = []
    clock = [time.perf_counter(), time.process_time()]

    def done(result: rp.Result) -> None:
        wall, cpu = time.perf_counter(), time.process_time()
        rows.append((result.label, wall - clock[0], cpu - clock[1], os.getloadavg()[0]))
        clock[:] = [wall, cpu]
        print(f"{'quick' if quick else 'full'} {result.label}: {rows[-1][1]:.0f} s", flush=True)

    with rp.staged_report(out) as stage:
        results = rp.reproduce(
            rp.FIGURES, ROOT / "configs", stage.images, quick, progress=False, done=done
        )
        rp.write_results(stage.images / rp.RESULTS, results, quick)
        stage.report.write_text(rp.render(results, quick))
    return rows


def main() -> None:
    args_parser = parser("reproduce", __doc__)
    args_parser.add_argument("--quick-only", action="store_true", help="skip the full mode")
    args_parser.add_argument("--report", default=None, help="write the full run's report here")
    args = args_parser.parse_args()
    modes = (True,) if args.quick_only else (True, False)
    load = os.getloadavg()[0]
    table = {}
    with tempfile.TemporaryDirectory() as tmp:
        for quick in modes:
            out = Path(args.report) if args.report and not quick else Path(tmp) / str(quick)
            table[quick] = timings(quick, out)
    lines = [
        "# `vanet reproduce` benchmark",
        "",
        f"`python benchmarks/reproduce.py` on {platform.machine()} ({os.cpu_count()} cores, shared "
        f"with other work: load average {load:.1f} at the start, {os.getloadavg()[0]:.1f} at the "
        f"end), torch {torch.__version__}, one thread (as `reproduce` sets). CPU time is the "
        "process's own: what each run costs on an idle core; the wall time is inflated by the "
        "load (the load average after each figure is given).",
        "",
        "| figure | "
        + " | ".join(f"{m} wall [s] | {m} CPU [s] | load" for m in ("quick", "full")[: len(modes)])
        + " |",
        "|---|" + "---:|---:|---:|" * len(modes),
    ]
    for i, (label, *_) in enumerate(table[True]):
        cells = [
            f"{table[q][i][1]:.1f} | {table[q][i][2]:.1f} | {table[q][i][3]:.1f}" for q in modes
        ]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    totals = [
        f"**{sum(r[1] for r in table[q]):.0f}** | **{sum(r[2] for r in table[q]):.0f}** | "
        for q in modes
    ]
    lines.append("| all | " + " | ".join(totals) + " |")
    write_results("reproduce", lines, args.out)


if __name__ == "__main__":
    main()
