"""Pose goals on the iiwa14: vanet's generation flow with the pose error against two IK peers.

The goals are the flange poses (position and orientation) of B postures drawn uniformly within the
joint limits (seeded), so every goal is reachable. Every solver starts from the same θ(0) and is
judged by vanet's own forward kinematics: success is the flange within 1 mm and 1° of the goal.

- vanet: the generation mode with one pose subsystem per goal, W = diag(1 N/m, w_R) with w_R = 0.1
  and 0.3 N·m/rad, each part divided by its own distance (:class:`vanet.pose.PosePlanner`),
  λ(0) = 100, the generator's
  other defaults, tolerance 1e-3 on the 6-vector pose error (1 mm and 0.057°); the subsystems are
  the library's :class:`vanet.pose.PoseGroup` (the flow sees the pose error e and J̃ in place of
  X* − X and J_v), as ``vanet generate`` builds them on pose coordinates. A third row restarts the
  elements the w_R = 0.1 run did not converge (its own status) once from θ(0) at w_R = 0.3.
- pytorch-kinematics ``PseudoInverseIK``: position and orientation weights 1, tolerances 1 mm and
  1°, the one retry configuration θ(0), joint limits enforced (its default).
- roboticstoolbox ``ik_LM`` (Levenberg-Marquardt, C++), its defaults (tol 1e-6 on the residual,
  joint limits on, up to 100 searches from random starts after a failure), one goal at a time.

    python benchmarks/poses.py [B]       # B = 1024 by default; writes benchmarks/results/poses.md
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import torch

from vanet import rotations as so3
from vanet.arms.chain import ASSETS, ChainArm
from vanet.generation import Generator, SolverConfig, Status
from vanet.planning import PosePlanner
from vanet.pose import PoseGroup
from vanet.virtual import VirtualPoint

ROOT = Path(__file__).resolve().parents[1]
OUT = Path(os.environ.get("POSES_OUT", ROOT / "benchmarks" / "results" / "poses.md"))
SEED = 2026
THETA0 = (0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0)
POS_TOL, ROT_TOL = 1e-3, math.radians(1.0)
EE = VirtualPoint(7)


def judge(arm: ChainArm, theta: torch.Tensor, p: torch.Tensor, r: torch.Tensor):
    """Position error [m], angle [rad] and outside-the-limits flags of postures (B, 7)."""
    pos, rot = arm.frames(theta, [EE])
    dist = (pos[:, 0] - p).norm(dim=-1)
    ang = so3.angle(rot[:, 0].mT @ r)
    lim = arm.limits()
    outside = ((theta < lim[:, 0]) | (theta > lim[:, 1])).any(-1)
    return dist, ang, outside


def vanet_solve(arm, p, r, theta0, w_r: float):
    """One pose subsystem per goal, all goals in one batch; orientation weight ``w_r`` [N·m/rad]."""
    goals = torch.cat((p, so3.log(r)), -1)  # (B, 6): the targets in pose coordinates
    group = PoseGroup(arm, [EE], [PosePlanner(goals, weight=(1.0, w_r))])
    gen = Generator([group], arm.limits(), SolverConfig(tol=1e-3, lambda0=100.0))
    traj = gen.run(theta0.expand(p.shape[0], -1))
    return traj.theta[:, -1], int(traj.steps.max()), traj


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


def main(b: int = 1024) -> int:
    """Measure every solver on the same B goals and write the results file."""
    torch.set_num_threads(1)
    arm = ChainArm.from_urdf("iiwa14.urdf", planar=False, orientation=True)
    lim = arm.limits()
    gen = torch.Generator().manual_seed(SEED)
    draw = lim[:, 0] + torch.rand(b, 7, generator=gen, dtype=torch.float64) * (
        lim[:, 1] - lim[:, 0]
    )
    p, r = (t[:, 0] for t in arm.frames(draw, [EE]))
    theta0 = torch.tensor(THETA0, dtype=torch.float64)
    robot = rtb_robot()
    solvers = {
        "vanet generation, pose error (w_R = 0.1 N·m/rad)": lambda: vanet_solve(
            arm, p, r, theta0, 0.1
        ),
        "vanet generation, pose error (w_R = 0.3 N·m/rad)": lambda: vanet_solve(
            arm, p, r, theta0, 0.3
        ),
        "pytorch-kinematics PseudoInverseIK (pose)": lambda: pk_solve(arm, p, r, theta0),
        "roboticstoolbox ik_LM (pose)": lambda: rtb_solve(robot, p, r, theta0),
    }
    loads, rows, extra = [os.getloadavg()[0]], [], ""
    for label, solve in solvers.items():
        print(label, file=sys.stderr)
        t, c = time.perf_counter(), time.process_time()
        theta, iters, traj = solve()
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        loads.append(os.getloadavg()[0])
        dist, ang, outside = judge(arm, theta, p, r)
        ok = (dist <= POS_TOL) & (ang <= ROT_TOL) & ~outside
        rows.append((label, ok, dist, ang, outside, cpu, wall, iters))
        if len(rows) == 1:
            first_theta, first_traj = theta, traj
        if traj is not None:
            lo, hi = lim.unbind(-1)
            held = bool(((traj.theta >= lo) & (traj.theta <= hi)).all())
            statuses = {s.value: traj.status.count(s) for s in set(traj.status)}
            extra += (
                f"- {label}: every joint within its limits at every step of every path: {held}; "
                f"statuses {statuses}; failures {ok.logical_not().nonzero()[:, 0].tolist()}.\n"
            )
    # vanet with one restart: the elements the w_R = 0.1 run did not converge (its own status),
    # again from θ(0) at w_R = 0.3; CPU and wall times are the first run's plus the restart's.
    first = rows[0]
    theta = first_theta.clone()
    again = torch.tensor([st is not Status.CONVERGED for st in first_traj.status])
    t, c = time.perf_counter(), time.process_time()
    if again.any():
        theta[again] = vanet_solve(arm, p[again], r[again], theta0, 0.3)[0]
    wall, cpu = time.perf_counter() - t + first[6], time.process_time() - c + first[5]
    dist, ang, outside = judge(arm, theta, p, r)
    ok = (dist <= POS_TOL) & (ang <= ROT_TOL) & ~outside
    label = "vanet, w_R = 0.1, unconverged elements restarted once at w_R = 0.3"
    rows.insert(2, (label, ok, dist, ang, outside, cpu, wall, first[7]))
    extra += (
        f"- {label}: {int(again.sum())} elements restarted; failures "
        f"{ok.logical_not().nonzero()[:, 0].tolist()}.\n"
    )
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
        f"θ(0) = {list(THETA0)} rad for every solver; success by vanet's FK.\n\n"
    )
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(note + "\n".join(lines) + "\n\n" + extra)
    print(OUT.read_text())
    return 0


if __name__ == "__main__":
    sys.exit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 1024))
