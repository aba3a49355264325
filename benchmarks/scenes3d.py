"""Obstacle avoidance over random 3-D scenes (Fig. 10 in space): virtual arms vs the end-effector.

Run ``python benchmarks/scenes3d.py`` (``--scenes 20`` for a quick look); writes
``--out`` (the committed table: ``benchmarks/results/scenes3d.md``).

Scenes: the KUKA iiwa 14 (``iiwa14.urdf``, position coordinates l = 3) from θ(0) = [0, 0.5, 0,
-1.2, 0, 0.8, 0] rad (configs/iiwa14_generate.yaml's start), links modelled as capsules of radius
``LINK_RADIUS`` around the segments between the joints, and three spheres (radius 0.08-0.15 m,
centres 0.35-0.85 m from the shoulder, height 0.1-1.1 m, clear of each other and of the initial
arm by ``MARGIN``) and a random reachable goal: the flange of a random in-limit posture whose links
clear the spheres by ``MARGIN``, so that a collision-free posture at the goal exists.

Methods, on the same scenes and with the same field (configs/iiwa14_shelf.yaml's):
- virtual arms: eight virtual end-points (joints 3-6 and the middles of links 3-6) with
  ``potential-field`` planners (Fig. 10: a step away from what they sense), and the flange's
  potential-field planner (goal + repulsion);
- end-effector only: the flange's potential-field planner alone (n = 1), which keeps the flange off
  the spheres but cannot see the links.

The planners sense the spheres' surfaces from their points; the links' radius counts in the
verdict only. A scene is *reached* when the flange ends within 1 mm of the goal and no link capsule
ever enters a sphere: exact capsule-sphere distances at every accepted step and the certified
bound between steps (:func:`vanet.planning.field.chord_clearance`); *collision* when a capsule enters
a sphere; *trapped* when the motion comes to rest (the solver's ``stationary`` or
``local_minimum``) clear of the spheres but away from the goal; *max_steps* when the solver's step
limit (``SOLVER.max_steps``) stopped it there while it was still moving (not shown to be a trap).

Every reached path is timed (:func:`vanet.timing.topp.time_parameterise`, TOPP-RA): from rest to rest
under the URDF's joint velocity limits and ``ACCELERATION`` on every joint, sampled at the grid
points (``SUBDIVIDE`` per interval of the path), every sample checked against the limits; the
table gives the median and the largest duration.
"""

from __future__ import annotations

import math
import platform
import sys
import time
from pathlib import Path

import torch
from _common import parser, write_results

from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.generation import Generator, SolverConfig
from vanet.networks.exact import ExactNetwork
from vanet.planning.field import CircleBatch, FieldConfig, Outcome, assess, chord_clearance
from vanet.planning.field_planner import PotentialFieldPlanner
from vanet.planning.obstacles import Sphere, link_distances
from vanet.timing.topp import TOLERANCE, TimingError, time_parameterise

ROOT = Path(__file__).resolve().parents[1]
F64 = torch.float64
THETA0 = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], dtype=F64)
SHOULDER = torch.tensor([0.0, 0.0, 0.36], dtype=F64)
EIGHT = [p for j in range(3, 7) for p in (VirtualPoint.joint(j), VirtualPoint.midpoint(j))]
EE = VirtualPoint(7)
FIELD = FieldConfig(influence=0.15, gain=3.0, step=0.05)
SOLVER = SolverConfig(lambda0=100.0, max_steps=2000)
LINK_RADIUS = 0.05  # [m] the links' capsules
MARGIN = 0.05  # [m] clearances of the scene construction (beyond the links' radius)
ACCELERATION = 2.0  # [rad/s²] every joint's acceleration limit of the timed paths (as the configs)
SUBDIVIDE = 4  # TOPP-RA grid intervals per interval of the path (the configs' default)


def _balls(centers: torch.Tensor, radii: torch.Tensor) -> list[CircleBatch]:
    """One :class:`CircleBatch` (a ball per scene, in 3-D) per sphere slot: (S, 3, 3), (S, 3)."""
    return [CircleBatch(centers[:, j], radii[:, j]) for j in range(centers.shape[1])]


def _spheres(c: torch.Tensor, r: torch.Tensor) -> list[Sphere]:
    """The spheres of one scene as library obstacles: (3, 3), (3,)."""
    return [Sphere(tuple(map(float, ci)), float(ri)) for ci, ri in zip(c, r)]


def layouts(arm: ChainArm, n: int, rng: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` sphere layouts: centres (n, 3, 3) [m] and radii (n, 3) [m]."""
    start = arm.joint_positions(THETA0[None])  # (1, 8, 3)
    centers, radii = [], []
    while len(centers) < n:
        rad = 0.08 + 0.07 * torch.rand(3, generator=rng, dtype=F64)
        dist = 0.35 + 0.5 * torch.rand(3, generator=rng, dtype=F64)
        ang = 2 * math.pi * torch.rand(3, generator=rng, dtype=F64)
        z = 0.1 + torch.rand(3, generator=rng, dtype=F64)
        horiz = (dist**2 - (z - SHOULDER[2]) ** 2).clamp_min(0).sqrt()
        c = torch.stack((horiz * ang.cos(), horiz * ang.sin(), z), -1)
        gaps = [float((c[i] - c[j]).norm() - rad[i] - rad[j]) for i in range(3) for j in range(i)]
        clear = link_distances(start, _spheres(c, rad), LINK_RADIUS).min()
        if min(gaps) > MARGIN and clear > MARGIN:
            centers.append(c)
            radii.append(rad)
    return torch.stack(centers), torch.stack(radii)


def goals(arm: ChainArm, centers, radii, rng: torch.Generator) -> torch.Tensor:
    """One reachable goal per layout (n, 3): a collision-free random posture's flange."""
    lims = arm.limits()
    out = []
    for c, r in zip(centers, radii):
        obs = _spheres(c, r)
        while True:
            theta = lims[:, 0] + (lims[:, 1] - lims[:, 0]) * torch.rand(7, generator=rng, dtype=F64)
            joints = arm.joint_positions(theta[None])
            if link_distances(joints, obs, LINK_RADIUS).min() > MARGIN:
                out.append(joints[0, -1])
                break
    return torch.stack(out)


def durations(arm: ChainArm, traj, reached: list[bool], refused: list[str]) -> list[float]:
    """The timed duration [s] of every reached path (NaN where the timing is refused).

    The first words of each refusal (:class:`vanet.timing.topp.TimingError`) go to ``refused``.
    """
    out = []
    for i, ok in enumerate(reached):
        if not ok:
            continue
        path = traj.element(i).theta[0]
        try:
            timed = time_parameterise(
                path, arm.velocity_limits(), ACCELERATION, arm.limits(), subdivide=SUBDIVIDE
            )
            out.append(float(timed.duration))
        except TimingError as exc:
            out.append(math.nan)
            refused.append(" ".join(str(exc).split()[:3]))
    return out


def run(arm: ChainArm, method: str, centers, radii, goal):
    """Generate a batch of scenes at once.

    Returns:
        Wall time of the generation [s], outcomes, minimum clearances [m], the reached paths'
        timed durations [s] and the timing's wall time [s].
    """
    obs = _balls(centers, radii)
    ee = PotentialFieldPlanner(obs, goal, FIELD)
    if method == "virtual arms":
        points = [*EIGHT, EE]
        planners = [*(PotentialFieldPlanner(obs, None, FIELD) for _ in EIGHT), ee]
    else:
        points, planners = [EE], [ee]
    gen = Generator.from_network(ExactNetwork(arm, points), planners, arm.limits(), SOLVER)
    start = time.perf_counter()
    traj = gen.run(THETA0.expand(len(goal), 7).clone())
    wall = time.perf_counter() - start
    reach = arm.lengths().to(F64).flip(0).cumsum(0).flip(0)  # ρ_j = Σ_{k>=j} |link k|
    outcome, low = [], []
    for i in range(len(goal)):  # the verdict of each scene with its own spheres
        theta = traj.theta[i : i + 1]
        spheres = _spheres(centers[i], radii[i])
        t, m = theta.shape[1:]
        joints = arm.joint_positions(theta.reshape(t, m)).reshape(1, t, m + 1, 3)
        between = chord_clearance(theta, arm.joint_positions, reach, spheres, LINK_RADIUS)
        verdict = assess(
            joints, traj.s[i : i + 1], spheres, goal[i], radii=LINK_RADIUS, between=between,
            status=traj.status[i : i + 1],
        )  # fmt: skip
        outcome += verdict.outcome
        low.append(verdict.min_clearance)
    start = time.perf_counter()
    refused: list[str] = []
    timed = durations(arm, traj, [o is Outcome.REACHED for o in outcome], refused)
    missed = [
        f"{o.value}/{st.value}" for o, st in zip(outcome, traj.status) if o is not Outcome.REACHED
    ]
    return wall, outcome, torch.cat(low), timed, time.perf_counter() - start, missed, refused


def main(argv=None) -> int:
    """Run the benchmark and write the table."""
    p = parser("scenes3d", __doc__)
    p.add_argument("--scenes", type=int, default=200)
    p.add_argument("--chunk", type=int, default=50, help="scenes generated together")
    p.add_argument("--seed", type=int, default=1997)
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    arm = ChainArm.from_urdf("iiwa14.urdf", planar=False)
    rng = torch.Generator().manual_seed(args.seed)
    centers, radii = layouts(arm, args.scenes, rng)
    goal = goals(arm, centers, radii, rng)
    rows, notes = [], []
    for method in ("virtual arms", "end-effector only"):
        wall, outcome, low, timed, timing_wall, missed, refused = 0.0, [], [], [], 0.0, [], []
        for i in range(0, args.scenes, args.chunk):
            sl = slice(i, i + args.chunk)
            w, out, lo, dur, tw, miss, ref = run(arm, method, centers[sl], radii[sl], goal[sl])
            missed += miss
            refused += ref
            wall += w
            outcome += out
            low.append(lo)
            timed += dur
            timing_wall += tw
            print(
                f"{method}: {len(outcome)}/{args.scenes} scenes, {wall:.0f} s",
                file=sys.stderr,
                flush=True,
            )
        low = torch.cat(low)
        n = len(outcome)
        rate = {o: sum(x is o for x in outcome) / n for o in Outcome}
        ok = torch.tensor([x is Outcome.REACHED for x in outcome])
        dur = torch.tensor(timed, dtype=F64)
        good = dur[torch.isfinite(dur)]
        span = f"{float(good.median()):.2f} ({float(good.max()):.2f})" if len(good) else "-"
        rows.append(
            f"| {method} | {rate[Outcome.REACHED]:.1%} | {rate[Outcome.COLLISION]:.1%} | "
            f"{rate[Outcome.TRAPPED]:.1%} | {rate[Outcome.MAX_STEPS]:.1%} | "
            f"{1000 * float(low[ok].min()) if ok.any() else math.nan:.1f} | "
            f"{1000 * float(low.median()):.1f} | {1000 * float(low.min()):.1f} | "
            f"{wall / n:.2f} | {len(good)} of {len(dur)} | {span} | {timing_wall / n:.2f} |"
        )
        counts = {k: missed.count(k) for k in sorted(set(missed))}
        notes.append(f"- {method}: the scenes not reached, as outcome/solver status: {counts}.")
        why = {k: refused.count(k) for k in sorted(set(refused))}
        notes.append(
            f"- {method}: reached paths whose timing the library refused (TimingError: a sample "
            f"beyond a limit by more than {TOLERANCE:g} relative), by its first words: {why}."
        )
    lines = [
        "# Obstacle avoidance over random 3-D scenes (Fig. 10 in space, iiwa 14)",
        "",
        f"`python benchmarks/scenes3d.py --scenes {args.scenes} --seed {args.seed}` on "
        f"{platform.processor() or platform.machine()}, torch {torch.__version__}, 1 thread, "
        f"float64, batches of {args.chunk} scenes; three spheres per scene, link capsules of "
        f"radius {LINK_RADIUS} m (the scene construction is in the script's docstring).",
        "",
        "Reached: flange within 1 mm of the goal and no link capsule ever inside a sphere (exact "
        "distances at every step, certified between steps). Clearance: the smallest signed "
        "capsule-sphere distance of a scene over its whole motion: the minimum over reached "
        "scenes, the median and the minimum over all scenes (negative: a collision). Trapped: at "
        "rest short of the goal (stationary or local minimum); max_steps: stopped by the step "
        f"limit ({SOLVER.max_steps}) short of the goal while still moving. Timed: every reached "
        "path, TOPP-RA from rest to rest under the URDF's velocity limits and "
        f"{ACCELERATION} rad/s², {SUBDIVIDE} TOPP-RA grid interval(s) per path interval, every sample "
        "checked against the limits (a path counts only if all hold); time per scene: the "
        "generation's wall time; timing per scene: TOPP-RA's (per scene of the method).",
        "",
        "| method | reached | collision | trapped | max_steps | min clearance, reached [mm] "
        "| median clearance [mm] | min clearance [mm] | time per scene [s] | reached paths timed "
        "| duration, median (max) [s] | timing per scene [s] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        *notes,
    ]
    write_results("scenes3d", lines, args.out)
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
