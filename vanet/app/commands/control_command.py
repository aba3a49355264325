"""``vanet control CONFIG``: distributed PTP control on the arm's dynamics (Sec. IV, Figs. 12-14).

The run itself is :mod:`vanet.app.recipes.control_recipe`.
"""

from __future__ import annotations

import argparse
import sys

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import SCHEMA, SECTION, ControlConfig, summary
from vanet.app.recipes.control_recipe import run as run_control
from vanet.app.recipes.memory import check_control
from vanet.app.run_directory import out_directory, shown

HELP = "simulate the distributed PTP control of Sec. IV and draw it (Figs. 12-14)"
#: Shown at the end of ``vanet control --help`` (and run by tests/test_readme.py).
EXAMPLES = (
    "vanet control configs/fig12a.yaml",
    "vanet control configs/fig14a.yaml --set control.t_final=5 --out runs/fig14a-5s",
    "vanet control configs/fig14a.yaml --set control.random_goals=8 --set control.t_final=2"
    "   # -> runs/fig14a-random8/",
)


def add_arguments(p: argparse.ArgumentParser) -> None:
    """CONFIG (or ``--config``), ``--set`` overrides, ``--out`` and ``--quiet``."""
    from vanet.app.commands.flags import add_config_arguments

    add_config_arguments(p, example="control.t_final=5")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def default_name(cfg: ControlConfig) -> str:
    """``<name>``, or ``<name>-random<N>`` for a batch of N random goals (not to replace the run)."""
    n = cfg.control.random_goals
    return f"{cfg.name}-random{n}" if n else cfg.name


def run(args: argparse.Namespace) -> int:
    """Load the config, simulate, and write the run directory."""
    from vanet.app.commands.flags import config_path

    path = config_path(args)
    cfg = load_config(path, ControlConfig, args.overrides)
    check_control(cfg)  # a batch this machine cannot hold, before any allocation
    out = out_directory(args.out, default_name(cfg))
    batch = run_control(cfg, out, progress=not args.quiet)
    for line in summary(batch):
        print(f"{cfg.name}: {line}", file=sys.stdout)
    print(f"run in {shown(out)}", file=sys.stdout)
    return 0


__all__ = ["EXAMPLES", "HELP", "SCHEMA", "SECTION", "add_arguments", "default_name", "run"]
