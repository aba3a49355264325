"""Pose goals on the iiwa14: vanet's generation flow with the pose error against two IK peers.

The goals are the flange poses (position and orientation) of B postures drawn uniformly within the
joint limits (seeded), so every goal is reachable. Every solver starts from the same θ(0) and is
judged by vanet's own forward kinematics: success is the flange within 1 mm and 1° of the goal.

- vanet (headline): :func:`vanet.generation.pose_solve.solve_poses` with its defaults: one pose subsystem per goal
  (:class:`vanet.generation.pose.PoseGroup`: the flow sees the pose error), W = diag(1 N/m, 0.1 N·m/rad),
  each part divided by its own distance (:class:`vanet.planning.pose_planner.PosePlanner`) with the floor a
  tenth of the goal tolerance, λ(0) = 100, tolerance 1e-3 on the 6-vector pose error (1 mm and
  0.057°), and the goals the first motion misses (by the success measure) retried once from the
  same θ(0) at 3× the orientation weight and 3× λ(0), the better of the two answers kept
  (:class:`vanet.generation.pose_solve.PoseRetry`). No motion starts anywhere but θ(0).
- vanet with the earlier retry (3× w_R only), without the retry at w_R = 0.1 and 0.3, and with the
  earlier floor of 1e-5 (rows below).
- A held-out check: the defaults on B goals of each of four other seeds. The retry's rule was
  chosen on the goals of seeds 2026 (these), 2027, 7 and 11 and checked once on the four held-out
  seeds (``docs/spatial.md``).
- pytorch-kinematics ``PseudoInverseIK``: position and orientation weights 1, tolerances 1 mm and
  1°, the one retry configuration θ(0), joint limits enforced (its default).
- roboticstoolbox ``ik_LM`` (Levenberg-Marquardt, C++), its defaults (tol 1e-6 on the residual,
  joint limits on, up to 100 searches from random starts after a failure: random restarts), one
  goal at a time.

    python benchmarks/poses.py [B]       # B = 1024 by default; writes runs/benchmarks/poses.md
"""

from __future__ import annotations

import dataclasses
import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch
from _common import need, parser, write_results

from vanet.arms import rotations as so3
from vanet.arms.chain import ASSETS, ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.generation.pose_solve import (
    POSE_SOLVER,
    PoseRetry,
    pose_goals,
    retry_misses,
    solve_poses,
)
from vanet.generation.trajectory import Trajectory

ROOT = Path(__file__).resolve().parents[1]
SEED, HELD_OUT = 2026, (13, 99, 4242, 31337)
THETA0 = (0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0)
POS_TOL, ROT_TOL = 1e-3, math.radians(1.0)
EE = VirtualPoint(7)
#: A joint this close to a limit [rad] counts as at the limit in the failure table.
AT_LIMIT = 1e-2


def judge(arm: ChainArm, theta: torch.Tensor, p: torch.Tensor, r: torch.Tensor):
    """Position error [m], angle [rad] and outside-the-limits flags of postures (B, 7)."""
    pos, rot = arm.frames(theta, [EE])
    dist = (pos[:, 0] - p).norm(dim=-1)
    ang = so3.angle(rot[:, 0].mT @ r)
    lim = arm.limits()
    outside = ((theta < lim[:, 0]) | (theta > lim[:, 1])).any(-1)
    return dist, ang, outside


def goals_of(arm: ChainArm, b: int, seed: int) -> tuple[torch.Tensor, torch.Tensor]:
    """Flange poses (p (b, 3), R (b, 3, 3)) of b postures uniform within the limits."""
    lim = arm.limits()
    gen = torch.Generator().manual_seed(seed)
    draw = lim[:, 0] + torch.rand(b, 7, generator=gen, dtype=torch.float64) * (
        lim[:, 1] - lim[:, 0]
    )
    p, r = arm.frames(draw, [EE])
    return p[:, 0], r[:, 0]


#: The compiled row's label (the rows after it run on the same kernel: weights, floors and λ(0)
#: are inputs of the kernel).
COMPILED = "vanet `solve_poses`, defaults, compiled (solver.backend: compiled)"


def vanet_solve(arm, p, r, theta0, **options):
    """:func:`vanet.generation.pose_solve.solve_poses` on all goals in one batch."""
    sol = solve_poses(arm, pose_goals(p, r), theta0, **options)
    steps = int(sol.first.steps.max())
    if sol.retry is not None:
        steps = max(steps, int(sol.retry.steps.max()))
    return sol.theta, steps, sol


def earlier_retry(arm, p, r, theta0, solver=POSE_SOLVER):
    """The retry before 2026-12-22, by the library's rule with 3× w_R only: the better kept."""
    goals = pose_goals(p, r)

    def motion(factor: float, idx: torch.Tensor | None) -> Trajectory:
        which = slice(None) if idx is None else idx
        weight = (1.0, 0.1 * factor)  # λ(0) stays solve_poses' 100 in the retry
        return solve_poses(
            arm, goals[which], theta0, weight=weight, solver=solver, retry=None
        ).trajectory

    run = retry_misses(motion, PoseRetry())
    steps = max(int(t.steps.max()) for t in (run.first, run.retry) if t is not None)
    return run.trajectory.final("theta"), steps, None


def pk_solve(arm, p, r, theta0):
    """pytorch-kinematics' PseudoInverseIK on the same poses."""
    import pytorch_kinematics as pk

    ik = pk.PseudoInverseIK(
        arm.chain,
        pos_tolerance=POS_TOL,
        rot_tolerance=ROT_TOL,
        retry_configs=theta0[None],
        joint_limits=arm.limits(),
    )
    sol = ik.solve(pk.Transform3d(pos=p, rot=r, dtype=torch.float64))
    return sol.solutions[:, 0], int(sol.iterations), None


def rtb_robot():
    """The iiwa14 read by roboticstoolbox from the same URDF (outside the timed solve)."""
    import roboticstoolbox as rtb

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DeprecationWarning)  # Robot.URDF, still the documented way
        return rtb.Robot.URDF(str(ASSETS / "iiwa14.urdf"))


def rtb_solve(robot, p, r, theta0):
    """roboticstoolbox's ik_LM, goal by goal."""
    q0 = theta0.numpy()
    out, iters = [], 0
    for pi, ri in zip(p.numpy(), r.numpy()):
        tep = np.eye(4)
        tep[:3, :3], tep[:3, 3] = ri, pi
        sol = robot.ik_LM(tep, q0=q0, end="end_effector")
        out.append(sol.q)
        iters = max(iters, sol.iterations)
    return torch.tensor(np.array(out), dtype=torch.float64), iters, None


#: The flange on the URDF's last link (mink's site) [m].
FLANGE = ("link7", (0.0, 0.0, 0.045))
#: mink's loop: full steps (dt = 1 s of its velocity), at most this many per goal.
MINK_ITERATIONS = 200


def mink_solve(p, r, theta0):
    """mink's differential IK goal by goal: a ``FrameTask`` on the flange's site with position
    cost 1 and orientation cost 0.1 (vanet's w_p and w_R), the joint limits, one QP (daqp) per
    step of dt = 1 from θ(0) until within 1 mm and 1° (at most :data:`MINK_ITERATIONS` steps, or
    until daqp finds the QP infeasible: the goal's answer is where the loop stands)."""
    import mink
    import mujoco

    spec = mujoco.MjSpec.from_file(str(ASSETS / "iiwa14.urdf"))
    spec.body(FLANGE[0]).add_site(name="tip", pos=list(FLANGE[1]))
    model = spec.compile()
    config = mink.Configuration(model)
    task = mink.FrameTask("tip", "site", position_cost=1.0, orientation_cost=0.1)
    limits = [mink.ConfigurationLimit(model)]
    out, iters = [], 0
    for pi, ri in zip(p.numpy(), r.numpy()):
        config.update(theta0.numpy())
        goal = np.eye(4)
        goal[:3, :3], goal[:3, 3] = ri, pi
        task.set_target(mink.SE3.from_matrix(goal))
        for k in range(MINK_ITERATIONS + 1):
            site = config.data.site("tip")
            rel = site.xmat.reshape(3, 3).T @ ri
            angle = math.acos(max(-1.0, min(1.0, (np.trace(rel) - 1) / 2)))
            if (
                np.linalg.norm(site.xpos - pi) <= POS_TOL and angle <= ROT_TOL
            ) or k == MINK_ITERATIONS:
                break
            try:
                vel = mink.solve_ik(config, [task], 1.0, "daqp", limits=limits)
            except mink.exceptions.NoSolutionFound:  # the QP is infeasible: mink's answer ends
                break
            config.integrate_inplace(vel, 1.0)
        out.append(config.q.copy())
        iters = max(iters, k)
    return torch.tensor(np.array(out), dtype=torch.float64), iters, None


def statuses(traj: Trajectory) -> dict[str, int]:
    """How many motions ended with each status."""
    return {s.value: traj.status.count(s) for s in sorted(set(traj.status))}


def failure_table(arm: ChainArm, sol, ok: torch.Tensor) -> list[str]:
    """One row per failure of a solve_poses answer: status, errors, joints at limits, retry."""
    lim = arm.limits()
    rows = [
        "| goal | status | position error [mm] | angle [°] | joints at a limit | retried "
        "(kept) | steps |",
        "|---:|---|---:|---:|---|---|---:|",
    ]
    for b in ok.logical_not().nonzero()[:, 0].tolist():
        th = sol.theta[b]
        near = ((th - lim[:, 0]) < AT_LIMIT) | ((lim[:, 1] - th) < AT_LIMIT)
        joints = ", ".join(str(j + 1) for j in near.nonzero()[:, 0].tolist()) or "none"
        again = f"yes ({'kept' if bool(sol.kept[b]) else 'first kept'})" if sol.retried[b] else "no"
        rows.append(
            f"| {b} | {sol.status[b].value} | {1000 * float(sol.distance[b]):.3g} | "
            f"{math.degrees(float(sol.angle[b])):.3g} | {joints} | {again} | "
            f"{int(sol.trajectory.steps[b])} |"
        )
    return rows


def left_short(sol, ok: torch.Tensor) -> str:
    """Which part the failures leave outside the tolerance: orientation, position or both."""
    far_p, far_r = sol.distance > POS_TOL, sol.angle > ROT_TOL
    bad = ~ok
    return (
        f"orientation only {int((bad & far_r & ~far_p).sum())}, position only "
        f"{int((bad & far_p & ~far_r).sum())}, both {int((bad & far_p & far_r).sum())}"
    )


def main(argv: list[str] | None = None) -> int:
    """Measure every solver on the same B goals and write the results file."""
    p = parser("poses", __doc__, extra="bench")
    p.add_argument("b", nargs="?", type=int, default=1024, help="goals (default 1024)")
    args = p.parse_args(argv)
    need("roboticstoolbox", "bench", "poses")
    b = args.b
    torch.set_num_threads(1)
    arm = ChainArm.from_urdf("iiwa14.urdf", planar=False, orientation=True)
    lim = arm.limits()
    p, r = goals_of(arm, b, SEED)
    theta0 = torch.tensor(THETA0, dtype=torch.float64)
    robot = rtb_robot()
    head = (
        "vanet `solve_poses`, defaults (w_R = 0.1 N·m/rad, one retry from θ(0) at 3× w_R and "
        "3× λ(0)), eager (solver.backend: eager)"
    )
    eager = dataclasses.replace(POSE_SOLVER, backend="eager")
    compiled = dataclasses.replace(POSE_SOLVER, backend="compiled")
    vanet_solve(arm, p[:2], r[:2], theta0, solver=compiled)  # compiles (or loads) its kernel
    solvers = {
        head: lambda: vanet_solve(arm, p, r, theta0, solver=eager),
        COMPILED: lambda: vanet_solve(arm, p, r, theta0, solver=compiled),
        "vanet, the earlier retry (3× w_R only), compiled": lambda: earlier_retry(
            arm, p, r, theta0, compiled
        ),
        "vanet, no retry (w_R = 0.1), compiled": lambda: vanet_solve(
            arm, p, r, theta0, solver=compiled, retry=None
        ),
        "vanet, no retry, w_R = 0.3, compiled": lambda: vanet_solve(
            arm, p, r, theta0, solver=compiled, retry=None, weight=(1.0, 0.3)
        ),
        "vanet, no retry, w_R = 0.1, schedule floor 1e-5 (the earlier default), compiled": lambda: (
            vanet_solve(arm, p, r, theta0, solver=compiled, retry=None, min_distance=1e-5)
        ),
        "pytorch-kinematics PseudoInverseIK (pose)": lambda: pk_solve(arm, p, r, theta0),
        "roboticstoolbox ik_LM (pose; random restarts after a miss)": lambda: rtb_solve(
            robot, p, r, theta0
        ),
        "mink solve_ik loop (pose; daqp QP, one goal at a time)": lambda: mink_solve(p, r, theta0),
    }
    loads, rows, extra, tables = [os.getloadavg()[0]], [], "", ""
    for label, solve in solvers.items():
        print(label, file=sys.stderr)
        t, c = time.perf_counter(), time.process_time()
        theta, iters, sol = solve()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        loads.append(os.getloadavg()[0])
        dist, ang, outside = judge(arm, theta, p, r)
        ok = (dist <= POS_TOL) & (ang <= ROT_TOL) & ~outside
        rows.append((label, ok, dist, ang, outside, cpu, wall, iters))
        if sol is None:
            continue
        lo, hi = lim.unbind(-1)
        held = bool(((sol.trajectory.theta >= lo) & (sol.trajectory.theta <= hi)).all())
        start = bool(torch.allclose(sol.trajectory.theta[:, 0], theta0, rtol=0, atol=1e-12))
        extra += (
            f"- {label}: every joint within its limits at every step of every path: {held}; "
            f"every path starts at θ(0): {start}; statuses of the answers "
            f"{statuses(sol.trajectory)}; the failures leave {left_short(sol, ok)}; "
            f"failures {ok.logical_not().nonzero()[:, 0].tolist()}.\n"
        )
        if sol.retry is not None:
            first = (sol.first.final("theta"), sol.first)
            d1, a1, o1 = judge(arm, first[0], p, r)
            ok1 = (d1 <= POS_TOL) & (a1 <= ROT_TOL) & ~o1
            extra += (
                f"  - its first motions: {int(ok1.sum())} of {b} within 1 mm and 1°, statuses "
                f"{statuses(sol.first)}; {int(sol.retried.sum())} retried, the retry's answer "
                f"kept for {int(sol.kept.sum())} (better by max(mm / 1, ° / 1)); the retry's "
                f"statuses {statuses(sol.retry)}.\n"
            )
        if label in (head, "vanet, no retry (w_R = 0.1), compiled") and not bool(ok.all()):
            tables += f"\n### Failures: {label}\n\n" + "\n".join(failure_table(arm, sol, ok))
            tables += "\n"
    held_out = ""
    for seed in HELD_OUT:  # held out: the defaults on goals of other seeds
        print(f"held out: seed {seed}", file=sys.stderr)
        hp, hr = goals_of(arm, b, seed)
        c = time.process_time()
        theta, _, sol = vanet_solve(arm, hp, hr, theta0, solver=compiled)
        cpu = time.process_time() - c
        dist, ang, outside = judge(arm, theta, hp, hr)
        ok = (dist <= POS_TOL) & (ang <= ROT_TOL) & ~outside
        held_out += (
            f"- Held out (the retry's rule was chosen on seeds 2026, 2027, 7 and 11): {COMPILED} on "
            f"{len(hp)} goals of seed {seed}: {100 * float(ok.double().mean()):.1f}% within 1 mm "
            f"and 1° ({int(sol.retried.sum())} retried, {int(sol.kept.sum())} retry answers "
            f"kept), {int(outside.sum())} outside the limits, {1000 * cpu / len(hp):.1f} ms CPU "
            f"per goal; failures {ok.logical_not().nonzero()[:, 0].tolist()}.\n"
        )
    loads.append(os.getloadavg()[0])
    base = rows[0][5]
    lines = [
        "| solver | success (≤ 1 mm and ≤ 1°, in limits) | CPU per goal [ms] | CPU vs vanet | "
        "wall [s] | iterations (slowest) | outside limits | median error [mm, °] |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for label, ok, dist, ang, outside, cpu, wall, iters in rows:
        lines.append(
            f"| {label} | {100 * float(ok.double().mean()):.1f}% | {1000 * cpu / b:.2f} | "
            f"{cpu / base:.2f} | {wall:.1f} | {iters} | {int(outside.sum())} | "
            f"{1000 * float(dist.median()):.3g}, {math.degrees(float(ang.median())):.3g} |"
        )
    note = (
        "# Pose goals on the iiwa14: vanet vs PseudoInverseIK and ik_LM\n\n"
        f"`python benchmarks/poses.py {b}` on {platform.processor() or platform.machine()}, torch "
        f"{torch.__version__}, one thread, float64, load average {min(loads):.1f}-{max(loads):.1f} "
        f"on {os.cpu_count()} cores (shared with other work: compare the ratios, measured in one "
        f"run). {b} goals: flange poses of postures uniform within the limits (seed {SEED}); "
        f"θ(0) = {list(THETA0)} rad for every solver and every vanet motion (the retry "
        "included); success by vanet's FK. vanet's iterations: accepted steps of the longest "
        "motion. The first vanet row runs the eager loop, every other vanet row (and the "
        "held-out seeds) the compiled kernel of the same structure, warm (its compile before "
        "the timings); both end at the flow's rest (solver.stop: rest, the default).\n\n"
    )
    out = write_results(
        "poses", [note + "\n".join(lines) + "\n", extra + held_out + tables], args.out
    )
    print(out.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main())
