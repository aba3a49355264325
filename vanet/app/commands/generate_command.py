"""``vanet generate CONFIG``: the trajectory-generation mode (Sec. III-A.2, III-C.2) into ``runs/<name>/``.

Writes ``trajectory.npz`` (+ ``.json`` sidecar), ``config.yaml``, ``stick_figure.png`` (the arm along
the motion, virtual points marked, goal G) and ``curves.png`` (V, E, λ, A against s), and prints one
line per batch element (a summary table for large batches). The run itself is
:mod:`vanet.app.recipes.generate_recipe`.
"""

from __future__ import annotations

import argparse
import math
from collections import Counter

import torch

from vanet.app.commands.flags import config_path
from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import (
    SCHEMA,
    SECTION,
    GenerateConfig,
    judge,
    labels,
    notes,
    position_errors,
)
from vanet.app.recipes.generate_recipe import run as run_generation
from vanet.app.recipes.memory import check_generation
from vanet.app.run_directory import out_directory, shown
from vanet.errors import UsageError
from vanet.generation import Status, Trajectory
from vanet.parallel.group import Rank

HELP = "generate a joint trajectory by the subsystems' cooperation and competition (Figs. 8-10)"
#: Batches up to this size get one summary line per element; larger ones a table.
LINES = 16
#: Shown at the end of ``vanet generate --help`` (and run by tests/test_readme.py).
EXAMPLES = (
    "vanet generate configs/fig8a.yaml",
    "vanet generate configs/fig8a.yaml --set generation.solver.max_steps=500 --out runs/fig8a-500",
    "vanet generate configs/fig8a.yaml --set generation.random_goals=64   # -> runs/fig8a-random64/",
)


def summary(traj: Trajectory, labels: list[str], err: torch.Tensor | None = None) -> list[str]:
    """One line per element (or a table for large batches): status, steps, s, worst errors.

    ``err`` (B, n): the points' distances from their targets [m] (default ``traj.error``).
    """
    err = traj.error if err is None else err  # (B, n)
    if len(traj.status) <= LINES:
        lines = []
        for b, st in enumerate(traj.status):
            worst = int(err[b].argmax())
            arrival = float(traj.arrival[b])
            at = "never" if math.isnan(arrival) else f"first at s = {arrival:.4g}"
            lines.append(
                f"[{b}] {st.value}: {int(traj.steps[b])} steps, s = {float(traj.s[b, -1]):.4g}, "
                f"{labels[-1]} error {1000 * float(err[b, -1]):.3g} mm, largest "
                f"{1000 * float(err[b, worst]):.3g} mm ({labels[worst]}); required points within "
                f"tol {at}"
            )
        return lines
    counts = Counter(st.value for st in traj.status)
    ee = err[:, -1]
    lines = [f"{len(traj.status)} elements: " + ", ".join(f"{k} {v}" for k, v in counts.items())]
    lines.append(
        f"{labels[-1]} error [mm]: median {1000 * float(ee.median()):.3g}, max "
        f"{1000 * float(ee.max()):.3g}; within 1 mm: {float((ee < 1e-3).double().mean()):.1%}; "
        f"steps: median {int(traj.steps.median())}, max {int(traj.steps.max())}"
    )
    return lines


def add_arguments(p: argparse.ArgumentParser) -> None:
    """CONFIG (also ``--config``), ``--set``, ``--out``, ``--quiet``, ``--nproc``, ``--split``."""
    from vanet.app.commands.flags import add_config_arguments, positive_int, timeout_seconds

    add_config_arguments(p, example="generation.solver.max_steps=500")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument(
        "--nproc",
        type=positive_int,
        default=1,
        help="run in N processes on this machine (vanet.parallel; default 1: in-process); at "
        "most one per subsystem (or per goal, with --split goals)",
    )
    p.add_argument(
        "--split",
        choices=("subsystems", "goals"),
        default="subsystems",
        help="with --nproc: give each process a block of subsystems or of the batch's goals",
    )
    p.add_argument(
        "--timeout",
        type=timeout_seconds,
        default=30.0,
        help="with --nproc: a process silent this long [s] ends the run (at least 1 s)",
    )


def default_name(cfg: GenerateConfig) -> str:
    """``<name>``, or ``<name>-random<N>`` for a batch of N random goals (not to replace the run)."""
    n = cfg.generation.random_goals
    return f"{cfg.name}-random{n}" if n else cfg.name


def check_processes(cfg: GenerateConfig, args: argparse.Namespace, path: str) -> None:
    """Refuse more processes than there are subsystems (or goals, with ``--split goals``)."""
    world = Rank.from_env().world  # torchrun's WORLD_SIZE
    procs, flag = (world, "WORLD_SIZE") if world > 1 else (args.nproc, "--nproc")
    if procs <= 1:
        return
    if args.split == "goals":
        gen = cfg.generation
        count, what = len(gen.goals) or gen.random_goals or 1, "goals"
    else:
        count, what = len(cfg.points), "subsystems"
    if procs > count:
        raise UsageError(
            f"{flag} {procs}: more processes than the {count} {what} of {path} "
            f"(at most {count} with --split {args.split})"
        )


def run(args: argparse.Namespace) -> int:
    """Load the config, generate, write the run directory and print the summary."""
    path = config_path(args)
    cfg = load_config(path, GenerateConfig, args.overrides)
    check_processes(cfg, args, path)
    check_generation(cfg)  # a batch this machine cannot hold, before any allocation
    out = out_directory(args.out, default_name(cfg))
    answers = run_generation(cfg, out, args.nproc, args.split, args.timeout, not args.quiet)
    if answers is None:  # a torchrun rank that does not write
        return 0
    traj = answers.trajectory
    for line in summary(traj, labels(cfg), position_errors(cfg, traj)):
        print(line)
    if any(st is not Status.CONVERGED for st in traj.status):
        print("; ".join(f"{st.value}: {st.describe()}" for st in set(traj.status)))
    verdict = judge(cfg, traj)
    if verdict is not None:
        for b, (o, msg) in enumerate(zip(verdict.outcome, verdict.message)):
            if b < LINES:
                print(f"[{b}] {o.value}: {msg}")
    for line in notes(cfg, answers, LINES):
        print(line)
    print(f"run in {shown(out)}")
    return 0


__all__ = ["EXAMPLES", "HELP", "SCHEMA", "SECTION", "add_arguments", "run", "summary"]
