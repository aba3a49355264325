"""``vanet generate CONFIG``: the trajectory-generation mode (Sec. III-A.2, III-C.2) into ``runs/<name>/``.

Writes ``trajectory.npz`` (+ ``.json`` sidecar), ``config.yaml``, ``stick_figure.png`` (the arm along
the motion, virtual points marked, goal G) and ``curves.png`` (V, E, λ, A against s), and prints one
line per batch element (a summary table for large batches).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

import torch

from vanet import viz
from vanet.avoidance import FieldConfig, PotentialFieldPlanner, assess
from vanet.cli import config_path
from vanet.config import MAX_COUNT, SceneConfig, check_scene, load_config
from vanet.errors import ConfigError, UsageError
from vanet.exchange import Exchange
from vanet.generation import Generator, SolverConfig, Status, SubsystemGroup, Trajectory
from vanet.io import out_directory, run_directory, save_npz
from vanet.networks import ExactNetwork
from vanet.networks.base import KinematicsNetwork
from vanet.obstacles import Obstacle
from vanet.planning import GoalPlanner, PlannerConfig, build_planner

HELP = "generate a joint trajectory by the subsystems' cooperation and competition (Figs. 8-10)"
SECTION = "generation"
#: Batches up to this size get one summary line per element; larger ones a table.
LINES = 16
#: Shown at the end of ``vanet generate --help`` (and run by tests/test_readme.py).
EXAMPLES = (
    "vanet generate configs/fig8a.yaml",
    "vanet generate configs/fig8a.yaml --set generation.solver.max_steps=500 --out runs/fig8a-500",
    "vanet generate configs/fig8a.yaml --set generation.random_goals=64   # -> runs/fig8a-random64/",
)


@dataclasses.dataclass(frozen=True)
class GenerationConfig:
    """The ``generation`` section.

    Attributes:
        network: ``exact`` (the kinematics as a network: the paper's choice, Sec. III-C.2) or the
            path of a training checkpoint (``runs/<name>/checkpoint.pt``) holding every point.
        planners: One planner per virtual end-point, in the order of ``points``.
        fixed: Joints (1-based) clamped by (26), e.g. failed joints.
        goals: A batch: each goal replaces the goal of every ``goal`` planner (one element each).
        random_goals: A batch of this many goals, the end-effector positions of postures drawn
            uniformly within the joint limits (so every goal is reachable).
        seed: Seed of ``random_goals``.
        failures: Joints (1-based, as strings) that fail during the motion -> the time variable
            s at which they fail: (26) clamps them from then on, e.g. ``{"3": 1.0}``.
        obstacles: Obstacles of the task space (Fig. 10), sensed by ``potential-field`` planners;
            the clearance of every link is recorded and a motion that enters one is a collision.
        field: Influence distance, repulsion gain and step length of the potential field.
        solver: Integration and stopping options.
    """

    network: str = "exact"
    planners: tuple[PlannerConfig, ...] = ()
    fixed: tuple[int, ...] = ()
    goals: tuple[tuple[float, ...], ...] = ()
    random_goals: int = 0
    seed: int = 0
    failures: dict[str, float] = dataclasses.field(default_factory=dict)
    obstacles: tuple[Obstacle, ...] = ()
    field: FieldConfig = FieldConfig()
    solver: SolverConfig = SolverConfig()

    def check(self) -> None:
        """Goals and random goals are exclusive; at most one batch source."""
        if self.goals and self.random_goals:
            raise ValueError("goals: give goals or random_goals, not both")
        if not 0 <= self.random_goals <= MAX_COUNT:
            raise ValueError(
                f"random_goals: must be in [0, {MAX_COUNT:.0e}], got {self.random_goals}"
            )


@dataclasses.dataclass(frozen=True)
class GenerateConfig(SceneConfig):
    """A generation run: the scene (arm, virtual end-points, θ(0)) and the ``generation`` section."""

    generation: GenerationConfig = GenerationConfig()

    def check(self) -> None:
        """The scene, one planner per point, fixed joints on the arm, θ(0) inside free limits."""
        check_scene(self)
        gen = self.generation
        if len(gen.planners) != len(self.points):
            raise ValueError(
                f"generation.planners: one planner per point: {len(self.points)} points, "
                f"{len(gen.planners)} planners"
            )
        m = self.arm.n_joints
        for i, j in enumerate(gen.fixed):
            if not 1 <= j <= m:
                raise ValueError(f"generation.fixed[{i}]: joint {j} is not one of 1..{m}")
        for j, at in gen.failures.items():
            if not (j.isdigit() and 1 <= int(j) <= m):
                raise ValueError(f"generation.failures: joint {j!r} is not one of 1..{m}")
            if not at >= 0:
                raise ValueError(f"generation.failures.{j}: s must be >= 0, got {at}")
        theta0 = self.initial_posture()
        for j, (t, (lo, hi)) in enumerate(zip(theta0.tolist(), self.arm.joint_limits())):
            if (t in (lo, hi)) and (j + 1) not in gen.fixed:
                raise ValueError(
                    f"theta0[{j}]: {t:g} rad is at joint {j + 1}'s limit, where ḡ' = 0 (24): "
                    "the joint could never move; start inside the limits or fix it"
                )
        lam = gen.solver.lambda0
        if isinstance(lam, tuple) and len(lam) not in (1, len(self.points)):
            raise ValueError(
                f"generation.solver.lambda0: expected 1 or {len(self.points)} values, got {len(lam)}"
            )
        for i, g in enumerate(gen.goals):
            if len(g) != self.arm.build().task_dim:
                raise ValueError(
                    f"generation.goals[{i}]: expected {self.arm.build().task_dim} values"
                )
        dim = self.arm.build().task_dim
        for i, pc in enumerate(gen.planners):
            if pc.goal is not None and len(pc.goal) != dim:
                raise ValueError(f"generation.planners[{i}].goal: expected {dim} coordinates")
            if isinstance(pc.weight, tuple) and len(pc.weight) not in (1, dim):
                raise ValueError(f"generation.planners[{i}].weight: expected 1 or {dim} values")


SCHEMA = GenerateConfig


def load_networks(cfg: GenerateConfig, arm) -> KinematicsNetwork:
    """The subsystems' network: exact, or the trained one of a checkpoint, in ``points`` order."""
    points = cfg.virtual_points()
    if cfg.generation.network == "exact":
        return ExactNetwork(arm, points)
    from vanet.checkpoint import load_network

    net = load_network(cfg.generation.network, arm=arm)
    missing = [p.label(arm.n_joints) for p in points if p not in net.points]
    if missing:
        raise ConfigError(
            f"generation.network: {cfg.generation.network} has no subsystem for "
            f"{', '.join(missing)}"
        )
    return net.select([net.points.index(p) for p in points])


def batch_goals(cfg: GenerateConfig, arm) -> torch.Tensor | None:
    """(B, l) goals of a batch run, or None for a single run."""
    gen = cfg.generation
    if gen.goals:
        return torch.tensor(gen.goals, dtype=torch.float64)
    if gen.random_goals:
        rng = torch.Generator().manual_seed(gen.seed)
        lims = arm.limits().to(torch.float64)
        u = torch.rand(gen.random_goals, arm.n_joints, generator=rng, dtype=torch.float64)
        theta = lims[:, 0] + u * (lims[:, 1] - lims[:, 0])
        return arm.points(theta, [cfg.virtual_points()[-1]])[:, 0]
    return None


def build(
    cfg: GenerateConfig,
    subsystems: Sequence[int] | None = None,
    goals: Sequence[int] | None = None,
    exchange: Exchange | None = None,
) -> tuple[Generator, torch.Tensor]:
    """The generator of ``cfg`` and its initial postures θ(0) (B, m).

    Args:
        cfg: The resolved config.
        subsystems: Hold only these subsystems (0-based, contiguous, in order): their networks,
            planners and multipliers; the others are reached through ``exchange``.
        goals: Solve only these batch elements (0-based).
        exchange: How the holders' sums are added (default: in-process).
    """
    arm = cfg.arm.build()
    batch = batch_goals(cfg, arm)
    elements = range(1 if batch is None else batch.shape[0])
    if goals is not None:
        elements = [elements[i] for i in goals]
        batch = None if batch is None else batch[list(elements)]
    held = range(len(cfg.points)) if subsystems is None else list(subsystems)
    planners = []
    for k in held:
        pc = cfg.generation.planners[k]
        if pc.kind == "potential-field":
            planner = PotentialFieldPlanner.from_config(
                pc, arm.task_dim, cfg.generation.obstacles, cfg.generation.field
            )
        else:
            planner = build_planner(pc, arm.task_dim)
        if batch is not None and isinstance(planner, GoalPlanner | PotentialFieldPlanner):
            planner.goal = batch if planner.goal is not None else None
        planners.append(planner)
    fixed = torch.zeros(arm.n_joints, dtype=torch.bool)
    fixed[[j - 1 for j in cfg.generation.fixed]] = True
    failures = torch.full((arm.n_joints,), torch.inf, dtype=torch.float64)
    for j, at in cfg.generation.failures.items():
        failures[int(j) - 1] = at
    network = load_networks(cfg, arm)
    if subsystems is not None:
        network = network.select(list(held))
    gen = Generator(
        [SubsystemGroup(network, planners)],
        arm.limits().to(torch.float64),
        cfg.generation.solver,
        fixed,
        exchange,
        failures,
    )
    return gen, cfg.initial_posture().expand(len(elements), -1)


def summary(traj: Trajectory, labels: list[str]) -> list[str]:
    """One line per element (or a table for large batches): status, steps, s, worst errors."""
    err = traj.error  # (B, n)
    if len(traj.status) <= LINES:
        lines = []
        for b, st in enumerate(traj.status):
            worst = int(err[b].argmax())
            lines.append(
                f"[{b}] {st.value}: {int(traj.steps[b])} steps, s = {float(traj.s[b, -1]):.4g}, "
                f"{labels[-1]} error {1000 * float(err[b, -1]):.3g} mm, largest "
                f"{1000 * float(err[b, worst]):.3g} mm ({labels[worst]})"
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


def judge(cfg: GenerateConfig, traj: Trajectory):
    """The :class:`vanet.avoidance.Assessment` of a run with obstacles and a goal (else None)."""
    if not cfg.generation.obstacles:
        return None
    arm = cfg.arm.build()
    b, t, m = traj.theta.shape
    joints = arm.joint_positions(traj.theta.reshape(b * t, m)).reshape(b, t, m + 1, -1)[..., :2]
    ee = [k for k, pc in enumerate(cfg.generation.planners) if pc.goal is not None]
    if not ee:
        return None
    goal = cfg.generation.planners[ee[-1]].goal
    batch = batch_goals(cfg, arm)
    return assess(joints, traj.s, cfg.generation.obstacles, goal if batch is None else batch)


def write_outputs(out: Path, cfg: GenerateConfig, traj: Trajectory) -> None:
    """trajectory.npz (+ sidecar), stick_figure.png, motion.gif and curves.png of element 0."""
    arm = cfg.arm.build()
    arrays = traj.arrays()
    verdict = judge(cfg, traj)
    if verdict is not None:
        arrays["clearance"] = verdict.clearance
        arrays["min_clearance"] = verdict.min_clearance
        arrays["outcome"] = [o.value for o in verdict.outcome]
        arrays["status"] = [
            "collision" if o.value == "collision" else st
            for o, st in zip(verdict.outcome, arrays["status"])
        ]
    save_npz(out / "trajectory.npz", arrays, meta=cfg)
    first = traj.element(0)
    goal_rows = torch.tensor([pc.goal is not None for pc in cfg.generation.planners])
    goals = first.targets[0, -1].clone()
    goals[~goal_rows] = math.nan
    joints = arm.joint_positions(first.theta[0])[..., :2]
    title = f"{cfg.name}: {first.status[0].value}"
    if len(traj.status) > 1:
        title += f" (element 0 of {len(traj.status)})"
    circles = [(*o.center, o.radius) for o in cfg.generation.obstacles if o.type == "circle"]
    fig = viz.stick_figure(
        joints, first.points[0][..., :2], goals[:, :2], obstacles=circles, title=title
    )
    fig.savefig(out / "stick_figure.png", dpi=120, bbox_inches="tight")
    viz.animation(joints, out / "motion.gif", goals[:, :2], circles, title=title)
    series = {"V": first.V[0], "E": first.E[0], "λ": first.lam[0], "A": first.A[0]}
    fig = viz.curves(first.s[0], series, "s", log=("V", "E", "A"), title=cfg.name)
    fig.savefig(out / "curves.png", dpi=120, bbox_inches="tight")


def add_arguments(p: argparse.ArgumentParser) -> None:
    """CONFIG (also ``--config``), ``--set``, ``--out``, ``--quiet``, ``--nproc``, ``--split``."""
    from vanet.cli import add_config_arguments, positive_float, positive_int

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
        type=positive_float,
        default=30.0,
        help="with --nproc: a lost process ends the run [s]",
    )


def generate(cfg: GenerateConfig, args: argparse.Namespace, out: Path) -> Trajectory:
    """In-process, or over ``--nproc`` processes (or the ranks of torchrun) via vanet.parallel."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if args.nproc <= 1 and world <= 1:
        gen, theta0 = build(cfg)
        return gen.run(theta0, progress=not args.quiet)
    from vanet import parallel

    labels = [p.label(cfg.arm.n_joints) for p in cfg.virtual_points()]
    goals = batch_goals(cfg, cfg.arm.build())
    batch = 1 if goals is None else goals.shape[0]
    partial = out.with_name(f"{out.name}.partial")  # where a lost process's run is saved
    task = (build, (cfg,), labels, batch, args.split, args.timeout, partial, not args.quiet)
    if world > 1:  # started by torchrun: this process is one rank
        return parallel.generate(*task).trajectory
    return parallel.spawn(parallel.generate, args.nproc, task, timeout=args.timeout)[0].trajectory


def default_name(cfg: GenerateConfig) -> str:
    """``<name>``, or ``<name>-random<N>`` for a batch of N random goals (not to replace the run)."""
    n = cfg.generation.random_goals
    return f"{cfg.name}-random{n}" if n else cfg.name


def check_processes(cfg: GenerateConfig, args: argparse.Namespace, path: str) -> None:
    """Refuse more processes than there are subsystems (or goals, with ``--split goals``)."""
    world = int(os.environ.get("WORLD_SIZE", "1"))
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
    out = out_directory(args.out, default_name(cfg))
    traj = generate(cfg, args, out)
    if traj is None:  # a torchrun rank other than the first of a goal-sharded run
        return 0
    if int(os.environ.get("RANK", "0")) != 0:  # torchrun: one rank writes
        return 0
    with run_directory(out, cfg) as stage:
        write_outputs(stage, cfg, traj)
    labels = [p.label(cfg.arm.n_joints) for p in cfg.virtual_points()]
    for line in summary(traj, labels):
        print(line)
    if any(st is not Status.CONVERGED for st in traj.status):
        print("; ".join(f"{st.value}: {st.describe()}" for st in set(traj.status)))
    verdict = judge(cfg, traj)
    if verdict is not None:
        for b, (o, msg) in enumerate(zip(verdict.outcome, verdict.message)):
            if b < LINES:
                print(f"[{b}] {o.value}: {msg}")
    print(f"run in {out}/")
    return 0
