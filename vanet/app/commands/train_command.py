"""``vanet train [CONFIG]``: the training mode (Sec. III-A.1, III-C.1) into ``runs/<name>/``.

The run itself is :mod:`vanet.app.recipes.train_recipe`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import torch

from vanet.app.commands.flags import config_path
from vanet.app.config import load_config
from vanet.app.recipes.train_recipe import SCHEMA, SECTION, TrainConfig, train, train_comparison
from vanet.app.run_directory import out_directory, shown, wrote
from vanet.errors import CheckpointError, UsageError
from vanet.training.backprop import TrainResult
from vanet.training.checkpoint import FILE, read_checkpoint

HELP = "train the subsystem networks (Fig. 3, Fig. 5(a)/(b)); with compare:, draw Fig. 6"
#: The config trained when none is given: Fig. 5(b), the paper's five subsystems and settings.
DEFAULT_CONFIG = "configs/train.yaml"
#: Shown at the end of ``vanet train --help`` (and run by tests/test_readme.py).
EXAMPLES = (
    "vanet train configs/train.yaml --set network.kind=cumulative --out runs/fig5a",
    "vanet train configs/train.yaml --resume      # continue runs/train/ from its checkpoint",
    "vanet train --overwrite      # configs/train.yaml: Fig. 5(b) afresh, replacing runs/train/",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """CONFIG (optional), ``--set``, ``--out``, ``--resume`` or ``--overwrite``, ``--quiet``."""
    from vanet.app.commands.flags import add_config_arguments

    add_config_arguments(p, default=DEFAULT_CONFIG, example="training.iterations=20")
    again = p.add_mutually_exclusive_group()
    again.add_argument(
        "--resume", action="store_true", help="continue the run in --out from its last checkpoint"
    )
    again.add_argument(
        "--overwrite",
        action="store_true",
        help="start afresh in a run directory that holds a trained model, replacing it",
    )
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def summary(label: str, result: TrainResult) -> str:
    """One line: E_v before and after, the weights' error, where the run is."""
    h = result.history
    line = (
        f"{label}: E_v {float(h.loss[0]):.4g} -> {float(h.loss[-1]):.4g} m^2 after "
        f"{int(h.iteration[-1])} iterations"
    )
    if result.targets is not None:
        line += f"; max |w - l| = {result.weight_error():.3g} m"
    if h.validation_rmse is not None:
        line += f"; validation RMS {1000 * float(h.validation_rmse[-1].max()):.3g} mm (worst point)"
    if result.out is not None:
        line += f"; run in {shown(result.out)}"
    return line


def check_fresh(out: Path, cfg: TrainConfig, args: argparse.Namespace) -> None:
    """Refuse to start afresh over a trained model without ``--overwrite`` (or ``--resume``)."""
    if args.resume or args.overwrite:
        return
    runs = [out / kind for kind in cfg.compare] if cfg.compare else [out]
    for run in runs:
        if wrote(run, FILE):
            try:
                at = f" of iteration {read_checkpoint(run / FILE)['iteration']}"
            except CheckpointError:
                at = ""
            raise UsageError(
                f"--out {out}: holds a trained model ({run / FILE}{at}); continue it with "
                "--resume, or replace it with --overwrite"
            )


def run(args: argparse.Namespace) -> int:
    """Load the config, train (one network or the ``compare`` list) and print a summary."""
    path = config_path(args, DEFAULT_CONFIG)
    cfg = load_config(path, TrainConfig, args.overrides)
    out = out_directory(args.out, cfg.name)
    check_fresh(out, cfg, args)
    threads = torch.get_num_threads()
    # One intra-op thread: on small tensors a second one only spins (configs/iiwa14_train.yaml:
    # 8 s of CPU per iteration with two threads on two cores, 0.5 s with one, the weights
    # bitwise the same; docs/training.md).
    torch.set_num_threads(1)
    try:
        return _train(cfg, out, args)
    except KeyboardInterrupt as exc:  # Ctrl-C, SIGTERM, SIGHUP: say what is kept, and how to go on
        kept = getattr(exc, "kept", None)
        if kept is not None:
            print(f"interrupted: {kept} (continue with --resume)", file=sys.stderr)
        raise
    finally:
        torch.set_num_threads(threads)


def _train(cfg: TrainConfig, out: Path, args: argparse.Namespace) -> int:
    """Train and print the summary lines."""
    if cfg.compare:
        results = train_comparison(cfg, out, args.resume, progress=not args.quiet)
        for kind, result in results.items():
            print(summary(kind, result))
        print(f"learning curves: {shown(out)}learning_curves.png")
    else:
        print(summary(cfg.network.kind, train(cfg, out, args.resume, progress=not args.quiet)))
    return 0


__all__ = [
    "DEFAULT_CONFIG",
    "EXAMPLES",
    "HELP",
    "SCHEMA",
    "SECTION",
    "add_arguments",
    "run",
    "summary",
]
