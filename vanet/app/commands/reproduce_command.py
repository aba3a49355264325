"""``vanet reproduce [--quick] [--only fig8] [--out DIR]``: every figure of the paper, and the report.

Runs the figures of :data:`vanet.app.reproduce.FIGURES` (Fig. 6, 8(a)-(d), 8, 9, 10(a)-(c), 12(a)-(c),
13, 14(a)-(c)) through the library with a progress bar, with their scene families, sweeps and
learned-network runs, and writes ``DIR/reproduction.md`` with its images and results in
``DIR/images/reproduction/``. The default ``DIR`` is ``docs/`` for the full
run of every figure (the committed report); a quick or partial run goes to
``runs/reproduce-quick/`` or ``runs/reproduce/`` instead, so that it never overwrites the committed
report unless ``--out docs`` says so.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from vanet.app import reproduce as rp
from vanet.errors import ConfigError

HELP = "run every figure of the paper and write the reproduction report (docs/reproduction.md)"


def add_arguments(p: argparse.ArgumentParser) -> None:
    """``--quick``, ``--only``, ``--out``, ``--configs``, ``--quiet``."""
    p.add_argument(
        "--quick",
        action="store_true",
        help="shortened training and dynamic simulations, small scene families and sweeps, no "
        "learned networks (about a minute of CPU)",
    )
    p.add_argument(
        "--only",
        action="append",
        default=[],
        metavar="FIG",
        help="only the figures whose keys start with FIG (e.g. fig8, fig12a,fig13; repeatable)",
    )
    p.add_argument(
        "--out",
        default=None,
        help="directory of reproduction.md and images/reproduction/ (default: docs/ for the full "
        "run of every figure, else runs/reproduce[-quick]/)",
    )
    p.add_argument(
        "--configs",
        default=None,
        help="the configs directory (default: configs/ here, else the repository's beside the package)",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def default_out(quick: bool, partial: bool) -> Path:
    """``docs/`` for the full run of every figure, else a directory under ``runs/``."""
    if not quick and not partial:
        return Path("docs")
    return Path("runs") / ("reproduce-quick" if quick else "reproduce")


def configs_dir(value: str | None) -> Path:
    """``--configs``, or ``configs/`` in the current directory, else the one beside the package."""
    path = Path(value or "configs")
    beside = Path(__file__).resolve().parents[3] / "configs"
    if value is None and not path.is_dir() and beside.is_dir():
        path = beside
    if not path.is_dir():
        raise ConfigError(f"--configs {path}: not a directory")
    return path


def check_runnable(figures, configs: Path) -> None:
    """Refuse a run in which no figure has its config: the report would hold nothing."""
    wanted = sorted({f.config for f in figures if f.config is not None})
    if wanted and not any((configs / name).is_file() for name in wanted):
        raise ConfigError(
            f"--configs {configs}: holds none of the figures' configs ({', '.join(wanted[:3])}"
            f"{' ...' if len(wanted) > 3 else ''}); name the configs/ of a vanet checkout"
        )


def run(args: argparse.Namespace) -> int:
    """Run the selected figures, write the report, print one line per figure."""
    figures = rp.select(args.only)
    configs = configs_dir(args.configs)
    check_runnable(figures, configs)
    out = Path(args.out) if args.out else default_out(args.quick, bool(args.only))
    rp.check_out(out, parents=args.out is None)  # before any figure runs
    start = time.perf_counter()
    with rp.staged_report(out) as stage:
        results = rp.reproduce(
            figures, configs, stage.images, quick=args.quick, progress=not args.quiet
        )
        rp.write_results(stage.images / rp.RESULTS, results, args.quick)
        stage.report.write_text(rp.render(results, args.quick))
    for r in results:
        print(f"{r.label}: {r.verdict}")
    print(f"report: {out / rp.REPORT} ({time.perf_counter() - start:.0f} s)", file=sys.stderr)
    return 0
