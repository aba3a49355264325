"""The runs of the figures as the checks read them: motions (generation, control), training, comparisons.

Each kind of run has a function of its config that runs it through the library, one that lists its
measured numbers and one that draws its picture.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import torch

from vanet.app.reproduce.rest_point import rest_errors
from vanet.app.reproduce.results import Number, fmt
from vanet.viz import planar_plots as viz


@dataclasses.dataclass(frozen=True)
class Motion:
    """A generated (Sec. III) or controlled (Sec. IV) motion of one arm, T rows.

    Attributes:
        method: ``generation`` or ``control``.
        time: (T,) the time variable s, or the time t [s].
        theta: (T, m) joint angles [rad].
        joints: (T, m + 1, 2) base, joint and end-effector positions [m].
        points: (T, n, l) virtual end-points [m].
        targets: (n, l) the desired virtual end-points at the end [m].
        goal: (n,) which points have a goal of their own (not ``hold`` or ``base``).
        labels: The points' names.
        links: The link each point lies on.
        limits: (m, 2) joint limits [rad].
        fixed: The fixed joints (1-based), (26).
        obstacles: The obstacles of the task space (:mod:`vanet.planning.obstacles`).
        status: How the motion ended.
        steps: Accepted integration steps.
        energy: (T,) V (9) or H (34).
        dtheta: (T, m) joint velocities [rad/s] of a controlled motion, else None.
        raw: The library's result (:class:`~vanet.generation.Trajectory` of one element or
            :class:`~vanet.control.ControlResult`), or None for an element of a scene family.
        arm: The arm (:class:`~vanet.arms.PlanarArm`).
        vpoints: The virtual points (:class:`~vanet.arms.virtual.VirtualPoint`), in ``labels`` order.
        reference: The motion of the same scene without what the figure adds (Fig. 8(d)'s without
            the base pull is Fig. 8(a)'s), for the checks that compare with it; or None.
        weights: (n, l) the diagonals of W^k of a controlled motion [N/m], else None.
    """

    method: str
    time: torch.Tensor
    theta: torch.Tensor
    joints: torch.Tensor
    points: torch.Tensor
    targets: torch.Tensor
    goal: torch.Tensor
    labels: tuple[str, ...]
    links: tuple[int, ...]
    limits: torch.Tensor
    fixed: tuple[int, ...]
    obstacles: tuple
    status: str
    steps: int
    energy: torch.Tensor
    dtheta: torch.Tensor | None = None
    raw: Any = None
    arm: Any = None
    vpoints: tuple = ()
    reference: Motion | None = None
    weights: torch.Tensor | None = None

    @property
    def error(self) -> torch.Tensor:
        """(n,) final distance of each point from its target [m]."""
        return (self.points[-1] - self.targets).norm(dim=-1)

    @property
    def virtual(self) -> list[int]:
        """Indices of the points without a goal of their own (``hold``/``base``)."""
        return [k for k in range(len(self.labels)) if not bool(self.goal[k])]

    @property
    def clearance(self) -> torch.Tensor:
        """(T,) smallest link-obstacle distance [m] at every row (+inf without obstacles)."""
        from vanet.planning.obstacles import clearance

        return clearance(self.joints, self.obstacles)

    def final_points(self, vpoints) -> torch.Tensor:
        """(k, l) where ``vpoints`` end in this motion's final posture [m]."""
        return self.arm.points(self.theta[-1:], list(vpoints))[0]

    def where(self) -> str:
        """When and how the motion ended: ``s = 0.366 (converged)``, ``t = 30 s (time_cap)``."""
        end = float(self.time[-1])
        when = f"s = {fmt(end)}" if self.method == "generation" else f"t = {fmt(end, 's')}"
        return f"{when} ({self.status})"


def generation_motion(cfg, traj, obstacles: tuple | None = None) -> Motion:
    """The :class:`Motion` of one element of a generated trajectory (B = 1) of ``cfg``.

    Args:
        cfg: The generation config.
        traj: One element (:meth:`~vanet.generation.Trajectory.element`).
        obstacles: The element's obstacles (default: the config's).
    """
    arm = cfg.arm.build()
    points = cfg.virtual_points()
    planners = cfg.generation.planners
    return Motion(
        method="generation",
        time=traj.s[0],
        theta=traj.theta[0],
        joints=arm.joint_positions(traj.theta[0])[..., :2],
        points=traj.points[0],
        targets=traj.targets[0, -1],
        goal=torch.tensor([pc.goal is not None for pc in planners]),
        labels=tuple(p.label(arm.n_joints) for p in points),
        links=tuple(p.link for p in points),
        limits=arm.limits().to(torch.float64),
        fixed=tuple(cfg.generation.fixed),
        obstacles=tuple(cfg.generation.obstacles) if obstacles is None else obstacles,
        status=traj.status[0].value,
        steps=int(traj.steps[0]),
        energy=traj.V[0],
        raw=traj,
        arm=arm,
        vpoints=tuple(points),
    )


def run_generation(cfg) -> Motion:
    """Run ``vanet generate``'s config and keep its (first) element."""
    from vanet.app.recipes.generate_recipe import build

    gen, theta0 = build(cfg)
    return generation_motion(cfg, gen.run(theta0).element(0))


def control_motion(cfg, result, targets=None, status=None, steps=None) -> Motion:
    """The :class:`Motion` of a controlled run of ``cfg``.

    Args:
        cfg: The control config.
        result: A :class:`~vanet.control.ControlResult` or anything with its sampled fields
            ``t, theta, dtheta, points, joints, H``.
        targets: (n, l) the desired points (default: ``result.targets``).
        status: How it ended (default: ``result.status``).
        steps: Integrator steps (default: ``result.steps``).
    """
    arm = cfg.arm.build()
    points = cfg.virtual_points()
    return Motion(
        method="control",
        time=result.t,
        theta=result.theta,
        joints=result.joints,
        points=result.points,
        targets=result.targets if targets is None else targets,
        goal=torch.tensor([not isinstance(s.target, str) for s in cfg.control.subsystems]),
        labels=tuple(p.label(arm.n_joints) for p in points),
        links=tuple(p.link for p in points),
        limits=arm.limits().to(torch.float64),
        fixed=(),
        obstacles=(),
        status=result.status if status is None else status,
        steps=result.steps if steps is None else steps,
        energy=result.H,
        dtheta=result.dtheta,
        raw=result,
        arm=arm,
        vpoints=tuple(points),
        weights=torch.tensor([s.weight for s in cfg.control.subsystems], dtype=torch.float64),
    )


def run_control(cfg) -> Motion:
    """Run ``vanet control``'s config."""
    from vanet.app.recipes.control_recipe import run_config

    return control_motion(cfg, run_config(cfg))


def motion_numbers(mo: Motion) -> list[Number]:
    """Status, steps, final errors, final posture, V or H, clearance, fixed joints."""
    gen = mo.method == "generation"
    rows = [
        Number("status", mo.status),
        Number("accepted steps", mo.steps),
        Number("final s" if gen else "final t", float(mo.time[-1]), "" if gen else "s"),
    ]
    for k in range(len(mo.labels)):
        if bool(mo.goal[k]):
            rows.append(Number(f"final error, {mo.labels[k]}", 1000 * float(mo.error[k]), "mm"))
    rows.append(Number("final posture θ", tuple(mo.theta[-1].tolist()), "rad"))
    energy = "V (9)" if gen else "H (34)"
    rows.append(Number(f"{energy} at the start", float(mo.energy[0]), "" if gen else "J"))
    rows.append(Number(f"{energy} at the end", float(mo.energy[-1]), "" if gen else "J"))
    if not gen:
        rise = float(mo.energy.diff().max())  # < 0: H fell between every two samples
        rows.append(Number("largest change of H between samples", rise, "J"))
        rest = rest_errors(mo)
        for k in range(len(mo.labels)):
            if bool(mo.goal[k]):
                rows.append(
                    Number(
                        f"rest point (δ = 0, (44), from the last sample): error, {mo.labels[k]}",
                        1000 * float(rest[k]),
                        "mm",
                    )
                )
    if mo.obstacles:
        rows.append(Number("smallest clearance", 1000 * float(mo.clearance.min()), "mm"))
    if mo.fixed:
        moved = mo.theta[:, [j - 1 for j in mo.fixed]] - mo.theta[0, [j - 1 for j in mo.fixed]]
        rows.append(Number("largest motion of a fixed joint", float(moved.abs().max()), "rad"))
    return rows


def draw_motion(mo: Motion, title: str, path: Path) -> None:
    """The motion's stick figure with its goals, virtual points and obstacles."""
    goals = mo.targets[..., :2].clone()
    goals[~mo.goal] = math.nan
    fig = viz.stick_figure(
        mo.joints,
        points=mo.points[..., :2] if mo.virtual else None,
        goals=goals,
        obstacles=[(*o.center, o.radius) for o in mo.obstacles if o.type == "circle"],
        title=f"{title}: {mo.status}",
        path=path,
    )
    plt.close(fig)


# ----------------------------------------------------------------------------------------------
# Fig. 6: training


@dataclasses.dataclass(frozen=True)
class Training:
    """The runs of a ``compare:`` training config (Fig. 6).

    Attributes:
        runs: Network kind -> :class:`~vanet.training.backprop.TrainResult`.
        lengths: The true link lengths [m].
        patterns: The number of teaching postures N.
        name: The config's name.
        alternative: The runs of another reading of the same figure (drawn beside), or None.
    """

    runs: dict
    lengths: tuple[float, ...]
    patterns: int
    name: str = ""
    alternative: Training | None = None


def run_training(cfg) -> Training:
    """Run a ``compare:`` training config (Fig. 6)."""
    from vanet.app.recipes.train_recipe import train_comparison
    from vanet.training.teaching_data import make_data

    arm = cfg.arm.build()
    data, _ = make_data(cfg.data, arm, cfg.virtual_points())
    runs = train_comparison(cfg, None, progress=False)
    return Training(runs, tuple(arm.lengths().tolist()), data.theta.shape[0], cfg.name)


def training_numbers(tr: Training) -> list[Number]:
    """E_v before and after, the largest weight error and the learned link lengths of each network."""
    rows = []
    for kind, r in tr.runs.items():
        h, fig = r.history, r.network.figure
        rows += [
            Number(f"{fig} E_v before training", float(h.loss[0]), "m²"),
            Number(f"{fig} E_v after {int(h.iteration[-1])} iterations", float(h.loss[-1]), "m²"),
            Number(f"{fig} largest |w − l|", r.weight_error(), "m"),
        ]
        if kind == "recursive":
            rows.append(Number(f"{fig} learned weights", tuple(h.weights[-1].tolist()), "m"))
        else:  # one estimate per subsystem and link: the mean over subsystems of each link
            table = r.network.learned_link_lengths()
            mean = torch.nanmean(table, dim=0)
            rows.append(
                Number(
                    f"{fig} learned link lengths (mean over subsystems)", tuple(mean.tolist()), "m"
                )
            )
    rows.append(Number("true link lengths", tr.lengths, "m"))
    return rows


def draw_training(tr: Training, title: str, path: Path) -> None:
    """The learning curves of the compared networks (Fig. 6), and of the other reading's dotted."""
    curves = {
        f"{r.network.figure} ({kind})": (r.history.iteration, r.history.loss)
        for kind, r in tr.runs.items()
    }
    if tr.alternative is not None:
        curves |= {
            f"{r.network.figure} ({kind}, {tr.alternative.name})": (
                r.history.iteration,
                r.history.loss,
            )
            for kind, r in tr.alternative.runs.items()
        }
    plt.close(viz.learning_curves(curves, title=title, path=path))


@dataclasses.dataclass(frozen=True)
class Comparison:
    """The runs of other figures, compared (Fig. 13): key -> :class:`Motion`."""

    runs: dict


def comparison_numbers(cmp: Comparison) -> list[Number]:
    """Each compared run's final joint displacement and manipulability (Fig. 13)."""
    rows = []
    for key, mo in cmp.runs.items():
        r = mo.raw
        rows += [
            Number(f"{key}: final ½|θ(0) − θ|²", float(r.displacement[-1]), "rad²"),
            Number(f"{key}: final manipulability √det(J Jᵀ)", float(r.manipulability[-1]), "m²"),
            Number(f"{key}: smallest manipulability", float(r.manipulability.min()), "m²"),
        ]
    return rows


def draw_comparison(cmp: Comparison, title: str, path: Path) -> None:
    """The compared runs' curves (Fig. 13)."""
    runs = {key: mo.raw for key, mo in cmp.runs.items()}
    plt.close(viz.control_curves(runs, title=title, path=path))


def posture_numbers(cmp: Comparison) -> list[Number]:
    """Each compared motion's final posture (Fig. 8)."""
    return [
        Number(f"{key}: final posture θ", tuple(mo.theta[-1].tolist()), "rad")
        for key, mo in cmp.runs.items()
    ]


def draw_postures(cmp: Comparison, title: str, path: Path) -> None:
    """The compared motions' end-effector paths and final postures, on one picture (Fig. 8)."""
    fig, ax = plt.subplots(figsize=(5.5, 5.5))
    for key, mo in cmp.runs.items():
        (line,) = ax.plot(*mo.joints[-1].T, "o-", lw=2, ms=3, label=f"{key} final posture")
        ax.plot(*mo.joints[:, -1].T, ":", lw=1, color=line.get_color())
    first = next(iter(cmp.runs.values()))
    ax.plot(*first.joints[0].T, "o-", color="0.6", lw=1, ms=3, label="start")
    ax.plot(*first.targets[-1, :2], "k*", ms=12, label="G")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title)
    ax.legend(fontsize=7, loc="best")
    fig.savefig(path, dpi=100, bbox_inches="tight")
    plt.close(fig)
