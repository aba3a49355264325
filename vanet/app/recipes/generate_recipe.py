"""Generation runs (``vanet generate``): the config, its generator, and the run directory.

A run writes ``trajectory.npz`` (+ ``.json`` sidecar), ``config.yaml``, ``stick_figure.png`` (the arm
along the motion, virtual points marked, goal G; in 3-D for spatial arms), ``motion.gif`` and
``curves.png`` (V, E, λ, A against s) into ``runs/<name>/``; with a ``timing`` section also the
timed trajectory, ``joint_trajectory.json`` (a ROS ``JointTrajectory``) and ``joint_trajectory.csv``
(:mod:`vanet.app.recipes.generate_spatial`). On pose coordinates (``arm.orientation: true`` on a spatial URDF arm,
l = 6) the subsystems are a :class:`vanet.generation.pose.PoseGroup`: the flow sees the pose error.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any, ClassVar

import torch

from vanet.app.config import SceneConfig, check_scene
from vanet.app.config_sources import PathKey
from vanet.app.recipes import generate_spatial as spatial
from vanet.app.recipes.generate_spatial import TimingConfig
from vanet.app.recipes.named_network import subsystem_network
from vanet.app.run_directory import run_directory
from vanet.arms.virtual import VirtualArmSet
from vanet.errors import OptionError, ParameterError
from vanet.generation import Generator, SolverConfig, Trajectory
from vanet.generation.compose import compose
from vanet.generation.exchange import Exchange
from vanet.generation.pose import pose_distance
from vanet.generation.pose_solve import PoseRetry, Retried, retry_misses, stronger, stronger_pull
from vanet.io import save_npz
from vanet.limits import MAX_COUNT
from vanet.networks import KinematicsNetwork
from vanet.parallel.group import Rank
from vanet.planning.base_planner import POSE_DIM, Planner
from vanet.planning.field import Assessment, FieldConfig, assess, chord_clearance
from vanet.planning.obstacles import Obstacle, Obstacle3D
from vanet.planning.planners import PlannerConfig, build_planner, pose_weights
from vanet.viz import planar_plots as viz

#: The config section this command reads (``vanet info`` picks the schema by it).
SECTION = "generation"


@dataclasses.dataclass(frozen=True)
class GenerationConfig:
    """The ``generation`` section.

    Attributes:
        network: ``exact`` (the kinematics as a network: the paper's choice, Sec. III-C.2) or the
            path of a training checkpoint holding every point (relative to the config's file).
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
            Planar arms: ``circle``, ``capsule``, ``box``; spatial arms: ``sphere``,
            ``capsule3d``, ``box3d`` (base frame).
        link_radius: The links' radius [m] (one value or one per link): each link is the capsule
            of that radius around the segment between its joints.
        field: Influence distance, repulsion gain and step length of the potential field.
        solver: Integration and stopping options.
        retry: On pose coordinates: run the elements whose first motion misses (1 mm, 1°) again
            from the same θ(0) with every orientation weight and λ(0) times ``factor``, and keep
            the better answer (:func:`vanet.generation.pose_solve.retry_misses`); None (default): no retry.
    """

    PATHS: ClassVar[dict[str, PathKey]] = {"network": PathKey(words=("exact",))}

    network: str = "exact"
    planners: tuple[PlannerConfig, ...] = ()
    fixed: tuple[int, ...] = ()
    goals: tuple[tuple[float, ...], ...] = ()
    random_goals: int = 0
    seed: int = 0
    failures: dict[str, float] = dataclasses.field(default_factory=dict)
    obstacles: tuple[Obstacle | Obstacle3D, ...] = ()
    link_radius: float | tuple[float, ...] = 0.0
    field: FieldConfig = FieldConfig()
    solver: SolverConfig = SolverConfig()
    retry: PoseRetry | None = None

    def check(self) -> None:
        """Goals and random goals are exclusive; at most one batch source."""
        if self.goals and self.random_goals:
            raise ParameterError("goals: give goals or random_goals, not both")
        if not 0 <= self.random_goals <= MAX_COUNT:
            raise ParameterError(
                f"random_goals: must be in [0, {MAX_COUNT:.0e}], got {self.random_goals}"
            )
        radii = self.link_radius if isinstance(self.link_radius, tuple) else (self.link_radius,)
        if not radii or any(not (math.isfinite(r) and r >= 0) for r in radii):
            raise ParameterError(
                f"link_radius: must be finite and >= 0 [m], got {self.link_radius!r}"
            )


@dataclasses.dataclass(frozen=True)
class GenerateConfig(SceneConfig):
    """A generation run: the scene (arm, virtual end-points, θ(0)), ``generation`` and ``timing``.

    Attributes:
        generation: The subsystems' network and planners, obstacles, batch and solver.
        timing: The time law of the generated path (:class:`vanet.app.recipes.generate_spatial.TimingConfig`),
            or None: the path in s only.
    """

    generation: GenerationConfig = GenerationConfig()
    timing: TimingConfig | None = None

    def check(self) -> None:
        """The scene, one planner per point, fixed joints on the arm, θ(0) inside free limits."""
        check_scene(self)
        gen = self.generation
        if len(gen.planners) != len(self.points):
            raise ParameterError(
                f"generation.planners: one planner per point: {len(self.points)} points, "
                f"{len(gen.planners)} planners"
            )
        m = self.arm.n_joints
        for i, j in enumerate(gen.fixed):
            if not 1 <= j <= m:
                raise ParameterError(f"generation.fixed[{i}]: joint {j} is not one of 1..{m}")
        for joint, at in gen.failures.items():
            if not (joint.isdigit() and 1 <= int(joint) <= m):
                raise ParameterError(f"generation.failures: joint {joint!r} is not one of 1..{m}")
            if not at >= 0:
                raise ParameterError(f"generation.failures.{joint}: s must be >= 0, got {at}")
        theta0 = self.initial_posture()
        for j, (t, (lo, hi)) in enumerate(zip(theta0.tolist(), self.arm.joint_limits())):
            if (t in (lo, hi)) and (j + 1) not in gen.fixed:
                raise ParameterError(
                    f"theta0[{j}]: {t:g} rad is at joint {j + 1}'s limit, where ḡ' = 0 (24): "
                    "the joint could never move; start inside the limits or fix it"
                )
        lam, n = gen.solver.lambda0, len(self.points)
        if isinstance(lam, tuple) and len(lam) not in (1, n):
            want = f"one value, or one per subsystem ({n})" if n > 1 else "one value"
            raise ParameterError(f"generation.solver.lambda0: expected {want}, got {len(lam)}")
        arm = self.arm.build()
        dim = arm.task_dim
        what = " (x, y, z [m] and a rotation vector [rad])" if dim == POSE_DIM else ""
        for i, g in enumerate(gen.goals):
            if len(g) != dim:
                raise ParameterError(f"generation.goals[{i}]: expected {dim} values{what}")
        for i, pc in enumerate(gen.planners):  # pose planners: checked by spatial.check
            if dim == POSE_DIM:
                break
            if pc.goal is not None and len(pc.goal) != dim:
                raise ParameterError(f"generation.planners[{i}].goal: expected {dim} coordinates")
            if isinstance(pc.weight, tuple) and len(pc.weight) not in (1, dim):
                raise ParameterError(f"generation.planners[{i}].weight: expected 1 or {dim} values")
        spatial.check(self, arm)


#: The schema of this command's configs.
SCHEMA = GenerateConfig


def planner_weights(cfg: GenerateConfig) -> list[torch.Tensor]:
    """Each planner's W diagonal (l,) as built: zero on the coordinates it does not control."""
    arm = cfg.arm.build()
    gen = cfg.generation
    out = []
    for pc in gen.planners:
        planner = build_planner(pc, arm.task_dim, gen.obstacles, gen.field)
        out.append(torch.as_tensor(planner.weight, dtype=torch.float64).expand(arm.task_dim))
    return out


def virtual_arm_set(cfg: GenerateConfig) -> VirtualArmSet:
    """The scene's virtual-arm set counting the coordinates each point controls (weight > 0)."""
    return VirtualArmSet.from_weights(
        cfg.arm.build(), cfg.virtual_points(), torch.stack(planner_weights(cfg))
    )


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
    planners: list[Planner] = []
    for k in held:
        planner = build_planner(gen.planners[k], arm.task_dim, gen.obstacles, gen.field)
        if batch is not None and planner.has_goal:
            planner.retarget(batch)
        planners.append(planner)
    points = [cfg.virtual_points()[k] for k in held]
    network = None
    if arm.task_dim != POSE_DIM:  # pose coordinates: the arm's exact kinematics (PoseGroup)
        network = load_networks(cfg, arm)
        if subsystems is not None:
            network = network.select(list(held))
    generator = compose(
        arm,
        points,
        planners,
        network=network,
        solver=gen.solver,
        fixed=gen.fixed,
        failures={int(j): at for j, at in gen.failures.items()},
        exchange=exchange,
    )
    return generator, cfg.initial_posture().expand(len(elements), -1)


def radii(cfg: GenerateConfig) -> torch.Tensor:
    """The links' radii [m], () or (m,)."""
    return torch.tensor(cfg.generation.link_radius, dtype=torch.float64)


def pose_errors(traj: Trajectory) -> tuple[torch.Tensor, torch.Tensor]:
    """(B, n) final distance [m] and angle [rad] of pose subsystems from their targets."""
    return pose_distance(traj.points[:, -1], traj.targets[:, -1])


def judge(cfg: GenerateConfig, traj: Trajectory) -> Assessment | None:
    """The :class:`vanet.planning.field.Assessment` of a run with obstacles and a goal (else None).

    Clearances are exact along every link at every row and certified along the joint-space chord
    between consecutive rows (:func:`vanet.planning.field.chord_clearance`); on pose coordinates the
    end-effector's pose goal is reached within 1 mm and 1°.
    """
    gen = cfg.generation
    with_goal = [k for k, pc in enumerate(gen.planners) if pc.goal is not None]
    if not gen.obstacles or not with_goal:
        return None
    arm = cfg.arm.build()
    b, t, m = traj.theta.shape
    joints = arm.joint_positions(traj.theta.reshape(b * t, m)).reshape(b, t, m + 1, -1)
    reach = arm.lengths().to(torch.float64).flip(0).cumsum(0).flip(0)  # ρ_j = Σ_{k>=j} |link k|
    between = chord_clearance(traj.theta, arm.joint_positions, reach, gen.obstacles, radii(cfg))
    k = with_goal[-1]
    batch = batch_goals(cfg, arm)
    p = joints.shape[-1]
    goal_k = gen.planners[k].goal or ()  # with_goal: not None
    goal = torch.tensor(goal_k[:p]) if batch is None else batch[:, :p]
    angle = None
    if arm.task_dim == POSE_DIM and gen.planners[k].orientation is not None:
        angle = pose_errors(traj)[1][:, k]
    return assess(
        joints, traj.s, gen.obstacles, goal, radii=radii(cfg), between=between, angle=angle,
        status=traj.status,
    )  # fmt: skip


def write_outputs(out: Path, cfg: GenerateConfig, answers: Retried) -> None:
    """trajectory.npz (+ sidecar; with ``retry`` also its record), element 0's pictures, timing."""
    arm, traj = cfg.arm.build(), answers.trajectory
    arrays = {**traj.arrays(), **(answers.arrays() if cfg.generation.retry else {})}
    verdict = judge(cfg, traj)
    if verdict is not None:
        arrays["clearance"] = verdict.clearance
        arrays["link_clearance"] = verdict.link_clearance
        arrays["clearance_between"] = verdict.between
        arrays["min_clearance"] = verdict.min_clearance
        arrays["outcome"] = [o.value for o in verdict.outcome]
        arrays["status"] = [
            "collision" if o.value == "collision" else st.value
            for o, st in zip(verdict.outcome, traj.status)
        ]
    if arm.task_dim == POSE_DIM:
        arrays["position_error"], arrays["angle_error"] = pose_errors(traj)
    first = traj.element(0)
    if cfg.timing is not None:
        spatial.write_timed(out, spatial.timed(cfg.timing, arm, first.theta[0]), arrays)
    save_npz(out / "trajectory.npz", arrays, meta=cfg)
    goal_rows = torch.tensor([pc.goal is not None for pc in cfg.generation.planners])
    title = f"{cfg.name}: {first.status[0].value}"
    if len(traj.status) > 1:
        title += f" (element 0 of {len(traj.status)})"
    joints = arm.joint_positions(first.theta[0])
    if arm.frame_dim == 6:
        final = first.targets[0, -1]  # (n, l)
        turns = None
        if arm.task_dim == POSE_DIM:
            has_turn = [pc.orientation is not None for pc in cfg.generation.planners]
            turns = final[:, 3:].clone()
            turns[~torch.tensor(has_turn)] = math.nan
            turns = turns[goal_rows]
        spatial.pictures(out, joints, cfg.generation.obstacles, final[goal_rows, :3], turns, title)
    else:
        goals = first.targets[0, -1].clone()
        goals[~goal_rows] = math.nan
        circles = [(*o.center, o.radius) for o in cfg.generation.obstacles if o.type == "circle"]
        fig = viz.stick_figure(
            joints, first.points[0][..., :2], goals[:, :2], obstacles=circles, title=title
        )
        fig.savefig(out / "stick_figure.png", dpi=120, bbox_inches="tight")
        viz.animation(joints, out / "motion.gif", goals[:, :2], circles, title=title)
    series = {"V": first.V[0], "E": first.E[0], "λ": first.lam[0], "A": first.A[0]}
    fig = viz.curves(first.s[0], series, "s", log=("V", "E", "A"), title=cfg.name)
    fig.savefig(out / "curves.png", dpi=120, bbox_inches="tight")


def position_errors(cfg: GenerateConfig, traj: Trajectory) -> torch.Tensor:
    """(B, n) final distance of each point from its target position [m] (pose: the position part)."""
    if cfg.arm.build().task_dim == POSE_DIM:
        return pose_errors(traj)[0]
    return traj.error


def notes(cfg: GenerateConfig, answers: Retried, lines: int = 16) -> list[str]:
    """Beyond the summary: the backend, pose errors, the retry's record and the timing."""
    arm, traj, retry = cfg.arm.build(), answers.trajectory, cfg.generation.retry
    why = f" ({traj.backend_reason})" if traj.backend_reason else ""
    out = [f"backend: {traj.backend}{why}"]
    if arm.task_dim == POSE_DIM and judge(cfg, traj) is None:  # a verdict gives the angle too
        dist, angle = pose_errors(traj)
        names = labels(cfg)
        turned = [k for k, pc in enumerate(cfg.generation.planners) if pc.orientation is not None]
        for b in range(min(lines, dist.shape[0])):
            parts = [
                f"{names[k]} {1000 * float(dist[b, k]):.3g} mm, {math.degrees(float(angle[b, k])):.3g}°"
                for k in turned
            ]
            if parts:
                out.append(f"[{b}] from the pose goal: " + "; ".join(parts))
    out += answers.lines(retry.factor, lines) if retry else []
    if cfg.timing is not None:
        first = traj.element(0)
        out.append(
            spatial.timing_line(spatial.timed(cfg.timing, arm, first.theta[0]), cfg.timing, arm)
        )
    return out


def motions(cfg: GenerateConfig, progress: bool = True) -> Retried:
    """The in-process motion of ``cfg``, and with ``generation.retry`` the retry of its misses.

    The retry (:func:`vanet.generation.pose_solve.retry_misses`) runs the missed elements again from the
    same θ(0) with every planner's orientation weights and λ(0) times ``retry.factor``; its q is
    the largest over the required points (goal planners; hold and base are preferences).
    """
    gen = cfg.generation
    if gen.retry is None:
        solver, theta0 = build(cfg)
        return Retried.alone(solver.run(theta0, progress=progress))

    def motion(factor: float, elements: torch.Tensor | None) -> Trajectory:
        planners = tuple(
            dataclasses.replace(pc, weight=stronger(pose_weights(pc), factor))
            for pc in gen.planners
        )
        pull = gen.solver if factor == 1.0 else stronger_pull(gen.solver, factor)
        turned = dataclasses.replace(
            cfg, generation=dataclasses.replace(gen, planners=planners, solver=pull)
        )
        solver, theta0 = build(turned, goals=None if elements is None else elements.tolist())
        return solver.run(theta0, progress=progress)

    required = [
        build_planner(pc, POSE_DIM, gen.obstacles, gen.field).required for pc in gen.planners
    ]
    return retry_misses(motion, gen.retry, required)


def generate(
    cfg: GenerateConfig,
    out: Path,
    nproc: int = 1,
    split: str = "subsystems",
    timeout: float = 30.0,
    progress: bool = True,
) -> Retried | None:
    """The motion of ``cfg``: in-process (:func:`motions`), or over ``nproc`` processes (or ranks).

    Args:
        cfg: The resolved config.
        out: The run directory (a lost process's partial run goes beside it).
        nproc: Processes on this machine (:mod:`vanet.parallel`; 1: in-process).
        split: ``subsystems`` or ``goals``: what each process holds a block of.
        timeout: A process silent this long [s] ends the run.
        progress: Show a progress bar on stderr.

    Returns:
        The answers (``.trajectory``; the retry's record with ``generation.retry``), or None on
        a torchrun rank that holds no result.

    Raises:
        OptionError: ``generation.retry`` with more than one process (it runs in-process).
    """
    world = Rank.from_env().world  # torchrun's WORLD_SIZE
    if nproc <= 1 and world <= 1:
        return motions(cfg, progress)
    if cfg.generation.retry is not None:
        what = ("WORLD_SIZE", str(world)) if world > 1 else ("nproc", str(nproc))
        raise OptionError(*what, "generation.retry runs in one process (drop one of them)")
    from vanet import parallel

    goals = batch_goals(cfg, cfg.arm.build())
    batch = 1 if goals is None else goals.shape[0]
    partial = out.with_name(f"{out.name}.partial")  # where a lost process's run is saved
    task = (build, (cfg,), labels(cfg), batch, split, timeout, partial, progress)
    if world > 1:  # started by torchrun: this process is one rank
        traj = parallel.generate(*task).trajectory
    else:
        traj = parallel.spawn(parallel.generate, nproc, task, timeout=timeout)[0].trajectory
    return None if traj is None else Retried.alone(traj)


def run(
    cfg: GenerateConfig,
    out: Path,
    nproc: int = 1,
    split: str = "subsystems",
    timeout: float = 30.0,
    progress: bool = True,
) -> Retried | None:
    """:func:`generate` and write the run directory ``out`` (one writer under torchrun).

    Returns:
        The answers (``.trajectory``), or None on a torchrun rank other than the writer.
    """
    if Rank.from_env().rank != 0:  # a torchrun rank that does not write
        generate(cfg, out, nproc, split, timeout, progress)
        return None
    from vanet.viz import tb_events as tblog  # deferred: TensorBoard is slow to import

    with run_directory(out, cfg) as stage:
        answers = generate(cfg, out, nproc, split, timeout, progress)
        assert answers is not None  # rank 0 holds the whole run's trajectory
        write_outputs(stage, cfg, answers)
        points = cfg.virtual_points()
        tblog.generation(stage / "tb", answers.trajectory, points, cfg.arm.n_joints)
    return answers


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
    "motions",
    "notes",
    "planner_weights",
    "position_errors",
    "run",
    "virtual_arm_set",
    "write_outputs",
]
