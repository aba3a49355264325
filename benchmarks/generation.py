"""Trajectory-generation timings (docs/generation.md).

Run: ``python benchmarks/generation.py`` (a few minutes on 2 shared cores). Writes
``benchmarks/results/generation.md``.

1. Steps and time to 1 mm for each figure config (configs/fig8a-d.yaml, fig9.yaml), per integrator.
2. Batches of random reachable goals of the 5-link arm from the figures' θ(0): B = 1, 64, 1024.
3. Time per step against the number of virtual arms (1-50) and of links (5-100).

Targets (the issue's): Fig. 8(a) under 0.2 s; 1024 goals under 5 s with >= 99 % within 1 mm and
every limit held. Times are wall clock (median of repeats) and process CPU time, one intra-op
thread; the load average at the start is printed, since the 2 cores are shared.
"""

from __future__ import annotations

import math
import os
import platform

import torch
from _common import ROOT, emit, timed, write_results

from vanet.config import load_config
from vanet.generation import Generator, SolverConfig, Status
from vanet.networks import ExactNetwork
from vanet.planning import GoalPlanner, HoldPlanner
from vanet.runs.generate import GenerateConfig, build
from vanet.virtual import VirtualPoint

FIGURES = ("fig8a", "fig8b", "fig8c", "fig8d", "fig9")
INTEGRATORS = ("implicit-euler", "heun", "rkf45", "euler")


def figures() -> list[str]:
    rows = [
        "| config | integrator | status | steps | end-effector error [mm] | wall [s] | CPU [s] |",
        "|---|---|---|---|---|---|---|",
    ]
    for name in FIGURES:
        for integrator in INTEGRATORS:
            overrides = [
                f"generation.solver.integrator={integrator}",
                "generation.solver.tol=1.0e-3",
                "generation.solver.max_steps=1000",
            ]
            cfg = load_config(ROOT / "configs" / f"{name}.yaml", GenerateConfig, overrides)
            gen, theta0 = build(cfg)
            traj, wall, cpu = timed(lambda gen=gen, theta0=theta0: gen.run(theta0))
            err = 1000 * float(traj.error[0, -1])
            rows.append(
                f"| {name} | {integrator} | {traj.status[0].value} | {int(traj.steps[0])} | "
                f"{err:.3g} | {wall:.3f} | {cpu:.3f} |"
            )
            print(rows[-1], flush=True)
    return rows


def random_goals(b: int, seed: int = 0) -> torch.Tensor:
    """End-effector positions of postures uniform within |θ| <= π: reachable goals (B, 2)."""
    arm = load_config(ROOT / "configs" / "fig8a.yaml", GenerateConfig).arm.build()
    rng = torch.Generator().manual_seed(seed)
    theta = (2 * torch.rand(b, 5, generator=rng, dtype=torch.float64) - 1) * math.pi
    return arm.points(theta, [VirtualPoint(5)])[:, 0]


def batches() -> list[str]:
    cfg = load_config(ROOT / "configs" / "fig8a.yaml", GenerateConfig)
    arm = cfg.arm.build()
    rows = [
        "| B | wall [s] | CPU [s] | converged | within 1 mm | limits held | steps median / max |",
        "|---|---|---|---|---|---|---|",
    ]
    for b in (1, 64, 1024):
        goals = random_goals(b)
        planner = GoalPlanner(goals, weight=1.0, schedule="inverse-distance")
        gen = Generator.from_network(
            ExactNetwork(arm, [VirtualPoint(5)]), [planner], arm.limits(), cfg.generation.solver
        )
        theta0 = cfg.initial_posture().expand(b, -1)
        traj, wall, cpu = timed(
            lambda gen=gen, theta0=theta0: gen.run(theta0), 3 if b < 1024 else 1
        )
        converged = sum(st is Status.CONVERGED for st in traj.status) / b
        within = float((traj.error[:, 0] < 1e-3).double().mean())
        lim = arm.limits()
        held = bool(((traj.theta >= lim[:, 0]) & (traj.theta <= lim[:, 1])).all())
        emit(
            rows,
            f"| {b} | {wall:.3f} | {cpu:.3f} | {converged:.1%} | {within:.1%} | {held} | "
            f"{int(traj.steps.median())} / {int(traj.steps.max())} |",
        )
    return rows


def per_step(gen: Generator, theta0: torch.Tensor) -> str:
    """Table cells: wall and CPU time per accepted step [ms] (rejected tries included), steps,
    status."""
    traj, wall, cpu = timed(lambda: gen.run(theta0), 1)
    steps = int(traj.steps[0])
    return (
        f"{1000 * wall / steps:.2f} | {1000 * cpu / steps:.2f} | {steps} | {traj.status[0].value}"
    )


def scaling() -> list[str]:
    arm = load_config(ROOT / "configs" / "fig8a.yaml", GenerateConfig).arm.build()
    theta0 = torch.full((5,), 0.3, dtype=torch.float64)
    solver = SolverConfig(max_steps=200)
    rows = [
        "| virtual arms n | wall ms/step | CPU ms/step | steps | status |",
        "|---|---|---|---|---|",
    ]
    for n in (1, 2, 5, 10, 20, 50):
        points = [VirtualPoint(1 + (k * 5) // n, at=((k * 5) % n + 1) / n) for k in range(n - 1)]
        points.append(VirtualPoint(5))
        planners = [HoldPlanner(weight=0.1) for _ in points[:-1]]
        planners.append(GoalPlanner((-0.2, 0.6), weight=1.0, schedule="inverse-distance"))
        gen = Generator.from_network(ExactNetwork(arm, points), planners, arm.limits(), solver)
        emit(rows, f"| {n} | {per_step(gen, theta0)} |")
    rows += [
        "",
        "| links m (2 m in all) | wall ms/step | CPU ms/step | steps | status |",
        "|---|---|---|---|---|",
    ]
    from vanet.arms import PlanarArm

    for m in (5, 10, 20, 50, 100):
        arm = PlanarArm.uniform(m, 2.0 / m)
        gen = Generator.from_network(
            ExactNetwork(arm, [VirtualPoint(m)]),
            [GoalPlanner((-0.2, 0.6), weight=1.0, schedule="inverse-distance")],
            arm.limits(),
            solver,
        )
        emit(rows, f"| {m} | {per_step(gen, torch.full((m,), 1.5 / m, dtype=torch.float64))} |")
    return rows


def main() -> None:
    torch.set_num_threads(1)
    warm, _ = build(load_config(ROOT / "configs" / "fig8a.yaml", GenerateConfig))
    warm.run(torch.full((1, 5), 0.3, dtype=torch.float64))  # first-call costs out of the tables
    load = os.getloadavg()[0]
    head = [
        "# Generation benchmarks",
        "",
        f"`python benchmarks/generation.py` on {platform.processor() or platform.machine()}, "
        f"{os.cpu_count()} cores (shared), torch {torch.__version__}, one intra-op thread, float64; "
        f"load average {load:.1f} at the start (other work on the same cores inflates wall times: "
        "CPU time is the steadier measure).",
        "",
        "Targets: Fig. 8(a) under 0.2 s; 1024 random goals under 5 s with >= 99 % within 1 mm.",
        "",
        "## Figures: steps and time to 1 mm (tol = 1 mm, at most 1000 steps)",
        "",
    ]
    body = figures()
    body += [
        "",
        "## Random reachable goals from the figures' θ(0), default solver (tol 0.1 mm)",
        "",
    ]
    body += batches()
    body += [
        "",
        "## Time per accepted step (implicit-euler, one holder, B = 1, at most 200 steps)",
        "",
    ]
    body += scaling()
    write_results("generation", head + body)


if __name__ == "__main__":
    main()
