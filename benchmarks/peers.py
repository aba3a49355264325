"""vanet's generation against pytorch-kinematics' ``PseudoInverseIK`` on the same reachable goals.

For each arm (the paper's 5-link planar arm, the 7-DOF KUKA iiwa 14) and batch size B = 1, 64,
1024, the goals are the end-effector positions of B postures drawn uniformly within the joint
limits (seeded), so every goal is reachable. Both solvers start from the same posture θ(0) and
stop at the same position tolerance (1 mm). vanet runs its generation mode with the exact network
and no virtual arm (the paper's Fig. 8(a) setting), with the solver's defaults, with λ(0) = 100, and
with λ(0) = 100 and looser path tolerances; the peer runs with its defaults, position only (orientation weight 0), once with its joint-limit
enforcement (wrap by 2π, clamp, refine; the default) and once without.

Measured per solver: success (final end-effector error <= 1 mm, by the arm's own kinematics),
wall time of the solve, solutions outside the joint limits, joint displacement |θ − θ(0)| [rad]
(mean over the goals every solver reached), and the largest joint jump max_j |Δθ_j| [rad] between
consecutive iterates of the path to the returned solution.

    python benchmarks/peers.py            # writes benchmarks/results/peers.md
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import NamedTuple

import pytorch_kinematics as pk
import torch

from vanet.arms.chain import ChainArm
from vanet.config import ArmConfig, load_config
from vanet.generation import Generator, SolverConfig
from vanet.networks.exact import ExactNetwork
from vanet.planning import GoalPlanner
from vanet.virtual import VirtualPoint

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "benchmarks" / "results" / "peers.md"
TOL = 1e-3  # [m], both solvers
BATCHES = (1, 64, 1024)
SEED = 2026
#: Arm config and the common start posture θ(0) [rad] (inside the limits, away from singularities).
ARMS = {
    "planar5": ("configs/arms/planar5.yaml", (0.6, 0.5, 0.4, 0.3, 0.2)),
    "iiwa14": ("configs/arms/iiwa14.yaml", (0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0)),
}
#: vanet's solver: the generation mode's defaults, with a larger initial multiplier λ(0), and with
#: that and 10x looser local-error tolerances of the path (fewer, larger steps).
SOLVERS = {
    "vanet generation (λ(0) = 10, default)": SolverConfig(tol=TOL),
    "vanet generation (λ(0) = 100)": SolverConfig(tol=TOL, lambda0=100.0),
    "vanet generation (λ(0) = 100, atol = rtol = 1e-2)": SolverConfig(
        tol=TOL, lambda0=100.0, atol=1e-2, rtol=1e-2
    ),
}


class Outcome(NamedTuple):
    """One solver on one batch of goals.

    Attributes:
        theta: (B, m) returned postures [rad].
        path_jump: (B,) largest max_j |Δθ_j| between consecutive iterates [rad].
        seconds: Wall time of the solve [s].
        cpu: CPU time of this process during the solve [s] (less sensitive to a shared machine).
        iterations: Iterations (vanet: accepted steps) of the batch's slowest element.
    """

    theta: torch.Tensor
    path_jump: torch.Tensor
    seconds: float
    cpu: float
    iterations: int


def largest_jump(path: torch.Tensor) -> torch.Tensor:
    """(B, T, m) iterates -> (B,) largest joint change between consecutive ones [rad]."""
    if path.shape[1] < 2:
        return torch.zeros(path.shape[0], dtype=path.dtype)
    return path.diff(dim=1).abs().amax(dim=(1, 2))


def timed(solve: Callable[[], Outcome], repeats: int) -> Outcome:
    """The outcome of ``solve`` with the least CPU time of ``repeats`` runs."""
    runs = [solve() for _ in range(repeats)]
    return min(runs, key=lambda o: o.cpu)


def vanet_solve(arm, goals: torch.Tensor, theta0: torch.Tensor, solver: SolverConfig) -> Outcome:
    """vanet's generation mode: one subsystem (the end-effector), the exact network."""
    end = VirtualPoint(arm.n_joints)
    planner = GoalPlanner(goals, schedule="inverse-distance")
    gen = Generator.from_network(ExactNetwork(arm, [end]), [planner], arm.limits(), solver)
    start = theta0.expand(goals.shape[0], -1)
    t, c = time.perf_counter(), time.process_time()
    traj = gen.run(start)
    seconds, cpu = time.perf_counter() - t, time.process_time() - c
    steps = int(traj.steps.max())
    return Outcome(traj.theta[:, -1], largest_jump(traj.theta), seconds, cpu, steps)


class _Recorder:
    """Wraps the peer's FK-and-Jacobian call to record every iterate it is evaluated at."""

    def __init__(self, fn):
        self.fn, self.calls = fn, []

    def __call__(self, q, *args):
        self.calls.append(q.detach().clone())
        return self.fn(q, *args)


def peer_solve(
    arm: ChainArm, goals: torch.Tensor, theta0: torch.Tensor, enforce: bool, record: bool
) -> Outcome:
    """``PseudoInverseIK`` from θ(0), position only, at the same tolerance.

    With ``record``, every iterate is kept (in a run that is not the timed one) and the path to
    each returned solution is rebuilt: the main iterations up to the first one within tolerance
    (the peer keeps that one), then, with ``enforce``, the wrapped-and-clamped start and the
    clamped refinement iterations.
    """
    chain = arm.chain
    goals3 = goals if goals.shape[-1] == 3 else torch.nn.functional.pad(goals, (0, 1))
    ik = pk.PseudoInverseIK(
        chain,
        pos_tolerance=TOL,
        rot_tolerance=math.inf,
        retry_configs=theta0[None],
        joint_limits=arm.limits(),
        orientation_weight=0.0,
        enforce_joint_limits=enforce,
    )
    recorder = _Recorder(ik._jacobian_fn) if record else None
    if recorder is not None:
        ik._jacobian_fn = recorder
    target = pk.Transform3d(pos=goals3, dtype=torch.float64)
    t, c = time.perf_counter(), time.process_time()
    sol = ik.solve(target)
    seconds, cpu = time.perf_counter() - t, time.process_time() - c
    theta = sol.solutions[:, 0]
    if recorder is None:
        nan = torch.full((goals.shape[0],), math.nan)
        return Outcome(theta, nan, seconds, cpu, sol.iterations)
    calls = torch.stack(recorder.calls, dim=1)  # (B, calls, m)
    main = calls[:, : sol.iterations + 1]
    end = VirtualPoint(arm.n_joints)
    err = torch.stack(
        [(arm.points(main[:, k], [end])[:, 0] - goals).norm(dim=-1) for k in range(main.shape[1])],
        dim=1,
    )  # (B, iterates)
    hit = err <= TOL
    first = torch.where(hit.any(1), hit.float().argmax(1), main.shape[1] - 1)
    jumps = []
    for b in range(goals.shape[0]):
        path = [main[b, : int(first[b]) + 1]]
        if enforce:
            path.append(calls[b, sol.iterations + 1 :])
        jumps.append(largest_jump(torch.cat(path)[None])[0])
    return Outcome(theta, torch.stack(jumps), seconds, cpu, sol.iterations)


def measure(name: str) -> list[dict]:
    """Every solver on every batch size for arm ``name``: one row each."""
    path, theta0 = ARMS[name]
    arm_cfg = load_config(ROOT / path, ArmConfig)
    arm = arm_cfg.build()
    links = [lk.to_link() for lk in arm_cfg.links]  # the same chain for the peer, from its URDF
    chain_arm = ChainArm.from_urdf(arm_cfg.urdf, links=links or None)
    theta0 = torch.tensor(theta0, dtype=torch.float64)
    limits = arm.limits()
    end = VirtualPoint(arm.n_joints)
    rows = []
    for b in BATCHES:
        gen = torch.Generator().manual_seed(SEED + b)
        draw = torch.rand(b, arm.n_joints, generator=gen, dtype=torch.float64)
        goals = arm.points(limits[:, 0] + draw * (limits[:, 1] - limits[:, 0]), [end])[:, 0]
        repeats = 3 if b < 1024 else 1
        solvers = {
            **{
                label: lambda g=goals, c=cfg: vanet_solve(arm, g, theta0, c)
                for label, cfg in SOLVERS.items()
            },
            "PseudoInverseIK (limits enforced)": lambda g=goals: peer_solve(
                chain_arm, g, theta0, True, False
            ),
            "PseudoInverseIK (no limit step)": lambda g=goals: peer_solve(
                chain_arm, g, theta0, False, False
            ),
        }
        outcomes = {}
        for label, solve in solvers.items():
            print(f"{name} B={b}: {label}", file=sys.stderr)
            best = timed(solve, repeats)
            if label.startswith("PseudoInverseIK"):  # the path, from an untimed recorded run
                jumps = peer_solve(chain_arm, goals, theta0, "enforced" in label, True).path_jump
                best = best._replace(path_jump=jumps)
            outcomes[label] = best
        reached = {
            k: (arm.points(o.theta, [end])[:, 0] - goals).norm(dim=-1) <= TOL
            for k, o in outcomes.items()
        }
        common = torch.stack(list(reached.values())).all(0)
        for label, o in outcomes.items():
            outside = ((o.theta < limits[:, 0]) | (o.theta > limits[:, 1])).any(-1)
            disp = (o.theta - theta0).norm(dim=-1)
            rows.append(
                {
                    "arm": name,
                    "B": b,
                    "solver": label,
                    "success": float(reached[label].float().mean()),
                    "seconds": o.seconds,
                    "cpu": o.cpu,
                    "iterations": o.iterations,
                    "outside": int(outside.sum()),
                    "displacement": float(disp[common].mean()) if common.any() else math.nan,
                    "jump": float(o.path_jump.max()),
                }
            )
    return rows


def table(rows: list[dict]) -> str:
    """The markdown table of all rows."""
    head = (
        "| arm | B | solver | success (≤ 1 mm) | CPU time [s] | wall time [s] | iterations | "
        "outside limits | mean \\|θ − θ(0)\\| [rad] | largest joint jump [rad] |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    lines = [
        f"| {r['arm']} | {r['B']} | {r['solver']} | {100 * r['success']:.1f}% | {r['cpu']:.3f} | "
        f"{r['seconds']:.3f} | {r['iterations']} | {r['outside']} | {r['displacement']:.3f} | "
        f"{r['jump']:.3f} |"
        for r in rows
    ]
    return head + "\n".join(lines) + "\n"


def main() -> int:
    """Measure both arms and write the results file."""
    torch.set_num_threads(1)
    loads, rows = [os.getloadavg()[0]], []
    for name in ARMS:
        rows += measure(name)
        loads.append(os.getloadavg()[0])
    OUT.parent.mkdir(parents=True, exist_ok=True)
    note = (
        "# vanet generation vs pytorch_kinematics.PseudoInverseIK\n\n"
        f"`python benchmarks/peers.py` on {platform.processor() or platform.machine()}, "
        f"torch {torch.__version__}, one thread, float64, load average "
        f"{min(loads):.1f}-{max(loads):.1f} on {os.cpu_count()} cores (other work shared the "
        "machine). Goals: end-effector positions of "
        f"postures uniform within the limits (seed {SEED} + B); tolerance {TOL * 1000:g} mm; "
        "start postures: planar5 θ(0) = "
        f"{list(ARMS['planar5'][1])}, iiwa14 θ(0) = {list(ARMS['iiwa14'][1])} rad. Displacement: "
        "mean over the goals every solver reached. Times: the run of least CPU time of 3 (B = 1024: "
        "one run). Iterations: of the batch's slowest element (vanet: accepted steps of its "
        "linearly implicit Euler integrator, one m x m solve each; the peer: damped "
        "least-squares steps).\n\n"
    )
    OUT.write_text(note + table(rows))
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
