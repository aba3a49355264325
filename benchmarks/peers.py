"""vanet's generation against pytorch-kinematics and the Robotics Toolbox on the same goals and starts.

For the paper's 5-link planar arm and the 7-DOF KUKA iiwa 14, B goals are the end-effector
positions of B postures drawn uniformly within the joint limits (seeded; every goal reachable),
and U further goals lie beyond the arm's reach. Every solver gets the same goals and the same
starts, once from the arm's config θ(0) (``configs/fig8a.yaml``, ``configs/iiwa14_generate.yaml``)
and once from per-goal random postures within the limits, and stops at 1 mm:

- vanet's generation mode with the exact network, one subsystem (the end-effector, Fig. 8(a)'s
  setting) and its **default** solver (``SolverConfig(tol=1 mm)``: the goal tolerance is the
  common 1 mm, nothing else changed); once more with a loosened path, labelled so;
- the floor (``benchmarks/floor.py``): the same flow, integrator and acceptance rule in a minimal
  eager torch loop, which ends at the same postures; the per-iteration cost vanet could reach;
- pytorch-kinematics ``PseudoInverseIK``, position only, in each of its joint-limit modes: the
  default (wrap by 2π, clamp, refine), clamping after every step, and none;
- roboticstoolbox-python ``ik_LM`` (C++ Levenberg-Marquardt, position mask), one search and with
  its default random restarts (``slimit = 100``), joint limits on.

Reported per solver: success (end-effector within 1 mm, by the arm's own kinematics), time per
goal (CPU time of this process and wall time, median of interleaved repeats), solutions outside
the joint limits, mean |θ − θ(0)| over the goals every solver reached, the largest joint step
max_j |Δθ_j| along the path to the solution, and on the unreachable goals how many each solver
claims to have solved. Then the issue's targets as ratios from the same run, the cost of one
Fig. 8(a) solve after warm-up and the peak memory of 10,000 goals (the cost growth with the
batch and the links: ``benchmarks/generation.py``).

    python benchmarks/peers.py                 # writes runs/benchmarks/peers.md (--out)
    python benchmarks/peers.py --quick --out /tmp/peers.md   # small batches, seconds
"""

from __future__ import annotations

import argparse
import functools
import math
import os
import platform
import resource
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytorch_kinematics as pk
import torch

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import need, write_results  # noqa: E402
from _common import parser as bench_parser  # noqa: E402
from floor import solve as floor_solve  # noqa: E402

from vanet.app.config import ArmConfig, load_config  # noqa: E402
from vanet.app.recipes.generate_recipe import GenerateConfig, build  # noqa: E402
from vanet.arms.chain import ChainArm  # noqa: E402
from vanet.arms.virtual import VirtualPoint  # noqa: E402
from vanet.generation import Generator, SolverConfig, Status  # noqa: E402
from vanet.networks.exact import ExactNetwork  # noqa: E402
from vanet.planning.fixed_targets import GoalPlanner  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
TOL = 1e-3  # [m], every solver
SEED = 2026
#: Per arm: its arm config, the config whose θ(0) is the common start, and unreachable goals'
#: distance range [m] from the centre of the reachable workspace (planar: the base, 2 m reach;
#: iiwa: the shoulder, joint 2, 0.95 m reach).
ARMS = {
    "planar5": ("configs/arms/planar5.yaml", "configs/fig8a.yaml", (0.0, 0.0), (2.2, 3.0)),
    "iiwa14": (
        "configs/arms/iiwa14.yaml",
        "configs/iiwa14_generate.yaml",
        (0.0, 0.0, 0.36),
        (1.2, 1.6),
    ),
}
VANET = "vanet (defaults: eager, stop rest)"
COMPILED = "vanet (compiled, stop rest)"
EARLY = "vanet (eager, stop goal: the floor's rule)"
EQUILIBRIUM = "vanet equilibrium mode (eager, stop rest)"
EQUILIBRIUM_COMPILED = "vanet equilibrium mode (compiled, stop rest)"
FLOOR = "floor (same flow, minimal eager, stops at the goal)"
LOOSE = "vanet (loosened: λ(0) = 100, atol = rtol = 1e-2, eager)"
MINK = "mink solve_ik loop (daqp QP, one goal at a time)"
#: Every solver config of vanet, by label (the common 1 mm goal tolerance).
VANET_SOLVERS = {
    VANET: SolverConfig(tol=TOL, backend="eager"),
    COMPILED: SolverConfig(tol=TOL, backend="compiled"),
    EARLY: SolverConfig(tol=TOL, backend="eager", stop="goal"),
    EQUILIBRIUM: SolverConfig(tol=TOL, backend="eager", mode="equilibrium"),
    EQUILIBRIUM_COMPILED: SolverConfig(tol=TOL, backend="compiled", mode="equilibrium"),
    LOOSE: SolverConfig(tol=TOL, lambda0=100.0, atol=1e-2, rtol=1e-2, backend="eager"),
}
#: Where the end-effector sits on the last link of each arm's URDF (mink's site) [m].
TIPS = {"planar5": ("link5", (0.4, 0.0, 0.0)), "iiwa14": ("link7", (0.0, 0.0, 0.045))}
#: mink's loop: full steps (dt = 1 s of its velocity), at most this many.
MINK_ITERATIONS = 200
PK_MODES = {  # label: (enforce_joint_limits, clamp_to_limits)
    "PK PseudoInverseIK (default: wrap, clamp, refine)": (True, False),
    "PK PseudoInverseIK (clamp every step)": (False, True),
    "PK PseudoInverseIK (no limit handling)": (False, False),
}
RTB_MODES = {"RTB ik_LM C++ (one search)": 1, "RTB ik_LM C++ (restarts, slimit 100)": 100}


class Outcome(NamedTuple):
    """One solver on one batch of goals.

    Attributes:
        theta: (B, m) returned postures [rad].
        claimed: (B,) the solver's own success flag.
        jump: (B,) largest max_j |Δθ_j| along the path [rad] (RTB: |θ − θ(0)|∞, no path).
        cpu: CPU time of this process [s].
        wall: Wall time [s].
        iterations: Loop passes or iterations of the slowest element (RTB: the most in a goal).
        statuses: vanet's status per goal (others: empty).
    """

    theta: torch.Tensor
    claimed: torch.Tensor
    jump: torch.Tensor
    cpu: float
    wall: float
    iterations: int
    statuses: tuple[str, ...] = ()


class Setup(NamedTuple):
    """An arm with everything the solvers need."""

    name: str
    arm: object  # vanet's model (PlanarArm or ChainArm)
    chain: ChainArm | None  # the same chain through pytorch-kinematics
    robot: object | None  # roboticstoolbox ETS of the same URDF
    theta0: torch.Tensor  # (m,) the config's start
    limits: torch.Tensor  # (m, 2)
    end: VirtualPoint


def clock(fn: Callable[[], tuple]) -> tuple[tuple, float, float]:
    """(result, CPU seconds, wall seconds) of ``fn()``."""
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def largest_jump(path: torch.Tensor) -> torch.Tensor:
    """(B, T, m) iterates -> (B,) largest joint change between consecutive ones [rad]."""
    if path.shape[1] < 2:
        return torch.zeros(path.shape[0], dtype=path.dtype)
    return path.diff(dim=1).abs().amax(dim=(1, 2))


def ragged_jump(traj) -> torch.Tensor:
    """(B,) largest joint change between consecutive rows of each element [rad], from the ragged
    rows (no padded (B, T, m) view: it would cost B T m numbers for one element's long run)."""
    theta, counts = traj.data["theta"], traj.counts
    owner = torch.repeat_interleave(torch.arange(len(counts)), counts)
    step = theta.diff(dim=0).abs().amax(-1)
    step = torch.where(owner[1:] == owner[:-1], step, 0.0)  # not across two elements
    out = torch.zeros(len(counts), dtype=theta.dtype)
    return out.scatter_reduce(0, owner[1:], step, "amax")


def vanet_solve(s: Setup, goals, starts, solver: SolverConfig) -> Outcome:
    """vanet's generation mode: the end-effector's subsystem on the exact network."""
    planner = GoalPlanner(goals, schedule="inverse-distance")
    gen = Generator.from_network(ExactNetwork(s.arm, [s.end]), [planner], s.limits, solver)
    traj, cpu, wall = clock(lambda: gen.run(starts))
    claimed = torch.tensor([st is Status.CONVERGED for st in traj.status])
    statuses = tuple(st.value for st in traj.status)
    theta = traj.final("theta")
    return Outcome(theta, claimed, ragged_jump(traj), cpu, wall, -1, statuses)


def floor_run(s: Setup, goals, starts, solver: SolverConfig) -> Outcome:
    """The floor of ``benchmarks/floor.py`` on the same problem."""
    net = ExactNetwork(s.arm, [s.end])
    res, cpu, wall = clock(lambda: floor_solve(net, goals, starts, s.limits, solver))
    claimed = res.status == list(Status).index(Status.CONVERGED)
    return Outcome(res.theta, claimed, res.largest_step(), cpu, wall, res.iterations)


class _Recorder:
    """Wraps the peer's FK-and-Jacobian call to keep every iterate it is evaluated at."""

    def __init__(self, fn):
        self.fn, self.calls = fn, []

    def __call__(self, q, *args):
        self.calls.append(q.detach().clone())
        return self.fn(q, *args)


def pk_solve(s: Setup, goals, starts, enforce: bool, clamp: bool, record: bool = False) -> Outcome:
    """``PseudoInverseIK``, position only, one try per goal from its start.

    With ``record`` (an untimed run) every iterate is kept and the path to each solution rebuilt:
    the iterations up to the first within tolerance (the peer keeps that one), then, with
    ``enforce``, the wrapped-and-clamped start and the clamped refinement iterations.
    """
    goals3 = goals if goals.shape[-1] == 3 else torch.nn.functional.pad(goals, (0, 1))
    b = goals.shape[0]
    ik = pk.PseudoInverseIK(
        s.chain.chain,
        pos_tolerance=TOL,
        rot_tolerance=math.inf,
        retry_configs=starts[:1],
        joint_limits=s.limits,
        orientation_weight=0.0,
        enforce_joint_limits=enforce,
        clamp_to_limits=clamp,
    )
    ik.initial_config = starts.reshape(b, 1, -1)  # one retry per goal: its own start
    recorder = _Recorder(ik._jacobian_fn) if record else None
    if recorder is not None:
        ik._jacobian_fn = recorder
    target = pk.Transform3d(pos=goals3, dtype=torch.float64)
    sol, cpu, wall = clock(lambda: ik.solve(target))
    theta = sol.solutions[:, 0]
    jump = torch.full((b,), math.nan)
    if recorder is not None:
        calls = torch.stack(recorder.calls, dim=1)  # (B, calls, m)
        main = calls[:, : sol.iterations + 1]
        err = torch.stack(
            [
                (s.arm.points(main[:, k], [s.end])[:, 0] - goals).norm(dim=-1)
                for k in range(main.shape[1])
            ],
            dim=1,
        )
        hit = err <= TOL
        first = torch.where(hit.any(1), hit.float().argmax(1), main.shape[1] - 1)
        jumps = []
        for k in range(b):
            path = [main[k, : int(first[k]) + 1]]
            if enforce:
                path.append(calls[k, sol.iterations + 1 :])
            jumps.append(largest_jump(torch.cat(path)[None])[0])
        jump = torch.stack(jumps)
    return Outcome(theta, sol.converged_any.clone(), jump, cpu, wall, sol.iterations)


def rtb_robot(urdf: Path):
    """The URDF as a roboticstoolbox ETS (its C++ ``ik_LM``)."""
    import roboticstoolbox as rtb
    from roboticstoolbox.models.URDF.URDFRobot import URDF_file

    links, name, _ = URDF_file(str(urdf.resolve()))
    return rtb.Robot(links, name=name).ets()


def rtb_solve(s: Setup, goals, starts, searches: int) -> Outcome:
    """``ik_LM`` per goal from its start; E = ½|e|² <= ½ (1 mm)² is its stopping residual."""
    dim = goals.shape[-1]
    mask = np.array([1.0] * dim + [0.0] * (6 - dim))
    poses = np.tile(np.eye(4), (goals.shape[0], 1, 1))
    poses[:, :dim, 3] = goals.numpy()
    q0 = starts.numpy()
    tol = 0.5 * TOL**2

    def run():
        return [
            s.robot.ik_LM(t, q0=q, slimit=searches, tol=tol, mask=mask, joint_limits=True)
            for t, q in zip(poses, q0)
        ]

    sols, cpu, wall = clock(run)
    theta = torch.tensor(np.stack([sol.q for sol in sols]))
    claimed = torch.tensor([bool(sol.success) for sol in sols])
    iterations = max(int(sol.iterations) for sol in sols)
    return Outcome(theta, claimed, (theta - starts).abs().amax(-1), cpu, wall, iterations)


@functools.cache
def mink_model(name: str):
    """The arm's URDF in MuJoCo with a site at its end-effector (mink's frame)."""
    import mujoco

    arm_cfg = load_config(ROOT / ARMS[name][0], ArmConfig)
    spec = mujoco.MjSpec.from_file(str(ROOT / "vanet" / "assets" / Path(arm_cfg.urdf).name))
    body, pos = TIPS[name]
    spec.body(body).add_site(name="tip", pos=list(pos))
    return spec.compile()


def mink_solve(s: Setup, goals, starts) -> Outcome:
    """mink's differential IK, one goal at a time: a position ``FrameTask`` on the tip's site and
    the joint limits (``ConfigurationLimit``), one QP (daqp) per step of dt = 1, from the start
    until the tip is within 1 mm (at most :data:`MINK_ITERATIONS` steps, or until daqp finds the
    QP infeasible: the goal's answer is where the loop stands)."""
    import mink

    model = mink_model(s.name)
    config = mink.Configuration(model)
    task = mink.FrameTask("tip", "site", position_cost=1.0, orientation_cost=0.0)
    limits = [mink.ConfigurationLimit(model)]
    goal3 = goals if goals.shape[-1] == 3 else torch.nn.functional.pad(goals, (0, 1))
    targets = goal3.numpy()
    q0 = starts.numpy()

    def run():
        out, its, jumps, ok = [], 0, [], []
        for target, q in zip(targets, q0):
            config.update(q)
            task.set_target(mink.SE3.from_translation(target))
            last, jump = q, 0.0
            for k in range(MINK_ITERATIONS + 1):
                reached = np.linalg.norm(config.data.site("tip").xpos - target) <= TOL
                if reached or k == MINK_ITERATIONS:
                    break
                try:
                    vel = mink.solve_ik(config, [task], 1.0, "daqp", limits=limits)
                except mink.exceptions.NoSolutionFound:  # an infeasible QP ends mink's answer
                    break
                config.integrate_inplace(vel, 1.0)
                jump = max(jump, float(np.abs(config.q - last).max()))
                last = config.q.copy()
            out.append(config.q.copy())
            its, ok = max(its, k), [*ok, reached]
            jumps.append(jump)
        return np.stack(out), its, jumps, ok

    (theta, its, jumps, ok), cpu, wall = clock(run)
    return Outcome(torch.tensor(theta), torch.tensor(ok), torch.tensor(jumps), cpu, wall, its)


@functools.cache
def setup(name: str) -> Setup:
    """Arm ``name`` for every solver (built once)."""
    arm_path, start_path = ARMS[name][:2]
    arm_cfg = load_config(ROOT / arm_path, ArmConfig)
    arm = arm_cfg.build()
    links = [lk.to_link() for lk in arm_cfg.links]
    chain = arm if isinstance(arm, ChainArm) else ChainArm.from_urdf(arm_cfg.urdf, links=links)
    urdf = ROOT / "vanet" / "assets" / Path(arm_cfg.urdf).name
    theta0 = load_config(ROOT / start_path, GenerateConfig).initial_posture()
    return Setup(
        name, arm, chain, rtb_robot(urdf), theta0, arm.limits(), VirtualPoint(arm.n_joints)
    )


def uniform_postures(s: Setup, b: int, seed: int) -> torch.Tensor:
    gen = torch.Generator().manual_seed(seed)
    draw = torch.rand(b, s.arm.n_joints, generator=gen, dtype=torch.float64)
    return s.limits[:, 0] + draw * (s.limits[:, 1] - s.limits[:, 0])


def reachable_goals(s: Setup, b: int, seed: int = SEED) -> torch.Tensor:
    """End-effector positions of b postures uniform within the limits, (b, l)."""
    return s.arm.points(uniform_postures(s, b, seed), [s.end])[:, 0]


def unreachable_goals(s: Setup, u: int) -> torch.Tensor:
    """u goals at random directions, beyond the reach (ARMS' distance range), (u, l)."""
    centre, (near, far) = torch.tensor(ARMS[s.name][2], dtype=torch.float64), ARMS[s.name][3]
    gen = torch.Generator().manual_seed(SEED - 1)
    direction = torch.randn(u, len(centre), generator=gen, dtype=torch.float64)
    direction = direction / direction.norm(dim=-1, keepdim=True)
    radius = near + (far - near) * torch.rand(u, 1, generator=gen, dtype=torch.float64)
    return centre + radius * direction


def solvers(s: Setup, goals, starts) -> dict[str, Callable[[], Outcome]]:
    """Every solver on one problem, as thunks (same goals and starts)."""
    out: dict[str, Callable[[], Outcome]] = {
        label: lambda o=opt: vanet_solve(s, goals, starts, o)
        for label, opt in VANET_SOLVERS.items()
    }
    out[FLOOR] = lambda: floor_run(s, goals, starts, SolverConfig(tol=TOL))
    out[MINK] = lambda: mink_solve(s, goals, starts)
    for label, (enforce, clamp) in PK_MODES.items():
        out[label] = lambda e=enforce, c=clamp: pk_solve(s, goals, starts, e, c)
    for label, searches in RTB_MODES.items():
        out[label] = lambda n=searches: rtb_solve(s, goals, starts, n)
    return out


def compare(s: Setup, goals, starts, repeats: int) -> dict[str, dict]:
    """Every solver on the goals, interleaved ``repeats`` times; one row of numbers each."""
    thunks = solvers(s, goals, starts)
    runs: dict[str, list[Outcome]] = {k: [] for k in thunks}
    for _ in range(repeats):
        for label, fn in thunks.items():
            print(f"  {s.name} B={len(goals)}: {label}", file=sys.stderr, flush=True)
            runs[label].append(fn())
    outcomes = {k: v[-1] for k, v in runs.items()}
    for label, (enforce, clamp) in PK_MODES.items():  # the peer's path, from an untimed run
        jump = pk_solve(s, goals, starts, enforce, clamp, record=True).jump
        outcomes[label] = outcomes[label]._replace(jump=jump)
    reached = {
        k: (s.arm.points(o.theta, [s.end])[:, 0] - goals).norm(dim=-1) <= TOL
        for k, o in outcomes.items()
    }
    common = torch.stack(list(reached.values())).all(0)
    rows = {}
    for label, o in outcomes.items():
        outside = ((o.theta < s.limits[:, 0]) | (o.theta > s.limits[:, 1])).any(-1)
        disp = (o.theta - starts).norm(dim=-1)
        rows[label] = {
            "success": float(reached[label].double().mean()),
            "claimed": float(o.claimed.double().mean()),
            "cpu": statistics.median(r.cpu for r in runs[label]) / len(goals),
            "wall": statistics.median(r.wall for r in runs[label]) / len(goals),
            "iterations": o.iterations,
            "outside": int(outside.sum()),
            "displacement": float(disp[common].mean()) if common.any() else math.nan,
            "jump": float(o.jump.max()),
            "theta": o.theta,
        }
    return rows


def compare_table(rows: dict[str, dict]) -> list[str]:
    lines = [
        "| solver | within 1 mm | claims | CPU ms/goal | wall ms/goal | iterations | outside "
        "limits | mean \\|θ − θ(0)\\| [rad] | largest joint step [rad] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, r in rows.items():
        it = "–" if r["iterations"] < 0 else str(r["iterations"])
        lines.append(
            f"| {label} | {100 * r['success']:.1f}% | {100 * r['claimed']:.1f}% | "
            f"{1000 * r['cpu']:.3f} | {1000 * r['wall']:.3f} | {it} | {r['outside']} | "
            f"{r['displacement']:.3f} | {r['jump']:.3f} |"
        )
    return lines


def unreachable(s: Setup, u: int) -> list[str]:
    """Goals beyond reach from θ(0): how many each solver claims, and what vanet says."""
    goals = unreachable_goals(s, u)
    starts = s.theta0.expand(u, -1)
    lines = [
        "| solver | claims success | actually within 1 mm | CPU ms/goal | vanet's statuses |",
        "|---|---:|---:|---:|---|",
    ]
    for label, fn in solvers(s, goals, starts).items():
        if label == LOOSE:
            continue
        o = fn()
        within = (s.arm.points(o.theta, [s.end])[:, 0] - goals).norm(dim=-1) <= TOL
        st = o.statuses
        words = ", ".join(f"{k} {st.count(k)}" for k in sorted(set(st))) if st else "–"
        lines.append(
            f"| {label} | {int(o.claimed.sum())}/{u} | {int(within.sum())}/{u} | "
            f"{1000 * o.cpu / u:.3f} | {words} |"
        )
    return lines


#: One Fig. 8(a) solve: configs/fig8a.yaml with these overrides, by label.
ONE_SOLVE = {
    "vanet path, stop rest (fig8a as configured), eager": ["generation.solver.backend=eager"],
    "vanet path, stop rest, compiled": ["generation.solver.backend=compiled"],
    "vanet path, stop goal, eager": [
        "generation.solver.backend=eager", "generation.solver.stop=goal"
    ],
    "vanet path, stop goal, compiled": [
        "generation.solver.backend=compiled", "generation.solver.stop=goal"
    ],
    "vanet equilibrium, stop rest, eager": [
        "generation.solver.backend=eager", "generation.solver.mode=equilibrium"
    ],
    "vanet equilibrium, stop rest, compiled": [
        "generation.solver.backend=compiled", "generation.solver.mode=equilibrium"
    ],
    "vanet equilibrium, stop goal, compiled": [
        "generation.solver.backend=compiled", "generation.solver.mode=equilibrium",
        "generation.solver.stop=goal",
    ],
}  # fmt: skip


def one_solve(repeats: int) -> tuple[list[str], dict[str, float]]:
    """Fig. 8(a) (one goal, B = 1) after a warm-up: median CPU [ms] and steps per solver."""
    s = setup("planar5")
    cfg = load_config(ROOT / "configs" / "fig8a.yaml", GenerateConfig)
    goal = torch.tensor([cfg.generation.planners[0].goal], dtype=torch.float64)
    theta0 = cfg.initial_posture()[None]
    steps: dict[str, str] = {}

    def vanet(overrides):
        gen, start = build(load_config(ROOT / "configs" / "fig8a.yaml", GenerateConfig, overrides))
        return lambda: clock(lambda: gen.run(start))

    thunks = {label: vanet(ov) for label, ov in ONE_SOLVE.items()}
    thunks["floor (same solver, stops at the goal)"] = lambda: clock(
        lambda: floor_solve(
            ExactNetwork(s.arm, [s.end]), goal, theta0, s.limits, cfg.generation.solver
        )
    )
    peers = {
        "PK PseudoInverseIK (default)": lambda: pk_solve(s, goal, theta0, True, False),
        "RTB ik_LM C++ (one search)": lambda: rtb_solve(s, goal, theta0, 1),
        MINK: lambda: mink_solve(s, goal, theta0),
    }
    for label, fn in thunks.items():
        traj = fn()[0]  # warm-up (compiles or loads a kernel)
        steps[label] = str(int(traj.steps[0])) if hasattr(traj, "steps") else "–"
    for label, fn in peers.items():
        steps[label] = str(fn().iterations)
    times: dict[str, list[float]] = {k: [] for k in (*thunks, *peers)}
    for _ in range(repeats):
        for label, fn in thunks.items():
            times[label].append(fn()[1])
        for label, fn in peers.items():
            times[label].append(fn().cpu)
    med = {k: 1000 * statistics.median(v) for k, v in times.items()}
    lines = ["| solver | CPU ms (median) | steps / iterations |", "|---|---:|---:|"]
    lines += [f"| {k} | {v:.3f} | {steps[k]} |" for k, v in med.items()]
    return lines, med


def memory_child(b: int) -> None:
    """In a fresh process: resident memory before vanet solves b planar goals and its peak [MB]."""
    torch.set_num_threads(1)
    arm = load_config(ROOT / ARMS["planar5"][0], ArmConfig).build()
    theta0 = load_config(ROOT / ARMS["planar5"][1], GenerateConfig).initial_posture()
    s = Setup("planar5", arm, None, None, theta0, arm.limits(), VirtualPoint(arm.n_joints))
    goals = reachable_goals(s, b)
    # Reset the peak (VmHWM) to the resident memory now, so that the peak is the run's, not the
    # imports' (Linux: writing 5 to clear_refs; where that fails, the lifetime peak is kept).
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        pass
    before = _status_mb("VmRSS")
    vanet_solve(s, goals, theta0.expand(b, -1), SolverConfig(tol=TOL))
    peak = max(_status_mb("VmHWM"), before)
    print(f"{before:.0f} {peak:.0f}")


def _status_mb(key: str) -> float:
    """A memory figure of /proc/self/status [MB] (the lifetime peak where there is none)."""
    try:
        with open("/proc/self/status") as status:
            return float(next(ln for ln in status if ln.startswith(key)).split()[1]) / 1024
    except (OSError, StopIteration):
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def memory(b: int) -> tuple[float, float]:
    """(resident memory before the run, peak) [MB] of a fresh process solving b goals."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OMP_NUM_THREADS": "1"}
    out = subprocess.run(
        [sys.executable, __file__, "--memory-child", str(b)],
        capture_output=True,
        text=True,
        check=True,
        env=env,
    )
    before, after = (float(v) for v in out.stdout.split()[-2:])
    return before, after


def agreement(rows: dict[str, dict]) -> float:
    """Largest |θ_vanet − θ_floor| over the goals [rad] with the floor's stop rule (the same flow)."""
    return float((rows[EARLY]["theta"] - rows[FLOOR]["theta"]).abs().max())


def targets(results, one: dict[str, float], mem: tuple[float, float], n_mem: int) -> list[str]:
    """The issue's targets (27; 14's kept), each as measured in this run (eager beside)."""
    pk_default = next(iter(PK_MODES))
    rtb_one = next(iter(RTB_MODES))
    lines = ["| target | measured (compiled) | eager | met |", "|---|---|---|---|"]

    def row(what, value, eager, met):
        lines.append(f"| {what} | {value} | {eager} | {'yes' if met else 'no'} |")

    for name, limit in (("planar5", 0.5), ("iiwa14", 0.3)):
        r = results[(name, "config θ(0)")]
        pk_, rtb = r[pk_default]["cpu"], r[rtb_one]["cpu"]
        c, e = r[COMPILED]["cpu"] / pk_, r[VANET]["cpu"] / pk_
        row(f"{name}, {len(r[VANET]['theta'])} goals: path mode ≤ {limit:g}× PK's time", f"{c:.2f}×",
            f"{e:.2f}×", c <= limit)  # fmt: skip
        c = r[EQUILIBRIUM_COMPILED]["cpu"] / rtb
        e = r[EQUILIBRIUM]["cpu"] / rtb
        row(f"{name}: equilibrium mode within 2× of RTB ik_LM (one search)", f"{c:.2f}×",
            f"{e:.2f}×", c <= 2)  # fmt: skip
        v = r[COMPILED]
        row(f"{name}: ≥ 99.5 % within 1 mm (path mode)", f"{100 * v['success']:.1f}%",
            f"{100 * r[VANET]['success']:.1f}%", v["success"] >= 0.995)  # fmt: skip
        row(f"{name}: 0 limit violations", str(v["outside"]), str(r[VANET]["outside"]),
            v["outside"] == 0)  # fmt: skip
    path, eq = one["vanet path, stop rest, compiled"], one["vanet equilibrium, stop rest, compiled"]
    path_e = one["vanet path, stop rest (fig8a as configured), eager"]
    eq_e = one["vanet equilibrium, stop rest, eager"]
    row(
        "one Fig. 8(a) solve, path mode ≤ 0.5 ms", f"{path:.3f} ms", f"{path_e:.1f} ms", path <= 0.5
    )
    ratio = path / one[MINK]
    row("one Fig. 8(a) solve, path mode ≤ 1.5× mink's loop", f"{ratio:.2f}×",
        f"{path_e / one[MINK]:.0f}×", ratio <= 1.5)  # fmt: skip
    row(
        "one Fig. 8(a) solve, equilibrium mode ≤ 0.2 ms",
        f"{eq:.3f} ms",
        f"{eq_e:.1f} ms",
        eq <= 0.2,
    )
    grown = mem[1] - mem[0]
    row(
        f"{n_mem:,} goals in < 500 MB (peak resident memory less the {mem[0]:.0f} MB the "
        "process held before the run; eager)",
        "–",
        f"{grown:.0f} MB",
        grown < 500,
    )
    return lines


def warm() -> None:
    """Compile (or load) the kernels the measurements use, before any is timed."""
    for name in ARMS:
        s = setup(name)
        goals = reachable_goals(s, 2)
        for opt in VANET_SOLVERS.values():
            if opt.backend == "compiled":
                vanet_solve(s, goals, s.theta0.expand(2, -1), opt)


def main(argv: list[str] | None = None) -> int:
    """Measure and write the results to ``--out`` (``--quick``: small batches)."""
    parser = bench_parser("peers", __doc__, extra="bench")
    parser.add_argument("--quick", action="store_true", help="small batches (seconds)")
    parser.add_argument("--memory-child", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    need("roboticstoolbox", "bench", "peers")
    torch.set_num_threads(1)
    if args.memory_child:
        memory_child(args.memory_child)
        return 0
    quick = args.quick
    b, u, repeats = (8, 2, 1) if quick else (1024, 64, 3)
    warm()
    loads = [os.getloadavg()[0]]
    results, sections = {}, []
    for name in ARMS:
        s = setup(name)
        random_starts = uniform_postures(s, b, SEED + 7)
        for start, starts in (("config θ(0)", s.theta0.expand(b, -1)), ("random", random_starts)):
            rows = compare(s, reachable_goals(s, b), starts, repeats)
            results[(name, start)] = rows
            sections += [
                f"### {name}, B = {b}, start: {start}",
                "",
                *compare_table(rows),
                "",
                f"vanet and the floor end {agreement(rows):.1e} rad apart (the same flow).",
                "",
            ]
            loads.append(os.getloadavg()[0])
        sections += [f"### {name}: {u} goals beyond reach, from θ(0)", "", *unreachable(s, u), ""]
    one_lines, fig8a = one_solve(1 if quick else 20)
    n_mem = 50 if quick else 10_000
    mem = memory(n_mem)
    loads.append(os.getloadavg()[0])
    head = [
        "# vanet generation vs pytorch-kinematics and the Robotics Toolbox",
        "",
        f"`python benchmarks/peers.py{' --quick' if quick else ''}` on "
        f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores shared with other "
        f"work (load average {min(loads):.1f}-{max(loads):.1f}), torch {torch.__version__}, one "
        "thread, float64. Times are CPU time of this process per goal (the steadier measure on "
        f"a shared machine; wall time beside it), the median of {repeats} interleaved runs "
        "(reachable goals; goals beyond reach: one run; one goal: the "
        f"median of {1 if quick else 20} after a warm-up). "
        f"Goals: end-effector positions of postures uniform within the limits (seed {SEED}); "
        "tolerance 1 mm for every solver; starts: the config's θ(0) "
        f"(planar5 {ARMS['planar5'][1]}, iiwa14 {ARMS['iiwa14'][1]}) or per-goal postures "
        "uniform within the limits, the same for every solver. 'within 1 mm': by vanet's own "
        "kinematics; 'claims': the solver's own success flag. Iterations: of the slowest "
        "goal (vanet's loop passes equal the floor's; PK: damped least-squares steps; RTB: "
        "LM iterations over all searches). Largest joint step: along the returned path (RTB "
        "returns no path: |θ − θ(0)|∞); PK's default mode wraps revolute joints by 2π after "
        "solving, the same kinematics but a 6.283 rad step of the joints.",
        "",
        "## Targets (issues 27 and 14), from this run",
        "",
        *targets(results, fig8a, mem, n_mem),
        "",
        "## Reachable goals",
        "",
    ]
    tail = [
        "## One goal: Fig. 8(a) after warm-up",
        "",
        *one_lines,
        "",
        "vanet's cost growth with the batch (1 … 16,384) and with the links (5 … 50): "
        "`benchmarks/results/generation.md` (`python benchmarks/generation.py --growth`).",
        "",
    ]
    print("\n".join(head + sections + tail))
    write_results("peers", head + sections + tail, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
