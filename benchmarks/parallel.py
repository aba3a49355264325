"""Distributed subsystems and sharded goals vs in-process generation (docs/parallel.md).

Run: ``python benchmarks/parallel.py`` (a few minutes on 2 shared cores). Writes
``--out`` (the committed table: ``benchmarks/results/parallel.md``).

1. Per-step time of Fig. 8(c) (ten subsystems, exact networks) in-process and with its
   subsystems on 2 and 4 ranks, and the exchange's share of each step (time in collectives,
   waiting for the slowest rank included).
2. The same as the number of subsystems grows (hold points spread along the five links, a fixed
   number of steps).
3. Large networks per subsystem: Fig. 3 networks (untrained, 2 x 512 sigmoid units each) for
   Fig. 8(c)'s ten subsystems: the per-subsystem work that distributing can share out.
4. Sharded goals: a batch of random goals of Fig. 8(a) in-process and sharded on 2 and 4 ranks.

Ranks get ``cpu_count // nproc`` threads each; the in-process runs use torch's default.
Start-up (spawning, importing torch) is reported apart from the per-step times.
"""

from __future__ import annotations

import dataclasses
import os
import platform
import sys
import time
from pathlib import Path

import torch
from _common import ROOT, parser, write_results

from vanet import parallel
from vanet.app.config import PointConfig, load_config
from vanet.app.recipes import generate_recipe as command
from vanet.app.recipes.train_recipe import TrainConfig
from vanet.networks.persistence import save_network
from vanet.planning.planners import PlannerConfig

FIG8A, FIG8C = ROOT / "configs" / "fig8a.yaml", ROOT / "configs" / "fig8c.yaml"
#: Steps of the fixed-length runs (sections 2 and 3): the flow never meets tol = 1e-12 m.
STEPS = ["generation.solver.max_steps=20", "generation.solver.tol=1.0e-12"]
RANKS = (2, 4)
#: Each timing is the fastest of this many runs (the machine is shared).
REPEATS = 3
SIZES = (10, 20, 40, 80)
BATCH = 256


def labels(cfg) -> list[str]:
    return [p.label(cfg.arm.n_joints) for p in cfg.virtual_points()]


def spread(n: int, overrides=()) -> command.GenerateConfig:
    """Fig. 8(c) with n - 1 hold points spread evenly along the five links and the end-effector."""
    cfg = load_config(FIG8C, command.GenerateConfig, list(overrides))
    per_link = -(-(n - 1) // 5)
    points = [
        PointConfig(link=k, at=j / per_link)
        for j in range(1, per_link + 1)
        for k in range(1, 6)
        if not (k == 5 and j == per_link)
    ][: n - 1]
    hold = PlannerConfig(kind="hold", weight=0.1)
    planners = (*[hold] * len(points), cfg.generation.planners[-1])
    gen = dataclasses.replace(cfg.generation, planners=planners)
    return dataclasses.replace(cfg, points=(*points, PointConfig(link=-1)), generation=gen)


def mlp_checkpoint(cfg, path: Path, hidden=(512, 512)) -> Path:
    """An untrained Fig. 3 checkpoint for the points of ``cfg`` (its cost, not its accuracy)."""
    train = load_config(ROOT / "configs" / "train.yaml", TrainConfig, ["network.kind=mlp"])
    net_cfg = dataclasses.replace(train.network, hidden=hidden)
    train = dataclasses.replace(train, points=cfg.points, network=net_cfg)
    arm = train.arm.build()
    domain = train.data.domain(arm.limits())
    net = net_cfg.build(
        arm, train.virtual_points(), domain, generator=torch.Generator().manual_seed(0)
    )
    save_network(net, path, arm)
    return path


def in_process(cfg) -> tuple[float, int]:
    """Wall time [s] (fastest of REPEATS) and accepted steps of an in-process run."""
    best = None
    for _ in range(REPEATS):
        gen, theta0 = command.build(cfg)
        start = time.perf_counter()
        traj = gen.run(theta0)
        wall = time.perf_counter() - start
        best = wall if best is None else min(best, wall)
    return best, int(traj.steps.max())


def ranks_run(jobs):
    """In every rank: each job's :func:`vanet.parallel.generate`, REPEATS times in turn."""
    return [
        [
            parallel.generate(command.build, (cfg,), labels(cfg), batch, split)
            for _ in range(REPEATS)
        ]
        for cfg, batch, split in jobs
    ]


def distributed(jobs, nproc: int) -> tuple[list[list[parallel.RankResult]], float]:
    """Every job on ``nproc`` ranks: per job the ranks' results of its fastest repeat, and the
    spawn's wall time [s] outside the generations (start-up, joining, merging shards)."""
    start = time.perf_counter()
    per_rank = parallel.spawn(ranks_run, nproc, (jobs,), timeout=120.0)
    wall = time.perf_counter() - start
    best = []
    for j in range(len(jobs)):
        repeats = [[per_rank[r][j][k] for r in range(nproc)] for k in range(REPEATS)]
        wall -= sum(max(r.seconds for r in rs) for rs in repeats)
        best.append(min(repeats, key=lambda rs: max(r.seconds for r in rs)))
    return best, wall


def per_step(results: list[parallel.RankResult]) -> tuple[float, float]:
    """Per-step time [ms] (slowest rank) and the exchange's share of it (mean over ranks)."""
    steps = int(results[0].trajectory.steps.max())
    seconds = max(r.seconds for r in results)
    share = sum(r.exchange_seconds / r.seconds for r in results) / len(results)
    return 1000 * seconds / steps, share


def main() -> int:
    args = parser("parallel", __doc__).parse_args()
    tmp = Path(os.environ.get("TMPDIR", "/tmp")) / f"vanet-bench-parallel-{os.getpid()}"
    tmp.mkdir(parents=True, exist_ok=True)
    fig8c = load_config(FIG8C, command.GenerateConfig)
    sized = [
        spread(n, STEPS) if n != 10 else load_config(FIG8C, command.GenerateConfig, STEPS)
        for n in SIZES
    ]
    ckpt = mlp_checkpoint(fig8c, tmp / "mlp.pt")
    mlp = load_config(FIG8C, command.GenerateConfig, [*STEPS, f"generation.network={ckpt}"])
    batch = load_config(FIG8A, command.GenerateConfig, [f"generation.random_goals={BATCH}"])
    subsystem_jobs = [
        (fig8c, 1, "subsystems"),
        *[(c, 1, "subsystems") for c in sized],
        (mlp, 1, "subsystems"),
    ]

    base = {"fig8c": in_process(fig8c), "mlp": in_process(mlp)}
    for n, c in zip(SIZES, sized):
        base[n] = in_process(c)
    base["batch"] = in_process(batch)
    print("in-process done", file=sys.stderr)

    dist_runs, startup, shards, merge = {}, {}, {}, {}
    for nproc in RANKS:
        dist_runs[nproc], startup[nproc] = distributed(subsystem_jobs, nproc)
        (shards[nproc],), merge[nproc] = distributed([(batch, BATCH, "goals")], nproc)
        print(f"{nproc} ranks done", file=sys.stderr)

    ms = lambda wall_steps: 1000 * wall_steps[0] / wall_steps[1]  # noqa: E731
    lines = [
        "# Distributed subsystems and sharded goals",
        "",
        f"`python benchmarks/parallel.py` on {platform.machine()} with {os.cpu_count()} CPU cores "
        f"shared with other work (load average {os.getloadavg()[0]:.1f} at the end), torch "
        f"{torch.__version__}, gloo on loopback, float64; the fastest of {REPEATS} runs. "
        "Per-step times are wall time per accepted step on the slowest rank; *exchange* is the "
        "share of it spent in collectives (the all-reduce rounds of sums and records, waiting "
        "for the slowest rank included). Start-up is not in the per-step times (last table).",
        "",
        "## 1-3. Subsystems across ranks: per-step time [ms] (exchange share)",
        "",
        "| scene | subsystems | in-process | " + " | ".join(f"{k} ranks" for k in RANKS) + " |",
        "|---|---:|---:|" + "---:|" * len(RANKS),
    ]
    rows = [("Fig. 8(c), exact", 10, "fig8c", 0)]
    rows += [
        (f"spread hold points, exact, {STEPS[0].split('=')[1]} steps", n, n, 1 + i)
        for i, n in enumerate(SIZES)
    ]
    rows += [("Fig. 8(c), Fig. 3 MLP 2x512 (untrained)", 10, "mlp", 1 + len(SIZES))]
    for name, n, key, job in rows:
        cells = [f"{ms(base[key]):.2f}"]
        for nproc in RANKS:
            t, share = per_step(dist_runs[nproc][job])
            cells.append(f"{t:.2f} ({share:.0%})")
        lines.append(f"| {name} | {n} | " + " | ".join(cells) + " |")
    lines += [
        "",
        f"## 4. Sharded goals: {BATCH} random goals of Fig. 8(a)",
        "",
        "| | in-process | " + " | ".join(f"{k} ranks" for k in RANKS) + " |",
        "|---|---:|" + "---:|" * len(RANKS),
        f"| generation [s] (slowest rank) | {base['batch'][0]:.2f} | "
        + " | ".join(f"{max(r.seconds for r in shards[k]):.2f}" for k in RANKS)
        + " |",
        "| with start-up and merge [s] | – | "
        + " | ".join(f"{max(r.seconds for r in shards[k]) + merge[k]:.2f}" for k in RANKS)
        + " |",
        "",
        "## Start-up",
        "",
        "Spawning the ranks, importing torch and vanet, joining the group: the spawn's wall time "
        "outside the generations [s].",
        "",
        "| ranks | start-up [s] |",
        "|---:|---:|",
        *[f"| {k} | {startup[k]:.1f} |" for k in RANKS],
    ]
    print("\n".join(lines))
    write_results("parallel", lines, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
