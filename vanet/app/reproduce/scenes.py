"""Random scenes of the kinds the paper pictures but does not print (Figs. 8, 9, 10, 14).

Where the goal, the start or the obstacles of a figure are vanet's choice, one pictured scene that
passes or fails is an anecdote: the report also runs the figure's config on a family of random
scenes of the same kind and gives the fraction in which each claim holds. Scene k of a family is
drawn by ``torch.Generator().manual_seed(k)`` alone, so any scene can be rebuilt from its seed
(:func:`scene`), and the quick run's scenes are the full run's first ones.

Each kind draws what the figure leaves open and keeps the rest of its config:

* ``fig8`` (Figs. 8(a)-(d), 9): θ(0)_j uniform in [0.1, 0.5] rad (a gentle arc, as the pictured
  0.3 rad; within each joint's limits less 0.02 rad, for Fig. 9's tight ones), and G uniform in the
  part of the annulus 0.3 m <= |G| <= 0.8 m (within joint 3's reach, which Fig. 8(b) sends there
  too) at 90°-150° from the x axis: across the base's vertical from the start, as the pictured
  G = (−0.2, 0.6) m at 108°.
* ``fig10`` (Fig. 10): the figure's θ(0); three circles of radius 0.1-0.2 m, centres 0.45-1.8 m from
  the base, clear of each other and of the initial arm by 0.05 m; G the end-effector of a random
  posture (the fixed joints at θ(0)) whose links clear the circles by 0.05 m, so that a
  collision-free posture at G exists (the construction of ``benchmarks/planning.py``).
* ``fig14`` (Fig. 14): θ(0) the pictured (−0.5, 0.4, 0.4, 0.4, 0.4) rad plus U[−0.2, 0.2] per joint,
  and G uniform in 0.4 m <= |G| <= 0.8 m at 45°-135°: above the base, as the pictured
  G = (0.3, 0.6) m at 63°. Fig. 14(a) sends joint 3, the end of link 2, to G too, and joint 3
  reaches 0.8 m: :func:`fig14_witness` gives every such G a posture with joint 3 and the
  end-effector on it (links 3-5 an equilateral triangle), so each goal is reachable by
  construction. (Earlier versions drew |G| up to 1.1 m: 12 of 20 goals were out of joint 3's reach.)
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from typing import Any

import torch

F64 = torch.float64
#: [m] clearance of the Fig. 10 scene construction.
MARGIN = 0.05


@dataclasses.dataclass(frozen=True)
class Scene:
    """What a scene sets: the start, the goal of the goal points, the obstacles (None: keep)."""

    theta0: tuple[float, ...] | None = None
    goal: tuple[float, ...] | None = None
    obstacles: tuple | None = None


def _uniform(rng: torch.Generator, lo: float, hi: float, n: int = 1) -> torch.Tensor:
    return lo + (hi - lo) * torch.rand(n, generator=rng, dtype=F64)


def _annulus(rng: torch.Generator, r: tuple[float, float], deg: tuple[float, float]) -> tuple:
    """A point uniform in area in the annulus sector (radii [m], angles [°])."""
    radius = math.sqrt(float(_uniform(rng, r[0] ** 2, r[1] ** 2)))
    angle = math.radians(float(_uniform(rng, *deg)))
    return (radius * math.cos(angle), radius * math.sin(angle))


def fig8(cfg: Any, rng: torch.Generator) -> Scene:
    """A start and a goal of the kind of Figs. 8 and 9."""
    limits = cfg.arm.build().limits()
    theta0 = [float(_uniform(rng, 0.1, min(0.5, float(hi) - 0.02))) for hi in limits[:, 1]]
    return Scene(tuple(theta0), _annulus(rng, (0.3, 0.8), (90.0, 150.0)))


def fig10(cfg: Any, rng: torch.Generator) -> Scene:
    """Three circles and a goal reachable among them, of the kind of Fig. 10."""
    from vanet.planning.obstacles import Circle, link_distances

    arm = cfg.arm.build()
    theta0 = cfg.initial_posture()
    start = arm.joint_positions(theta0[None])
    while True:
        rad = _uniform(rng, 0.1, 0.2, 3)
        dist = _uniform(rng, 0.45, 1.8, 3)
        ang = _uniform(rng, 0.0, 2 * math.pi, 3)
        circles = [
            Circle((float(d * a.cos()), float(d * a.sin())), float(r))
            for d, a, r in zip(dist, ang, rad)
        ]
        gaps = [
            math.dist(a.center, b.center) - a.radius - b.radius
            for i, a in enumerate(circles)
            for b in circles[:i]
        ]
        if min(gaps) > MARGIN and float(link_distances(start, circles).min()) > MARGIN:
            break
    lims = arm.limits().to(F64)
    fixed = [j - 1 for j in cfg.generation.fixed]
    while True:
        theta = lims[:, 0] + (lims[:, 1] - lims[:, 0]) * torch.rand(
            arm.n_joints, generator=rng, dtype=F64
        )
        theta[fixed] = theta0[fixed]
        joints = arm.joint_positions(theta[None])
        if float(link_distances(joints, circles).min()) > MARGIN:
            goal = tuple(float(x) for x in joints[0, -1])
            return Scene(None, goal, tuple(circles))


#: [m] the radii of the Fig. 14 goals: 0.8 m is joint 3's reach (links 1 and 2 of 0.4 m).
FIG14_RADII = (0.4, 0.8)


def fig14(cfg: Any, rng: torch.Generator) -> Scene:
    """A start and a goal of the kind of Fig. 14, the goal within joint 3's reach."""
    base = (-0.5, 0.4, 0.4, 0.4, 0.4)
    theta0 = tuple(float(t + _uniform(rng, -0.2, 0.2)) for t in base)
    return Scene(theta0, _annulus(rng, FIG14_RADII, (45.0, 135.0)))


def fig14_witness(goal: tuple[float, float], lengths: tuple[float, ...]) -> torch.Tensor:
    """(5,) a posture [rad] of the five-link arm with joint 3 and the end-effector both at ``goal``.

    Joint 3 by the two-link inverse kinematics of links 1, 2 (elbow up); links 3-5 an equilateral
    triangle back to it (θ4 = θ5 = 2π/3), which needs links 3-5 of equal length. Raises
    ValueError where joint 3 cannot reach ``goal``.
    """
    l1, l2, l3, l4, l5 = lengths
    if not math.isclose(l3, l4) or not math.isclose(l4, l5):
        raise ValueError(f"links 3-5 must have one length for the triangle, got {lengths[2:]}")
    r = math.hypot(*goal)
    if not abs(l1 - l2) <= r <= l1 + l2:
        raise ValueError(f"joint 3 reaches {abs(l1 - l2):g} to {l1 + l2:g} m, the goal is {r:g} m")
    c2 = (r * r - l1 * l1 - l2 * l2) / (2 * l1 * l2)
    t2 = -math.acos(max(-1.0, min(1.0, c2)))
    t1 = math.atan2(goal[1], goal[0]) - math.atan2(l2 * math.sin(t2), l1 + l2 * math.cos(t2))
    third = 2 * math.pi / 3
    return torch.tensor([t1, t2, 0.0, third, third], dtype=F64)


#: The scene kinds by name.
SCENES: dict[str, Callable[[Any, torch.Generator], Scene]] = {
    "fig8": fig8,
    "fig10": fig10,
    "fig14": fig14,
}


def scene(kind: str, cfg: Any, seed: int) -> Scene:
    """Scene ``seed`` of the family ``kind`` for the figure's config ``cfg``."""
    return SCENES[kind](cfg, torch.Generator().manual_seed(seed))


def apply(cfg: Any, sc: Scene) -> Any:
    """``cfg`` with the scene's start, goal and obstacles (a generation or a control config)."""
    out = cfg if sc.theta0 is None else dataclasses.replace(cfg, theta0=sc.theta0)
    if hasattr(cfg, "generation"):
        gen = cfg.generation
        planners = tuple(
            pc if pc.goal is None or sc.goal is None else dataclasses.replace(pc, goal=sc.goal)
            for pc in gen.planners
        )
        gen = dataclasses.replace(gen, planners=planners)
        if sc.obstacles is not None:
            gen = dataclasses.replace(gen, obstacles=sc.obstacles)
        return dataclasses.replace(out, generation=gen)
    ctl = cfg.control
    subs = tuple(
        s
        if isinstance(s.target, str) or sc.goal is None
        else dataclasses.replace(s, target=sc.goal)
        for s in ctl.subsystems
    )
    return dataclasses.replace(out, control=dataclasses.replace(ctl, subsystems=subs))
