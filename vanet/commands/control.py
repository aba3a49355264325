"""``vanet control CONFIG``: distributed PTP control on the arm's dynamics (Sec. IV, Figs. 12-14)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from vanet.config import load_config
from vanet.control import ControlConfig, ControlResult, run_config
from vanet.io import out_directory, run_directory, save_npz

HELP = "simulate the distributed PTP control of Sec. IV and draw it (Figs. 12-14)"
SECTION = "control"
SCHEMA = ControlConfig
#: Shown at the end of ``vanet control --help`` (and run by tests/test_readme.py).
EXAMPLES = (
    "vanet control configs/fig12a.yaml",
    "vanet control configs/fig14a.yaml --set control.t_final=5 --out runs/fig14a-5s",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """CONFIG (or ``--config``), ``--set`` overrides, ``--out`` and ``--quiet``."""
    from vanet.cli import add_config_arguments

    add_config_arguments(p, example="control.t_final=5")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def write_outputs(out: Path, cfg: ControlConfig, result: ControlResult) -> None:
    """``trajectory.npz`` (+ JSON sidecar), the stick figure and the Fig. 13-style curves."""
    from vanet import viz

    save_npz(
        out / "trajectory.npz",
        result.arrays(),
        {"config": cfg, "status": result.status, "steps": result.steps},
    )
    viz.stick_figure(
        result.joints,
        points=result.points[..., :2],
        goals=result.targets[:, :2],
        title=f"{cfg.name}: {result.status} at t = {float(result.t[-1]):.2f} s",
        path=out / "stick_figure.png",
    )
    viz.control_curves({cfg.name: result}, title=cfg.name, path=out / "curves.png")


def run(args: argparse.Namespace) -> int:
    """Load the config, simulate, and write the run directory."""
    from vanet.cli import config_path

    path = config_path(args)
    cfg = load_config(path, ControlConfig, args.overrides)
    out = out_directory(args.out, cfg.name)
    with run_directory(out, cfg) as stage:
        result = run_config(cfg, progress=not args.quiet)
        write_outputs(stage, cfg, result)
    err = (result.points[-1] - result.targets).norm(dim=-1)
    print(
        f"{cfg.name}: {result.status} at t = {float(result.t[-1]):.3f} s after {result.steps} steps; "
        f"H {float(result.H[0]):.4g} -> {float(result.H[-1]):.4g} J; "
        f"end-effector error {float(err[-1]):.3g} m -> {out}",
        file=sys.stdout,
    )
    return 0
