"""Generation runs (``vanet generate``): the config, its generator, and the run directory.

A run writes ``trajectory.npz`` (+ ``.json`` sidecar), ``config.yaml``, ``stick_figure.png`` (the arm
along the motion, virtual points marked, goal G), ``motion.gif`` and ``curves.png`` (V, E, λ, A
against s) into ``runs/<name>/``.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch

from vanet import viz
from vanet.avoidance import Assessment, FieldConfig, assess
from vanet.config import SceneConfig, check_scene
from vanet.exchange import Exchange
from vanet.generation import Generator, SolverConfig, SubsystemGroup, Trajectory
from vanet.io import run_directory, save_npz
from vanet.limits import MAX_COUNT
from vanet.networks import KinematicsNetwork
from vanet.obstacles import Obstacle
from vanet.planning import GoalPlanner, PlannerConfig, PotentialFieldPlanner, build_planner
from vanet.runs.common import subsystem_network

#: The config section this command reads (``vanet info`` picks the schema by it).
SECTION = "generation"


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
        for joint, at in gen.failures.items():
            if not (joint.isdigit() and 1 <= int(joint) <= m):
                raise ValueError(f"generation.failures: joint {joint!r} is not one of 1..{m}")
            if not at >= 0:
                raise ValueError(f"generation.failures.{joint}: s must be >= 0, got {at}")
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
        dim = self.arm.build().task_dim
        for i, g in enumerate(gen.goals):
            if len(g) != dim:
                raise ValueError(f"generation.goals[{i}]: expected {dim} values")
        for i, pc in enumerate(gen.planners):
            if pc.goal is not None and len(pc.goal) != dim:
                raise ValueError(f"generation.planners[{i}].goal: expected {dim} coordinates")
            if isinstance(pc.weight, tuple) and len(pc.weight) not in (1, dim):
                raise ValueError(f"generation.planners[{i}].weight: expected 1 or {dim} values")


#: The schema of this command's configs.
SCHEMA = GenerateConfig


def labels(cfg: GenerateConfig) -> list[str]:
    """The subsystems' names (``joint 3``, ``end-effector``, ...), in ``points`` order."""
    return [p.label(cfg.arm.n_joints) for p in cfg.virtual_points()]


def load_networks(cfg: GenerateConfig, arm: Any) -> KinematicsNetwork:
    """The subsystems' network: exact, or the trained one of a checkpoint, in ``points`` order."""
    return subsystem_network(
        cfg.generation.network, arm, cfg.virtual_points(), "generation.network"
    )


def batch_goals(cfg: GenerateConfig, arm: Any) -> torch.Tensor | None:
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
    elements: Sequence[int] = range(1 if batch is None else batch.shape[0])
    if goals is not None:
        elements = [elements[i] for i in goals]
        batch = None if batch is None else batch[list(elements)]
    held = range(len(cfg.points)) if subsystems is None else list(subsystems)
    gen = cfg.generation
    planners = []
    for k in held:
        planner = build_planner(gen.planners[k], arm.task_dim, gen.obstacles, gen.field)
        if batch is not None and isinstance(planner, GoalPlanner | PotentialFieldPlanner):
            planner.goal = batch if planner.goal is not None else None
        planners.append(planner)
    fixed = torch.zeros(arm.n_joints, dtype=torch.bool)
    fixed[[j - 1 for j in gen.fixed]] = True
    failures = torch.full((arm.n_joints,), torch.inf, dtype=torch.float64)
    for j, at in gen.failures.items():
        failures[int(j) - 1] = at
    network = load_networks(cfg, arm)
    if subsystems is not None:
        network = network.select(list(held))
    generator = Generator(
        [SubsystemGroup(network, planners)],
        arm.limits().to(torch.float64),
        gen.solver,
        fixed,
        exchange,
        failures,
    )
    return generator, cfg.initial_posture().expand(len(elements), -1)


def judge(cfg: GenerateConfig, traj: Trajectory) -> Assessment | None:
    """The :class:`vanet.avoidance.Assessment` of a run with obstacles and a goal (else None)."""
    if not cfg.generation.obstacles:
        return None
    arm = cfg.arm.build()
    b, t, m = traj.theta.shape
    joints = arm.joint_positions(traj.theta.reshape(b * t, m)).reshape(b, t, m + 1, -1)[..., :2]
    goals = [pc.goal for pc in cfg.generation.planners if pc.goal is not None]
    if not goals:
        return None
    batch = batch_goals(cfg, arm)
    return assess(joints, traj.s, cfg.generation.obstacles, goals[-1] if batch is None else batch)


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
            "collision" if o.value == "collision" else st.value
            for o, st in zip(verdict.outcome, traj.status)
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


def generate(
    cfg: GenerateConfig,
    out: Path,
    nproc: int = 1,
    split: str = "subsystems",
    timeout: float = 30.0,
    progress: bool = True,
) -> Trajectory | None:
    """The motion of ``cfg``: in-process, or over ``nproc`` processes (or torchrun's ranks).

    Args:
        cfg: The resolved config.
        out: The run directory (a lost process's partial run goes beside it).
        nproc: Processes on this machine (:mod:`vanet.parallel`; 1: in-process).
        split: ``subsystems`` or ``goals``: what each process holds a block of.
        timeout: A process silent this long [s] ends the run.
        progress: Show a progress bar on stderr.

    Returns:
        The trajectory, or None on a torchrun rank that holds no result.
    """
    world = int(os.environ.get("WORLD_SIZE", "1"))
    if nproc <= 1 and world <= 1:
        gen, theta0 = build(cfg)
        return gen.run(theta0, progress=progress)
    from vanet import parallel

    goals = batch_goals(cfg, cfg.arm.build())
    batch = 1 if goals is None else goals.shape[0]
    partial = out.with_name(f"{out.name}.partial")  # where a lost process's run is saved
    task = (build, (cfg,), labels(cfg), batch, split, timeout, partial, progress)
    if world > 1:  # started by torchrun: this process is one rank
        return parallel.generate(*task).trajectory
    return parallel.spawn(parallel.generate, nproc, task, timeout=timeout)[0].trajectory


def run(
    cfg: GenerateConfig,
    out: Path,
    nproc: int = 1,
    split: str = "subsystems",
    timeout: float = 30.0,
    progress: bool = True,
) -> Trajectory | None:
    """:func:`generate` and write the run directory ``out`` (one writer under torchrun).

    Returns:
        The trajectory, or None on a torchrun rank other than the writer.
    """
    traj = generate(cfg, out, nproc, split, timeout, progress)
    if traj is None or int(os.environ.get("RANK", "0")) != 0:
        return None
    from vanet import tblog  # deferred: TensorBoard is slow to import

    with run_directory(out, cfg) as stage:
        write_outputs(stage, cfg, traj)
        tblog.generation(stage / "tb", traj, cfg.virtual_points(), cfg.arm.n_joints)
    return traj


__all__ = [
    "SCHEMA",
    "SECTION",
    "GenerateConfig",
    "GenerationConfig",
    "batch_goals",
    "build",
    "generate",
    "judge",
    "labels",
    "load_networks",
    "run",
    "write_outputs",
]
