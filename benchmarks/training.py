"""Training-mode timings and the learning-rate readings of Sec. III-C.1 (docs/training.md).

Run: ``python benchmarks/training.py`` (about 15 minutes on 2 idle cores; the per-pattern readings
take most of it). Writes ``--out`` (``runs/benchmarks/training.md``; the committed table is
``benchmarks/results/training.md``). ``--speed-only`` re-measures the timings and replaces only
that section of the existing ``--out`` (the other tables are deterministic, not timings).

1. Time per iteration over the 3125 postures and wall time to reach a 1e-3 m weight error (Fig. 5)
   with the default config; Fig. 3 time per iteration and validation error.
2. What the paper's printed settings (lr 1e-5, weights U[0, 1], 100 iterations) give under each
   reading of "iteration" and of the learning-rate scaling.
3. The default across initial-weight seeds.
"""

from __future__ import annotations

import os
import platform
import sys
import time
from pathlib import Path

import torch
from _common import parser, write_results

from vanet.app.config import load_config
from vanet.app.recipes.train_recipe import TrainConfig, train

ROOT = Path(__file__).resolve().parents[1]
DEFAULT = ROOT / "configs" / "train.yaml"
MLP = [
    "network.kind=mlp",
    "training.optimizer=adam",
    "training.lr=1.0e-2",
    "training.schedule=cosine",
    "data.validation=1000",
]
READINGS = [  # (name, overrides)
    ("full batch, sum over postures", ["training.batch_size=3125", "training.momentum=0.0"]),
    (
        "full batch, mean over postures (= lr 1e-5 / 3125)",
        ["training.batch_size=3125", "training.momentum=0.0", "training.lr=3.2e-9"],
    ),
    ("per pattern (batch 1)", ["training.batch_size=1", "training.momentum=0.0"]),
    ("mini-batch 125", ["training.momentum=0.0"]),
    ("full batch, momentum 0.9", ["training.batch_size=3125"]),
    ("per pattern (batch 1), momentum 0.9", ["training.batch_size=1"]),
    ("**mini-batch 125, momentum 0.9 (default)**", []),
    (
        "mini-batch 125, lr 2e-4 (20x printed), no momentum",
        ["training.lr=2.0e-4", "training.momentum=0.0"],
    ),
]


def cfg(*overrides: str) -> TrainConfig:
    return load_config(DEFAULT, TrainConfig, overrides)


def first_below(result, tol: float = 1e-3) -> int | None:
    err = (result.history.weights - result.targets).abs().max(dim=-1).values
    hit = torch.nonzero(err < tol)
    return int(hit[0]) if len(hit) else None


def timed(c: TrainConfig):
    """The result, its wall time and its CPU time [s]."""
    wall, cpu = time.perf_counter(), time.process_time()
    result = train(c, progress=False)
    return result, time.perf_counter() - wall, time.process_time() - cpu


def speed_table() -> list[str]:
    rows = [
        "| network | time / iteration, wall (CPU) [ms] | iterations to 1e-3 m | time to 1e-3 m, "
        "wall (CPU) [s] | after 100 iterations |",
        "| --- | --- | --- | --- | --- |",
    ]
    timed(cfg("training.iterations=1"))  # warm-up: first-call costs of the operators
    for kind, label in (("recursive", "Fig. 5(b)"), ("cumulative", "Fig. 5(a)")):
        result, wall, cpu = timed(cfg(f"network.kind={kind}"))
        hit = first_below(result)
        _, wall_hit, cpu_hit = timed(cfg(f"network.kind={kind}", f"training.iterations={hit}"))
        rows.append(
            f"| {label} ({kind}) | {10 * wall:.1f} ({10 * cpu:.1f}) | {hit} | "
            f"{wall_hit:.2f} ({cpu_hit:.2f}) | max abs(w - l) = {result.weight_error():.1e} m |"
        )
    for hidden, iterations in (("[32, 32]", 100), ("[64, 64]", 300)):
        result, wall, cpu = timed(
            cfg(*MLP, f"network.hidden={hidden}", f"training.iterations={iterations}")
        )
        rms = ", ".join(f"{1000 * v:.1f}" for v in result.history.validation_rmse[-1].tolist())
        rows.append(
            f"| Fig. 3 (mlp {hidden}, Adam 1e-2 cosine, {iterations} it.) | "
            f"{1000 * wall / iterations:.1f} ({1000 * cpu / iterations:.1f}) | - | - | "
            f"validation RMS [{rms}] mm |"
        )
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    return rows + ["", f"Load average while measuring (1, 5, 15 min): {load}."]


def readings_table() -> list[str]:
    rows = [
        "| reading (lr 1e-5 per pattern unless said) | 5(a) max abs(w - l) at 100 | 5(a) first <= 1e-3 | "
        "5(b) max abs(w - l) at 100 | 5(b) first <= 1e-3 | E_v(100)/E_v(0) 5(a), 5(b) |",
        "| --- | --- | --- | --- | --- | --- |",
    ]
    for name, overrides in READINGS:
        cells, ratios = [], []
        for kind in ("cumulative", "recursive"):
            result = train(cfg(f"network.kind={kind}", *overrides), progress=False)
            hit = first_below(result)
            cells += [f"{result.weight_error():.1e}", "-" if hit is None else str(hit)]
            ratios.append(f"{float(result.history.loss[-1] / result.history.loss[0]):.0e}")
        rows.append(f"| {name} | {' | '.join(cells)} | {', '.join(ratios)} |")
        print(rows[-1], file=sys.stderr)
    return rows


def seeds_table(seeds: int = 10) -> list[str]:
    rows = [
        "| network | max over seeds of abs(w - l) at 100 | first iteration <= 1e-3 (per seed) |",
        "| --- | --- | --- |",
    ]
    for kind in ("cumulative", "recursive"):
        results = [
            train(cfg(f"network.kind={kind}", f"training.seed={s}"), progress=False)
            for s in range(seeds)
        ]
        worst = max(r.weight_error() for r in results)
        hits = ", ".join(str(first_below(r)) for r in results)
        rows.append(f"| {kind} | {worst:.1e} | {hits} |")
    return rows


SPEED = "## Speed (target: Fig. 5(b) to 1e-3 m weight error in under 2 s)"


def main(argv: list[str] | None = None) -> None:
    p = parser("training", __doc__)
    p.add_argument("--speed-only", action="store_true", help="replace only the timings of --out")
    args = p.parse_args(argv)
    if args.speed_only and not (args.out.is_file() and SPEED in args.out.read_text()):
        p.error(f"--speed-only: {args.out} is not a results file of this benchmark")
    torch.set_num_threads(1)
    speed = [SPEED, ""] + speed_table()
    if args.speed_only:
        text = args.out.read_text()
        start = text.index(SPEED)
        end = text.index("\n## ", start + len(SPEED))
        args.out.write_text(text[:start] + "\n".join(speed) + "\n" + text[end:])
        print("\n".join(speed))
        return
    header = [
        "# Training benchmark (`python benchmarks/training.py`)",
        "",
        f"Machine: {platform.processor() or platform.machine()}, {os.cpu_count()} cores (shared), "
        f"torch {torch.__version__}, 1 intra-op thread, float64. Default config: "
        "`configs/train.yaml` (lr 1e-5 per pattern, momentum 0.9, mini-batches of 125, weights "
        "U[0, 1], 3125 grid postures, seed 0). Times exclude imports and include building the "
        "data and the network; no run directory (no TensorBoard, no checkpoints).",
        "",
    ]
    lines = header + speed
    lines += ["", "## The printed settings under each reading (seed 0)", ""] + readings_table()
    lines += ["", "## The default across initial-weight seeds 0-9", ""] + seeds_table()
    print("\n".join(lines))
    write_results("training", lines, args.out)


if __name__ == "__main__":
    main()
