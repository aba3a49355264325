"""Obstacle avoidance over random scenes (Fig. 10): virtual arms against the end-effector alone.

Run ``python benchmarks/planning.py`` (``--scenes 20`` for a quick look); writes
``--out`` (the committed table: ``benchmarks/results/planning.md``).

Scenes: the 5-link arm of Fig. 1 from θ(0) = 0.3 rad at every joint (the figures' start), three
circles (radius 0.1-0.2 m, centres 0.45-1.8 m from the base, clear of the base, of each other and of
the initial arm by 0.05 m) and a random reachable goal: the end-effector of a random posture of the
working joints (the fixed ones at θ(0)) whose links clear the obstacles by 0.05 m, so that a
collision-free posture at the goal exists. Joints 1..k are fixed for k = 0, 1, 2 (Fig. 10(a)-(c)).

Methods, on the same scenes and with the same field (configs/fig10a.yaml's):
- virtual arms: the nine virtual end-points of Fig. 8(c) (middle of every link, every joint but the
  first) with potential-field planners, and the end-effector's (goal + repulsion);
- end-effector only: the end-effector's potential-field planner alone (n = 1), which keeps the
  end-effector off the obstacles but cannot see the links.

A scene succeeds when the end-effector ends within 1 mm of the goal and no link ever enters an
obstacle (exact segment distances at every accepted step).
"""

from __future__ import annotations

import math
import platform
import sys
import time
from pathlib import Path

import torch
from _common import parser, write_results

from vanet.arms import PlanarArm
from vanet.arms.virtual import VirtualPoint
from vanet.generation import Generator, SolverConfig
from vanet.networks import ExactNetwork
from vanet.planning.field import CircleBatch, FieldConfig, Outcome, assess
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.obstacles import link_distances

ROOT = Path(__file__).resolve().parents[1]
F64 = torch.float64
THETA0 = torch.full((5,), 0.3, dtype=F64)
NINE = [VirtualPoint.midpoint(1)] + [
    p for j in range(2, 6) for p in (VirtualPoint.joint(j), VirtualPoint.midpoint(j))
]
EE = VirtualPoint(5)
FIELD = FieldConfig(influence=0.15, gain=3.0, step=0.05)
SOLVER = SolverConfig(lambda0=10.0, max_steps=2000)
MARGIN = 0.05  # [m] clearances of the scene construction


def _circles(centers: torch.Tensor, radii: torch.Tensor) -> list[CircleBatch]:
    return [CircleBatch(centers[:, j], radii[:, j]) for j in range(centers.shape[1])]


def layouts(arm: PlanarArm, n: int, rng: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` obstacle layouts: centres (n, 3, 2) [m] and radii (n, 3) [m]."""
    start = arm.joint_positions(THETA0[None])  # (1, 6, 2)
    centers, radii = [], []
    while len(centers) < n:
        rad = 0.1 + 0.1 * torch.rand(3, generator=rng, dtype=F64)
        dist = 0.45 + 1.35 * torch.rand(3, generator=rng, dtype=F64)
        ang = 2 * math.pi * torch.rand(3, generator=rng, dtype=F64)
        c = dist[:, None] * torch.stack((ang.cos(), ang.sin()), -1)
        gaps = [float((c[i] - c[j]).norm() - rad[i] - rad[j]) for i in range(3) for j in range(i)]
        clear = link_distances(start, _circles(c[None], rad[None])).min()
        if min(gaps) > MARGIN and clear > MARGIN:
            centers.append(c)
            radii.append(rad)
    return torch.stack(centers), torch.stack(radii)


def goals(arm, centers, radii, fixed: int, rng: torch.Generator) -> torch.Tensor:
    """One reachable goal per layout (n, 2): a collision-free random posture's end-effector."""
    lims = arm.limits(THETA0)
    out = []
    for c, r in zip(centers, radii):
        obs = _circles(c[None], r[None])
        while True:
            theta = lims[:, 0] + (lims[:, 1] - lims[:, 0]) * torch.rand(5, generator=rng, dtype=F64)
            theta[:fixed] = THETA0[:fixed]
            joints = arm.joint_positions(theta[None])
            if link_distances(joints, obs).min() > MARGIN:
                out.append(joints[0, -1])
                break
    return torch.stack(out)


def run(arm, method: str, centers, radii, goal, fixed: int) -> tuple[float, object]:
    """Generate every scene of a batch at once; wall time [s] and the :class:`Assessment`."""
    obs = _circles(centers, radii)
    ee = PotentialFieldPlanner(obs, goal, FIELD)
    if method == "virtual arms":
        points, planners = (
            [*NINE, EE],
            [*(PotentialFieldPlanner(obs, None, FIELD) for _ in NINE), ee],
        )
    else:
        points, planners = [EE], [ee]
    mask = torch.zeros(5, dtype=torch.bool)
    mask[:fixed] = True
    gen = Generator.from_network(
        ExactNetwork(arm, points), planners, arm.limits(THETA0), SOLVER, mask
    )
    start = time.perf_counter()
    traj = gen.run(THETA0.expand(len(goal), 5).clone())
    wall = time.perf_counter() - start
    b, t = traj.theta.shape[:2]
    joints = arm.joint_positions(traj.theta.reshape(b * t, 5)).reshape(b, t, 6, 2)
    return wall, assess(joints, traj.s, obs, goal)


def main(argv=None) -> int:
    """Run the benchmark and write the table."""
    p = parser("planning", __doc__)
    p.add_argument("--scenes", type=int, default=200)
    p.add_argument("--chunk", type=int, default=50, help="scenes generated together")
    p.add_argument("--seed", type=int, default=1997)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    arm = PlanarArm.uniform(5, 0.4)
    rng = torch.Generator().manual_seed(args.seed)
    centers, radii = layouts(arm, args.scenes, rng)
    rows = []
    for fixed in (0, 1, 2):
        goal = goals(arm, centers, radii, fixed, rng)
        for method in ("virtual arms", "end-effector only"):
            wall, outcome, low = 0.0, [], []
            for i in range(0, args.scenes, args.chunk):
                sl = slice(i, i + args.chunk)
                w, verdict = run(arm, method, centers[sl], radii[sl], goal[sl], fixed)
                wall += w
                outcome += verdict.outcome
                low.append(verdict.min_clearance)
                print(
                    f"fixed {fixed}, {method}: {i + len(verdict.outcome)}/{args.scenes} "
                    f"scenes, {wall:.0f} s",
                    file=sys.stderr,
                    flush=True,
                )
            low = torch.cat(low)
            n = len(outcome)
            rate = {o: sum(x is o for x in outcome) / n for o in Outcome}
            ok = torch.tensor([x is Outcome.REACHED for x in outcome])
            rows.append(
                f"| {fixed} | {method} | {rate[Outcome.REACHED]:.1%} | "
                f"{rate[Outcome.COLLISION]:.1%} | {rate[Outcome.TRAPPED]:.1%} | "
                f"{1000 * float(low[ok].min()) if ok.any() else math.nan:.1f} | "
                f"{1000 * float(low.median()):.1f} | {1000 * float(low.min()):.1f} | "
                f"{wall / n:.2f} |"
            )
    lines = [
        "# Obstacle avoidance over random scenes (Fig. 10)",
        "",
        f"`python benchmarks/planning.py --scenes {args.scenes} --seed {args.seed}` on "
        f"{platform.processor() or platform.machine()}, torch {torch.__version__}, 1 thread, "
        f"batches of {args.chunk} scenes.",
        "",
        "Success: end-effector within 1 mm of the goal and no link ever inside an obstacle.",
        "Clearance: the smallest signed link-obstacle distance of a scene over all its steps "
        "(exact segment distances): the minimum over successful scenes, the median and the "
        "minimum over all scenes (negative: a collision).",
        "",
        "| fixed joints | method | success | collision | trapped | min clearance, successes [mm] "
        "| median clearance [mm] | min clearance [mm] | time per scene [s] |",
        "|---|---|---|---|---|---|---|---|---|",
        *rows,
    ]
    write_results("planning", lines, args.out)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
