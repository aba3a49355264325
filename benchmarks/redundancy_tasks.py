"""The tasks, goal sets and scenes of ``benchmarks/redundancy.py``, and the best achievable answers.

Hold tasks (the end-effector to a goal while a secondary point keeps coordinates of its start):

- ``hold-planar``: the 5-link arm of Fig. 1 (0.4 m links, |θ_j| <= π); joint 3's point keeps
  its start position (x, y);
- ``elbow-height``: the KUKA iiwa 14 (``vanet/assets/iiwa14.urdf``); the elbow (joint 4) keeps its
  start height z;
- ``elbow-position``: the iiwa 14; the elbow keeps its start position (x, y, z).

Each element has its own start θ(0): the shipped configs' start (Figs. 8-10's 0.3 rad at every
joint; ``configs/iiwa14_pose.yaml``'s [0, 0.5, 0, -1.2, 0, 0.8, 0]) plus a uniform perturbation of
at most 0.3 rad per joint, and its own goal: the end-effector of a goal posture, uniform within the
middle 80 % of every joint's range. (From starts spread over the whole range even the end-effector
alone ends in a limit trap on 5 % of the planar goals: ``docs/generation.md``'s local minima.) Half the elements are
*exact*: their goal posture keeps the joints that move the secondary point at θ(0) (joints 1-2:
both the planar joint 3 and the iiwa elbow depend on θ1, θ2 only; for the elbow height only θ2),
so the secondary task can be met exactly at the goal; the other half are *free* (any posture),
where the best achievable secondary error is an optimiser's (:func:`best_achievable`).

Clutter tasks (the end-effector to a goal, no link ever inside an obstacle):

- ``clutter-planar``: the 5-link arm, 1-3 circles (radius 0.08-0.15 m) across the straight line
  from the end-effector's start to its goal (centres on it at 25-75 % of the way, offset by at
  most half a radius); the start arm and a goal posture clear every circle by 3 cm;
- ``clutter-iiwa``: ``benchmarks/scenes3d.py``'s scenes (three spheres, link capsules of radius
  5 cm, the configs' θ(0), a collision-free goal posture).
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import torch
from scipy.optimize import minimize

from vanet.arms import PlanarArm
from vanet.arms.chain import ChainArm
from vanet.arms.virtual import VirtualPoint
from vanet.planning.obstacles import Circle, Sphere, link_distances

ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "vanet" / "assets"
F64 = torch.float64
IIWA_START = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], dtype=F64)


@dataclasses.dataclass
class Setup:
    """An arm with a secondary point: the kinematics every method uses.

    Attributes:
        name: The task's name.
        arm: vanet's model.
        urdf: The same arm's URDF (mink).
        secondary: The held point (None in clutter).
        axes: (l,) 0/1 the held coordinates.
        kept: Joints (0-based) that fix the held coordinates in an exact goal posture.
        clutter: ``planar`` or ``iiwa`` for the clutter tasks, else None.
    """

    name: str
    arm: PlanarArm | ChainArm
    urdf: Path
    secondary: VirtualPoint | None
    axes: torch.Tensor
    kept: tuple[int, ...] = ()
    clutter: str | None = None
    link_radius: float = 0.0

    @property
    def end(self) -> VirtualPoint:
        """The end-effector."""
        return VirtualPoint(self.arm.n_joints)

    @property
    def limits(self) -> torch.Tensor:
        """(m, 2) joint limits [rad]."""
        return self.arm.limits().to(F64)

    def ends(self, theta: torch.Tensor) -> torch.Tensor:
        """End-effector positions (B, l) [m]."""
        return self.arm.points(theta, [self.end])[:, 0]

    def held(self, theta: torch.Tensor) -> torch.Tensor:
        """The secondary point's held coordinates (B, l) [m] (zero where not held)."""
        assert self.secondary is not None
        return self.arm.points(theta, [self.secondary])[:, 0] * self.axes

    def axes_world(self) -> torch.Tensor:
        """(3,) the held world axes (a planar arm's plane is z = 0)."""
        a = self.axes
        return torch.cat((a, a.new_zeros(1))) if a.shape[0] == 2 else a

    def task(self, goal: torch.Tensor, hold: torch.Tensor):
        """The classic methods' task function θ -> (e1, J1, e2, J2, None) for a hold task."""
        pts = [self.end, self.secondary]

        def f(theta: torch.Tensor):
            x, J = self.arm.points(theta, pts), self.arm.jacobian(theta, pts)
            sel = self.axes.bool()
            e2 = (hold - x[:, 1] * self.axes)[:, sel]
            return goal - x[:, 0], J[:, 0], e2, J[:, 1][:, sel], None

        return f

    def chain(self, theta: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Joint positions (B, m + 1, p) [m] and their Jacobians (B, m + 1, p, m)."""
        m = self.arm.n_joints
        pts = [VirtualPoint.joint(j) for j in range(2, m + 1)] + [self.end]
        joints = self.arm.joint_positions(theta)
        jac = self.arm.jacobian(theta, pts)
        return joints, torch.cat((torch.zeros_like(jac[:, :1]), jac), 1)


def setup(name: str) -> Setup:
    """The task ``name`` (one of :data:`TASKS`)."""
    if name in ("hold-planar", "clutter-planar"):
        arm: PlanarArm | ChainArm = PlanarArm.uniform(5, 0.4)
        urdf = ASSETS / "planar5.urdf"
    else:
        arm = ChainArm.from_urdf("iiwa14.urdf", planar=False)
        urdf = ASSETS / "iiwa14.urdf"
    if name == "hold-planar":
        return Setup(name, arm, urdf, VirtualPoint.joint(3), torch.ones(2, dtype=F64), (0, 1))
    if name == "elbow-height":
        axes = torch.tensor([0.0, 0.0, 1.0], dtype=F64)
        return Setup(name, arm, urdf, VirtualPoint.joint(4), axes, (1,))
    if name == "elbow-position":
        return Setup(name, arm, urdf, VirtualPoint.joint(4), torch.ones(3, dtype=F64), (0, 1))
    kind = "planar" if name == "clutter-planar" else "iiwa"
    radius = 0.0 if kind == "planar" else 0.05
    return Setup(name, arm, urdf, None, torch.ones(0, dtype=F64), (), kind, radius)


TASKS = ("hold-planar", "elbow-height", "elbow-position", "clutter-planar", "clutter-iiwa")


@dataclasses.dataclass
class GoalSet:
    """B elements of a task.

    Attributes:
        theta0: (B, m) starts [rad]; goal_posture: (B, m) a posture at the goal [rad].
        goals: (B, l) end-effector goals [m].
        exact: (B,) the goal allows the secondary task exactly (hold tasks).
        centers, radii: (B, O, p), (B, O) the obstacles (clutter tasks; radius 0 = no obstacle).
    """

    theta0: torch.Tensor
    goal_posture: torch.Tensor
    goals: torch.Tensor
    exact: torch.Tensor
    centers: torch.Tensor | None = None
    radii: torch.Tensor | None = None

    def obstacles(self, b: int) -> list:
        """Element ``b``'s obstacles as library objects (:class:`Circle` or :class:`Sphere`)."""
        assert self.centers is not None and self.radii is not None
        out = []
        for c, r in zip(self.centers[b], self.radii[b]):
            if float(r) > 0:
                cls = Circle if c.shape[0] == 2 else Sphere
                out.append(cls(tuple(map(float, c)), float(r)))
        return out


PLANAR_START = torch.full((5,), 0.3, dtype=F64)
#: The largest perturbation of the configs' start [rad].
SPREAD = 0.3


def _uniform(lims: torch.Tensor, b: int, middle: float, rng: torch.Generator) -> torch.Tensor:
    lo, hi = lims[:, 0], lims[:, 1]
    u = torch.rand(b, lims.shape[0], generator=rng, dtype=F64)
    return lo + (hi - lo) * (0.5 - middle / 2 + middle * u)


def start_postures(s: Setup, b: int, rng: torch.Generator) -> torch.Tensor:
    """(b, m) the configs' start plus a uniform perturbation of at most :data:`SPREAD` [rad]."""
    base = PLANAR_START if s.arm.n_joints == 5 else IIWA_START
    return base + SPREAD * (2 * torch.rand(b, base.shape[0], generator=rng, dtype=F64) - 1)


def goal_set(s: Setup, b: int, seed: int) -> GoalSet:
    """``b`` elements of task ``s`` from ``seed`` (the tuning and the held-out sets differ by it)."""
    rng = torch.Generator().manual_seed(seed)
    if s.clutter == "planar":
        return _planar_scenes(s, b, rng)
    if s.clutter == "iiwa":
        return _iiwa_scenes(s, b, rng)
    theta0 = start_postures(s, b, rng)
    posture = _uniform(s.limits, b, 0.8, rng)
    exact = torch.arange(b) % 2 == 0
    for j in s.kept:
        posture[exact, j] = theta0[exact, j]
    return GoalSet(theta0, posture, s.ends(posture), exact)


def _planar_scenes(s: Setup, b: int, rng: torch.Generator) -> GoalSet:
    arm = s.arm
    starts, postures, centers, radii = [], [], [], []
    while len(starts) < b:
        th0 = start_postures(s, 1, rng)
        post = _uniform(s.limits, 1, 0.8, rng)
        x0, g = s.ends(th0)[0], s.ends(post)[0]
        line = g - x0
        if float(line.norm()) < 0.5:
            continue
        k = int(torch.randint(1, 4, (1,), generator=rng))
        normal = torch.stack((-line[1], line[0])) / line.norm()
        t = 0.25 + 0.5 * (torch.arange(k, dtype=F64) + torch.rand(k, generator=rng, dtype=F64)) / k
        r = 0.08 + 0.07 * torch.rand(k, generator=rng, dtype=F64)
        off = (torch.rand(k, generator=rng, dtype=F64) - 0.5) * r
        c = x0 + t[:, None] * line + off[:, None] * normal
        obs = [Circle(tuple(map(float, ci)), float(ri)) for ci, ri in zip(c, r)]
        gaps = [float((c[i] - c[j]).norm() - r[i] - r[j]) for i in range(k) for j in range(i)]
        base = float((c.norm(dim=-1) - r).min())
        clear0 = float(link_distances(arm.joint_positions(th0), obs).min())
        clear1 = float(link_distances(arm.joint_positions(post), obs).min())
        if min(gaps, default=1.0) > 0.02 and base > 0.1 and min(clear0, clear1) > 0.03:
            starts.append(th0[0])
            postures.append(post[0])
            centers.append(torch.cat((c, torch.zeros(3 - k, 2, dtype=F64))))
            radii.append(torch.cat((r, torch.zeros(3 - k, dtype=F64))))
    post = torch.stack(postures)
    return GoalSet(
        torch.stack(starts), post, s.ends(post), torch.zeros(b, dtype=torch.bool),
        torch.stack(centers), torch.stack(radii),
    )  # fmt: skip


def _iiwa_scenes(s: Setup, b: int, rng: torch.Generator) -> GoalSet:
    import scenes3d

    centers, radii = scenes3d.layouts(s.arm, b, rng)
    goals = scenes3d.goals(s.arm, centers, radii, rng)
    theta0 = IIWA_START.expand(b, 7).clone()
    return GoalSet(theta0, theta0, goals, torch.zeros(b, dtype=torch.bool), centers, radii)


def best_achievable(s: Setup, gs: GoalSet, starts: int = 3, seed: int = 0) -> torch.Tensor:
    """(B,) the smallest secondary error [m] a posture at the goal allows (exact elements: 0).

    SLSQP (scipy) on ½ |S (x2(θ) − x2(θ(0)))|² with the goal as an equality constraint and the
    joint limits as bounds, from θ(0), the goal posture and ``starts`` random postures; the best
    answer whose end-effector is within 1e-6 m of the goal.
    """
    rng = np.random.default_rng(seed)
    lims = s.limits.numpy()
    out = torch.zeros(len(gs.goals), dtype=F64)
    hold = s.held(gs.theta0)
    sel = s.axes.bool()
    pts = [s.end, s.secondary]
    for b in torch.nonzero(~gs.exact)[:, 0].tolist():
        goal, target = gs.goals[b], hold[b][sel]

        def kin(th):
            t = torch.from_numpy(th)[None]
            return s.arm.points(t, pts)[0], s.arm.jacobian(t, pts)[0]

        def f(th, target=target):
            x, J = kin(th)
            e = x[1][sel] - target
            return 0.5 * float(e @ e), (J[1][sel].T @ e).numpy()

        def gap(th, goal=goal):
            return (kin(th)[0][0] - goal).numpy()

        cons = {"type": "eq", "fun": gap, "jac": lambda th: kin(th)[1][0].numpy()}
        tries = [gs.theta0[b].numpy(), gs.goal_posture[b].numpy()]
        tries += [
            lims[:, 0] + (lims[:, 1] - lims[:, 0]) * rng.random(len(lims)) for _ in range(starts)
        ]
        best = math.inf
        for x0 in tries:
            res = minimize(f, x0, jac=True, method="SLSQP", bounds=lims, constraints=[cons],
                           options={"maxiter": 300, "ftol": 1e-14})  # fmt: skip
            x, _ = kin(res.x)
            if float((x[0] - goal).norm()) < 1e-6:
                best = min(best, math.sqrt(2 * f(res.x)[0]))
        out[b] = best
    return out
