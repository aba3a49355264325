"""Reproduce the paper end to end: a registry of its figures, their runs, numbers and verdicts.

Every figure vanet reproduces is one :class:`Figure` in :data:`FIGURES`: the paper's setting and
claim quoted verbatim (fragments of one passage are joined by " … "), the config that runs it and
the overrides of the quick mode, and the checks that turn the claim into measured numbers and a
verdict. :func:`reproduce` runs the figures through the library (training, generation, control),
draws each one's picture and returns a :class:`Result` per figure; :func:`render` turns the results
into the Markdown report (``docs/reproduction.md``). Every number in the report is rendered with
:data:`DIGITS` significant digits, so that the report of a run is reproducible to that precision and
a test can regenerate and diff it; the results are also written as JSON beside the images, and the
report is a pure function of them (:func:`render`).

A figure whose config does not exist yet is reported as "not run" with the missing file: no numbers
are invented for it.
"""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import tempfile
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import torch

from vanet import viz
from vanet.config import load_config
from vanet.errors import ConfigError
from vanet.progress import bar as progress_bar

#: Significant digits of every number in the report (the precision a regenerated report is diffed at).
DIGITS = 3
#: Where the images go, relative to the report.
IMAGES = Path("images") / "reproduction"
#: The report's file name and the results' JSON (in the image directory).
REPORT, RESULTS = "reproduction.md", "results.json"

#: A generated point "reaches" its target within this distance [m]: 10 times the solver's default
#: convergence tolerance (0.1 mm), far below the paper's drawing scale (a 2 m workspace).
GENERATION_TOL = 1e-3
#: A controlled point "reaches" its target within this distance [m] at the final time: the dynamic
#: runs approach the goal asymptotically (docs/control.md: Fig. 12(a) is 8 mm off after 30 s).
CONTROL_TOL = 1e-2
#: Links 2 and 3 "overlap" when joint 3 is within this angle [rad] of ±π (the joint stop's final
#: penetration is ~1e-4 rad; docs/control.md).
OVERLAP = 0.05
#: A point "moves" toward or away from somewhere when it does so by more than this [m].
MOVE = 1e-3
#: A joint "turns" when it ends at least this far [rad] (about 3 degrees) from its start.
TURN = 0.05
#: H may rise between samples by this fraction of H(0): the integration error (docs/control.md).
H_RISE = 1e-7

# The quick mode: the figures that are cheap run as in full; training and control are shortened.
QUICK_TRAINING = ("training.iterations=20",)
QUICK_CONTROL = (
    "control.t_final=2.0",
    "control.record_dt=0.05",
    "control.integrator.rtol=1.0e-5",
    "control.integrator.atol=1.0e-7",
)


def fmt(value: Any, unit: str = "") -> str:
    """A number (or a tuple of them) with :data:`DIGITS` significant digits, and its unit."""
    if isinstance(value, (tuple, list)):
        text = "[" + ", ".join(fmt(v) for v in value) + "]"
    elif isinstance(value, (str, int)) or not math.isfinite(value):
        text = str(value)
    else:
        text = f"{value:.{DIGITS}g}"
        text = "0" if text in ("-0", "0") else text  # no negative zero
    return f"{text} {unit}".rstrip() if unit else text


# ----------------------------------------------------------------------------------------------
# What a figure's run yields


@dataclasses.dataclass(frozen=True)
class Number:
    """One measured number of a figure: name, value (a number, a list of numbers or a word), unit."""

    name: str
    value: Any
    unit: str = ""


@dataclasses.dataclass(frozen=True)
class Check:
    """One requirement of the paper's claim, measured.

    Attributes:
        claim: What the claim requires, in words (with the threshold).
        passed: Whether the run meets it.
        measured: What was measured, rendered with :data:`DIGITS` digits.
    """

    claim: str
    passed: bool
    measured: str


@dataclasses.dataclass(frozen=True)
class Result:
    """A figure's reproduction: what the paper says, what ran, what was measured, and the verdict.

    Attributes:
        key: The figure's key (``fig8a``).
        label: The figure's name (``Fig. 8(a)``).
        setting: The paper's setting, quoted.
        claim: The paper's claim, quoted.
        full: The command of the full run.
        quick: The command of the quick run.
        numbers: The measured numbers.
        checks: The claim's requirements, measured.
        image: The picture, relative to the report, or None.
        missing: Why the figure did not run (its config does not exist), or None.
    """

    key: str
    label: str
    setting: str
    claim: str
    full: str
    quick: str
    numbers: tuple[Number, ...] = ()
    checks: tuple[Check, ...] = ()
    image: str | None = None
    missing: str | None = None

    @property
    def verdict(self) -> str:
        """``reproduced``, ``differs: <the unmet requirements, measured>`` or ``not run: <why>``."""
        if self.missing is not None:
            return f"not run: {self.missing}"
        failed = [f"{c.claim} (measured: {c.measured})" for c in self.checks if not c.passed]
        return "reproduced" if not failed else "differs: not met: " + "; ".join(failed)

    @property
    def summary(self) -> str:
        """The verdict in short: the word and, when it differs, the unmet requirements."""
        if self.missing is not None:
            return self.verdict
        failed = [c.claim for c in self.checks if not c.passed]
        return "reproduced" if not failed else "differs: not met: " + "; ".join(failed)

    def to_dict(self) -> dict:
        """Plain JSON-able data (:meth:`from_dict` reads it back)."""
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: Mapping) -> Result:
        """The result of :meth:`to_dict`'s data."""
        fields = dict(data)
        fields["numbers"] = tuple(
            Number(n["name"], _tuple(n["value"]), n["unit"]) for n in data["numbers"]
        )
        fields["checks"] = tuple(Check(**c) for c in data["checks"])
        return cls(**fields)


def _tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value


# ----------------------------------------------------------------------------------------------
# A motion as the checks read it: generation and control alike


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
        obstacles: The obstacles of the task space (:mod:`vanet.obstacles`).
        status: How the motion ended.
        steps: Accepted integration steps.
        energy: (T,) V (9) or H (34).
        raw: The library's result (:class:`~vanet.generation.Trajectory` of one element or
            :class:`~vanet.control.ControlResult`).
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
    raw: Any

    @property
    def tol(self) -> float:
        """The distance [m] within which a point counts as having reached its target."""
        return GENERATION_TOL if self.method == "generation" else CONTROL_TOL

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
        from vanet.obstacles import clearance

        return clearance(self.joints, self.obstacles)


def _generation_motion(cfg) -> Motion:
    """Run ``vanet generate``'s config and keep its (first) element."""
    from vanet.runs.generate import build

    arm = cfg.arm.build()
    gen, theta0 = build(cfg)
    traj = gen.run(theta0).element(0)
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
        obstacles=tuple(cfg.generation.obstacles),
        status=traj.status[0].value,
        steps=int(traj.steps[0]),
        energy=traj.V[0],
        raw=traj,
    )


def _control_motion(cfg) -> Motion:
    """Run ``vanet control``'s config."""
    from vanet.runs.control import run_config

    arm = cfg.arm.build()
    result = run_config(cfg)
    points = cfg.virtual_points()
    return Motion(
        method="control",
        time=result.t,
        theta=result.theta,
        joints=result.joints,
        points=result.points,
        targets=result.targets,
        goal=torch.tensor([not isinstance(s.target, str) for s in cfg.control.subsystems]),
        labels=tuple(p.label(arm.n_joints) for p in points),
        links=tuple(p.link for p in points),
        limits=arm.limits().to(torch.float64),
        fixed=(),
        obstacles=(),
        status=result.status,
        steps=result.steps,
        energy=result.H,
        raw=result,
    )


def _motion_numbers(mo: Motion) -> list[Number]:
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
    if mo.obstacles:
        rows.append(Number("smallest clearance", 1000 * float(mo.clearance.min()), "mm"))
    if mo.fixed:
        moved = mo.theta[:, [j - 1 for j in mo.fixed]] - mo.theta[0, [j - 1 for j in mo.fixed]]
        rows.append(Number("largest motion of a fixed joint", float(moved.abs().max()), "rad"))
    return rows


def _draw_motion(mo: Motion, title: str, path: Path) -> None:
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
# Checks: the claims, measured. Each factory returns a function of the figure's run.


def reaches(*which: str) -> Callable[[Motion], Check]:
    """The named points (labels) end within the method's tolerance of their targets."""

    def check(mo: Motion) -> Check:
        err = {w: float(mo.error[mo.labels.index(w)]) for w in which}
        names = " and ".join(which)
        end = (
            f"s = {fmt(float(mo.time[-1]))}"
            if mo.method == "generation"
            else f"t = {fmt(float(mo.time[-1]), 's')}"
        )
        return Check(
            f"{names} within {fmt(1000 * mo.tol, 'mm')} of G at the end",
            all(e <= mo.tol for e in err.values()),
            ", ".join(f"{w} {fmt(1000 * e, 'mm')}" for w, e in err.items())
            + f" at {end} ({mo.status})",
        )

    return check


def every_joint_turns(mo: Motion) -> Check:
    """Every joint ends at least :data:`TURN` from its start ("by rotating all joints")."""
    turn = (mo.theta[-1] - mo.theta[0]).abs()
    j = int(turn.argmin())
    return Check(
        f"every joint turns by more than {fmt(TURN, 'rad')}",
        bool((turn > TURN).all()),
        f"smallest |θ_j(end) − θ_j(0)| = {fmt(float(turn[j]), 'rad')} (joint {j + 1})",
    )


def virtual_points_toward_goal(mo: Motion) -> Check:
    """The virtual points move toward the end-effector's goal; none moves away.

    Measured along the direction from each point's start to G.
    """
    goal = mo.targets[-1]
    start, end = mo.points[0, mo.virtual], mo.points[-1, mo.virtual]
    toward = ((end - start) * (goal - start)).sum(-1) / (goal - start).norm(dim=-1)
    closer = int((toward > MOVE).sum())
    away = [mo.labels[k] for k, t in zip(mo.virtual, toward.tolist()) if t < -MOVE]
    return Check(
        "the virtual points move toward G (none away from it by more than "
        f"{fmt(1000 * MOVE, 'mm')})",
        closer > 0 and not away,
        f"{closer} of {len(mo.virtual)} move toward G"
        + (f", {len(away)} away ({', '.join(away)})" if away else "")
        + f"; displacement toward G {fmt(1000 * float(toward.min()), 'mm')} to "
        f"{fmt(1000 * float(toward.max()), 'mm')}",
    )


def virtual_points_toward_base(mo: Motion) -> Check:
    """Every virtual point beyond link 1 ends nearer the base (those on link 1 cannot)."""
    movable = [k for k in mo.virtual if mo.links[k] > 1]
    start = mo.points[0, movable].norm(dim=-1)
    end = mo.points[-1, movable].norm(dim=-1)
    nearer = int((end < start - MOVE).sum())
    return Check(
        "every virtual point beyond link 1 ends nearer the base (points on link 1 keep their "
        "distance whatever θ)",
        nearer == len(movable),
        f"{nearer} of {len(movable)} nearer; mean distance from the base "
        f"{fmt(float(start.mean()), 'm')} → {fmt(float(end.mean()), 'm')}",
    )


def limits_hold(mo: Motion) -> Check:
    """Every joint stays within its limits (25) at every row; the tightest joint's range shown."""
    lo, hi = mo.limits[:, 0], mo.limits[:, 1]
    inside = bool(((mo.theta >= lo) & (mo.theta <= hi)).all())
    j = int((hi - lo).argmin())
    return Check(
        "(25): every joint within its limits at every step",
        inside,
        f"joint {j + 1} in [{fmt(float(mo.theta[:, j].min()))}, {fmt(float(mo.theta[:, j].max()))}]"
        f" rad, limits [{fmt(float(lo[j]))}, {fmt(float(hi[j]))}] rad; every joint within: "
        f"{'yes' if inside else 'no'}",
    )


def fixed_joints_hold(mo: Motion) -> Check:
    """The fixed joints (26) never move."""
    idx = [j - 1 for j in mo.fixed]
    moved = float((mo.theta[:, idx] - mo.theta[0, idx]).abs().max())
    return Check(
        f"(26): fixed joint{'s' if len(mo.fixed) > 1 else ''} "
        f"{', '.join(map(str, mo.fixed))} never move{'' if len(mo.fixed) > 1 else 's'}",
        moved == 0.0,
        f"largest motion {fmt(moved, 'rad')}",
    )


def no_collision(mo: Motion) -> Check:
    """No link ever enters an obstacle (clearance > 0 at every row)."""
    low = float(mo.clearance.min())
    return Check("no collision: clearance > 0 at every step", low > 0, f"{fmt(1000 * low, 'mm')}")


def h_never_rises(mo: Motion) -> Check:
    """(43): H never increases (up to the integration error :data:`H_RISE` H(0))."""
    rise = float(mo.energy.diff().max())
    h0 = float(mo.energy[0])
    return Check(
        f"(43): H never increases (rise between samples <= {fmt(H_RISE)} H(0))",
        rise <= H_RISE * h0,
        f"largest change {fmt(rise, 'J')}, H {fmt(h0, 'J')} → {fmt(float(mo.energy[-1]), 'J')}",
    )


def links_overlap(mo: Motion) -> Check:
    """Joint 3 turns largely and ends at ±π: links 2 and 3 overlap (Fig. 12(a))."""
    th3 = mo.theta[:, 2]
    off = abs(abs(float(th3[-1])) - math.pi)
    return Check(
        f"joint 3 rotates largely and ends within {fmt(OVERLAP, 'rad')} of ±π (links 2 and 3 "
        "overlap)",
        off < OVERLAP,
        f"θ_3: {fmt(float(th3[0]), 'rad')} → {fmt(float(th3[-1]), 'rad')}",
    )


def links_never_overlap(mo: Motion) -> Check:
    """Joint 3 never comes within :data:`OVERLAP` of ±π (Figs. 12(b), (c))."""
    closest = float((mo.theta[:, 2].abs() - math.pi).abs().min())
    return Check(
        f"links 2 and 3 never overlap (joint 3 never within {fmt(OVERLAP, 'rad')} of ±π)",
        closest >= OVERLAP,
        f"closest approach of |θ_3| to π: {fmt(closest, 'rad')}",
    )


# ----------------------------------------------------------------------------------------------
# Fig. 6: training


@dataclasses.dataclass(frozen=True)
class Training:
    """The runs of a ``compare:`` training config (Fig. 6).

    Attributes:
        runs: Network kind -> :class:`~vanet.training.TrainResult`.
        lengths: The true link lengths [m].
        patterns: The number of teaching postures N.
    """

    runs: dict
    lengths: tuple[float, ...]
    patterns: int


def _training(cfg) -> Training:
    from vanet.data import make_data
    from vanet.runs.train import train_comparison

    arm = cfg.arm.build()
    data, _ = make_data(cfg.data, arm, cfg.virtual_points())
    runs = train_comparison(cfg, None, progress=False)
    return Training(runs, tuple(arm.lengths().tolist()), data.theta.shape[0])


def _training_numbers(tr: Training) -> list[Number]:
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


def _draw_training(tr: Training, title: str, path: Path) -> None:
    curves = {
        f"{r.network.figure} ({kind})": (r.history.iteration, r.history.loss)
        for kind, r in tr.runs.items()
    }
    plt.close(viz.learning_curves(curves, title=title, path=path))


def weights_converge(tr: Training) -> Check:
    """Every trainable weight within 1 mm of its link length (share) at the end."""
    err = {r.network.figure: r.weight_error() for r in tr.runs.values()}
    return Check(
        "every weight converges to its link length (within 1 mm)",
        all(e <= 1e-3 for e in err.values()),
        ", ".join(f"{k}: largest |w − l| {fmt(e, 'm')}" for k, e in err.items()),
    )


def recursive_learns_faster(tr: Training) -> Check:
    """Fig. 5(b)'s E_v lies below Fig. 5(a)'s after every iteration."""
    a, b = tr.runs["cumulative"].history.loss, tr.runs["recursive"].history.loss
    below = int((b[1:] < a[1:]).sum())
    return Check(
        "Fig. 5(b) learns faster: its E_v below Fig. 5(a)'s after every iteration",
        below == len(a) - 1,
        f"below at {below} of {len(a) - 1} iterations; final E_v {fmt(float(a[-1]), 'm²')} "
        f"(5(a)) vs {fmt(float(b[-1]), 'm²')} (5(b))",
    )


def both_learn(tr: Training) -> Check:
    """Both networks learn the kinematics: RMS position error below 1 mm over the teaching set.

    RMS = √(2 E_v / (N n)) over the N teaching postures and n subsystems (E_v (3) is summed).
    """
    rms = {
        r.network.figure: math.sqrt(
            2 * float(r.history.loss[-1]) / (tr.patterns * r.network.n_points)
        )
        for r in tr.runs.values()
    }
    return Check(
        "both networks learn the kinematics: RMS position error over the teaching postures "
        "below 1 mm",
        all(x < 1e-3 for x in rms.values()),
        ", ".join(f"{k}: {fmt(1000 * x, 'mm')}" for k, x in rms.items()),
    )


# ----------------------------------------------------------------------------------------------
# Fig. 13: the potentials of Fig. 12 compared


@dataclasses.dataclass(frozen=True)
class Comparison:
    """The runs of other figures, compared (Fig. 13): key -> :class:`Motion`."""

    runs: dict


def _comparison_numbers(cmp: Comparison) -> list[Number]:
    rows = []
    for key, mo in cmp.runs.items():
        r = mo.raw
        rows += [
            Number(f"{key}: final ½|θ(0) − θ|²", float(r.displacement[-1]), "rad²"),
            Number(f"{key}: final manipulability √det(J Jᵀ)", float(r.manipulability[-1]), "m²"),
            Number(f"{key}: smallest manipulability", float(r.manipulability.min()), "m²"),
        ]
    return rows


def _draw_comparison(cmp: Comparison, title: str, path: Path) -> None:
    runs = {key: mo.raw for key, mo in cmp.runs.items()}
    plt.close(viz.control_curves(runs, title=title, path=path))


def displacement_smallest_with_q2(cmp: Comparison) -> Check:
    """Q2 (Fig. 12(b)) ends with a smaller joint displacement than Q1 (Fig. 12(a))."""
    a, b = (float(cmp.runs[k].raw.displacement[-1]) for k in ("fig12a", "fig12b"))
    return Check(
        "Q2 (47) keeps the joint displacement smaller: final ½|θ(0) − θ|² of 12(b) below 12(a)'s",
        b < a,
        f"12(a) {fmt(a, 'rad²')}, 12(b) {fmt(b, 'rad²')}",
    )


def manipulability_largest_with_q3(cmp: Comparison) -> Check:
    """Q3 (Fig. 12(c)) ends with a larger manipulability than Q1 (Fig. 12(a))."""
    a, c = (float(cmp.runs[k].raw.manipulability[-1]) for k in ("fig12a", "fig12c"))
    return Check(
        "Q3 (48) keeps the manipulability larger: final √det(J Jᵀ) of 12(c) above 12(a)'s",
        c > a,
        f"12(a) {fmt(a, 'm²')}, 12(c) {fmt(c, 'm²')}",
    )


# ----------------------------------------------------------------------------------------------
# The registry


@dataclasses.dataclass(frozen=True)
class Kind:
    """How figures of one kind run: the command, the config schema, the run, its numbers, picture."""

    command: str
    schema: Callable[[], type] | None
    run: Callable[[Any], Any]
    numbers: Callable[[Any], list[Number]]
    draw: Callable[[Any, str, Path], None]
    quick: tuple[str, ...] = ()


def _train_schema():
    from vanet.runs.train import TrainConfig

    return TrainConfig


def _generate_schema():
    from vanet.runs.generate import GenerateConfig

    return GenerateConfig


def _control_schema():
    from vanet.runs.control import ControlConfig

    return ControlConfig


KINDS = {
    "train": Kind(
        "train", _train_schema, _training, _training_numbers, _draw_training, QUICK_TRAINING
    ),
    "generate": Kind(
        "generate", _generate_schema, _generation_motion, _motion_numbers, _draw_motion
    ),
    "control": Kind(
        "control", _control_schema, _control_motion, _motion_numbers, _draw_motion, QUICK_CONTROL
    ),
    "compare": Kind("", None, Comparison, _comparison_numbers, _draw_comparison),
}


@dataclasses.dataclass(frozen=True)
class Figure:
    """One figure of the paper: what it sets and claims, how vanet runs it, how the claim is checked.

    Attributes:
        key: Short name (``fig8a``): ``--only`` selects by it, the image is ``<key>.png``.
        label: The paper's name (``Fig. 8(a)``).
        kind: A key of :data:`KINDS`.
        setting: The paper's setting, verbatim (fragments joined by " … ").
        claim: The paper's claim, verbatim.
        checks: The claim's requirements, each a function of the run returning a :class:`Check`.
        config: The config file (in the configs directory), for run kinds.
        uses: The figures whose runs a ``compare`` figure compares.
    """

    key: str
    label: str
    kind: str
    setting: str
    claim: str
    checks: tuple[Callable[[Any], Check], ...]
    config: str | None = None
    uses: tuple[str, ...] = ()

    def commands(self) -> tuple[str, str]:
        """The full and the quick run as command lines."""
        kind = KINDS[self.kind]
        if self.config is None:
            full = "from the runs of " + ", ".join(self.uses)
            return full, full
        full = f"vanet {kind.command} configs/{self.config}"
        quick = " ".join([full, *(f"--set {o}" for o in kind.quick)])
        return full, quick


_FIG8_REACH = (
    "Fig. 8 shows that all actual end-effectors can reach to the goal, while generated "
    "trajectories and also final postures are quite different."
)
_FIG10_SETTING = (
    "Fig. 10 shows examples of obstacle avoidance where three obstacles are placed in the task "
    "space. … Fig. 10(a) shows a case where all joints work normally, while Fig. 10(b) and (c) "
    "show the cases where a few joints are fixed."
)
_FIG10_CLAIM = "In all cases, the actual end-effectors can reach the goal without any collision."
_FIG12_SETTING = (
    "In Fig. 12, the initial and desired positions of the endeffector are set as "
    "$X_{s}=[1.0,0.0]^{T} \\mathrm{~m}$ and $X_{v}^{*}=[0.0,1.5]^{T}$ m , respectively"
)
_FIG12BC_CLAIM = (
    "On the other hand, in Fig. 12(b) and (c), the end-effector reached to the goal point without "
    "such a overlapping"
)
_FIG14_VIRTUAL = (
    "In Fig. 14(b), we use nine virtual arms $(n=10)$, the endpoints of which are on a middle "
    "point of each link and on each joint except the first joint."
)
EE = "end-effector"

#: The paper's figures, in the paper's order.
FIGURES: tuple[Figure, ...] = (
    Figure(
        "fig6",
        "Fig. 6",
        "train",
        "Initial values of the synaptic weights are randomly chosen from $[0.0,1.0]$ and the same "
        "learning rate $1.0 \\times 10^{-5}$ is adopted for both networks.",
        "From Fig. 6, both of the network models can learn arm kinematics and the learning speed "
        "of the network of Fig. 5(b) is faster than the other because of its highly customized "
        "structure. It should be noted that all synaptic weights modified through learning "
        "converged to the corresponding link length li after 100 learning iterations.",
        (both_learn, recursive_learns_faster, weights_converge),
        config="fig6.yaml",
    ),
    Figure(
        "fig8a",
        "Fig. 8(a)",
        "generate",
        "In Fig. 8(a), the desired position for the actual end-point is shown as $G$ and no "
        "virtual arm is used.",
        f"{_FIG8_REACH} In Fig. 8(a), the actual end-effector moves … toward a goal by rotating "
        "all joints.",
        (reaches(EE), every_joint_turns),
        config="fig8a.yaml",
    ),
    Figure(
        "fig8b",
        "Fig. 8(b)",
        "generate",
        "In Fig. 8(b), using a virtual arm which has its end-point on the third joint of the "
        "manipulator $(n=2)$, both the desired positions of the actual and virtual end-points are "
        "the same goal $G$.",
        "In Fig. 8(b), not only the actual end-effector but also the third joint move toward the "
        "same goal.",
        (reaches("joint 3", EE),),
        config="fig8b.yaml",
    ),
    Figure(
        "fig8c",
        "Fig. 8(c)",
        "generate",
        "Also, in Fig. 8(c), nine virtual arms $(n=10)$ are used, each end-point of which is on "
        "the middle point of each link and on each joint except for the first joint. The desired "
        "position for each virtual end-point is set to the corresponding initial position.",
        f"{_FIG8_REACH} … although the virtual end-points try to keep their initial positions, "
        "the virtual end-points move to the direction to the goal because they are pulled by the "
        "actual end-effector as seen in Fig. 8(c).",
        (reaches(EE), virtual_points_toward_goal),
        config="fig8c.yaml",
    ),
    Figure(
        "fig8d",
        "Fig. 8(d)",
        "generate",
        "In Fig. 8(d), the same virtual arms as Fig. 8(c) are used and the base position of the "
        "manipulator is specified as the desired position to each virtual end-points except for "
        "the actual arm.",
        "Also the actual endeffector arrives at the goal in Fig. 8(d) with the posture that seems "
        "to be winding around the manipulator base since all virtual end-points move toward it.",
        (reaches(EE), virtual_points_toward_base),
        config="fig8d.yaml",
    ),
    Figure(
        "fig9",
        "Fig. 9",
        "generate",
        "Fig. 9 shows a simulation result under the same condition as Fig. 8(a) except for a "
        "different restricted range of the fourth joint angle $\\left|\\theta_{4}\\right| \\leq "
        "\\pi / 6 \\mathrm{rad}$ and the fifth joint angle $\\left|\\theta_{5}\\right| \\leq \\pi "
        "/ 9 \\mathrm{rad}$.",
        "It can be seen that, keeping the joint angles in the corresponding restricted ranges, "
        "the actual end-effector can reach to the goal using redundant degrees of freedom.",
        (reaches(EE), limits_hold),
        config="fig9.yaml",
    ),
    Figure(
        "fig10a",
        "Fig. 10(a)",
        "generate",
        _FIG10_SETTING + " … (a) all joints can work normally",
        _FIG10_CLAIM,
        (reaches(EE), no_collision),
        config="fig10a.yaml",
    ),
    Figure(
        "fig10b",
        "Fig. 10(b)",
        "generate",
        _FIG10_SETTING + " … (b) the first joint is fixed",
        _FIG10_CLAIM,
        (reaches(EE), no_collision, fixed_joints_hold),
        config="fig10b.yaml",
    ),
    Figure(
        "fig10c",
        "Fig. 10(c)",
        "generate",
        _FIG10_SETTING + " … (c) the first and second joints are fixed",
        _FIG10_CLAIM,
        (reaches(EE), no_collision, fixed_joints_hold),
        config="fig10c.yaml",
    ),
    Figure(
        "fig12a",
        "Fig. 12(a)",
        "control",
        _FIG12_SETTING + " … Since $\\partial Q_{1}(\\theta) / \\partial \\theta=0$, Fig. 12(a) "
        "is equivalent to the feedback control method by Takegaki and Arimoto [13].",
        "In Fig. 12(a), the third joint rotated largely. As s result, the second and third links "
        "were overlapped.",
        (reaches(EE), links_overlap, h_never_rises),
        config="fig12a.yaml",
    ),
    Figure(
        "fig12b",
        "Fig. 12(b)",
        "control",
        _FIG12_SETTING + " … in Fig. 12(b), where $\\varepsilon_{1}=\\varepsilon_{2}=1.0$.",
        _FIG12BC_CLAIM,
        (reaches(EE), links_never_overlap, h_never_rises),
        config="fig12b.yaml",
    ),
    Figure(
        "fig12c",
        "Fig. 12(c)",
        "control",
        _FIG12_SETTING + " … On the other hand, Fig. 12(c) shows a simulation result using the "
        "manipulability measure [4] as the potential function",
        _FIG12BC_CLAIM,
        (reaches(EE), links_never_overlap, h_never_rises),
        config="fig12c.yaml",
    ),
    Figure(
        "fig13",
        "Fig. 13",
        "compare",
        "Fig. 13 shows time changes of the squared sum of the joint displacement and the … "
        "manipulability measure (the first term on the right side of (47) and (48), respectively).",
        "since rotating largely some specific joints cause decreasing the squared sum of the joint "
        "displacement of (47) and the manipulability measure of (48) is also decreasing near "
        "$\\theta=-\\pi$ rad, that is, at the position overlapping of the second and third links.",
        (displacement_smallest_with_q2, manipulability_largest_with_q3),
        uses=("fig12a", "fig12b", "fig12c"),
    ),
    Figure(
        "fig14a",
        "Fig. 14(a)",
        "control",
        "Fig. 14(a) shows a simulation result using a virtual arm $(n=2)$, the end-effector of "
        "which is on the third joint of the manipulator. Both the desired positions of the actual "
        "and virtual end-effectors are given as the same goal as shown in the figure.",
        "From Fig. 14(a), it can be seen that the virtual end-point as well as the actual "
        "end-effector reaches at the goal point.",
        (reaches("joint 3", EE), h_never_rises),
        config="fig14a.yaml",
    ),
    Figure(
        "fig14b",
        "Fig. 14(b)",
        "control",
        _FIG14_VIRTUAL + " The desired position for the actual arm is given by the goal point "
        "shown in the figure, and each desired position for virtual end-point is set to the "
        "corresponding initial position.",
        "Although the virtual end-points try to keep their initial positions, the virtual "
        "end-points move to the directions of the goal, since they are pulled by the actual "
        "end-effector as seen in the figure.",
        (reaches(EE), virtual_points_toward_goal, h_never_rises),
        config="fig14b.yaml",
    ),
    Figure(
        "fig14c",
        "Fig. 14(c)",
        "control",
        "On the other hand, in Fig. 14(c), the same virtual arms as Fig. 14(b) except for their "
        "desired positions of the end-point are used. The desired position of each virtual "
        "end-point is given as the base position of the manipulator.",
        "While the actual endeffector reaches to the goal, the virtual end-points move in the "
        "direction of the base of the manipulator.",
        (reaches(EE), virtual_points_toward_base, h_never_rises),
        config="fig14c.yaml",
    ),
)


def select(only: Iterable[str] = ()) -> tuple[Figure, ...]:
    """The figures whose keys start with any of ``only`` (all if empty), with those they use.

    Raises:
        ConfigError: A name that matches no figure.
    """
    names = [n.strip() for item in only for n in item.split(",") if n.strip()]
    keys = {f.key for f in FIGURES}
    for n in names:
        if not any(k.startswith(n) for k in keys):
            raise ConfigError(
                f"--only: no figure {n!r} (figures: {', '.join(f.key for f in FIGURES)})"
            )
    chosen = {f.key for f in FIGURES if not names or any(f.key.startswith(n) for n in names)}
    for f in FIGURES:
        if f.key in chosen:
            chosen.update(f.uses)
    return tuple(f for f in FIGURES if f.key in chosen)


# ----------------------------------------------------------------------------------------------
# Running


def _result(fig: Figure, **fields) -> Result:
    full, quick = fig.commands()
    return Result(fig.key, fig.label, fig.setting, fig.claim, full, quick, **fields)


def reproduce(
    figures: Sequence[Figure],
    configs: str | Path = "configs",
    images: str | Path | None = None,
    quick: bool = False,
    progress: bool = True,
) -> list[Result]:
    r"""Run ``figures`` (in order; a ``compare`` figure after those it uses) and judge each claim.

    Args:
        figures: The figures (:data:`FIGURES` or a :func:`select`\\ ion).
        configs: The configs directory.
        images: Where to draw each figure's picture (``<key>.png``); None: draw nothing.
        quick: Apply each kind's quick overrides (:data:`QUICK_TRAINING`, :data:`QUICK_CONTROL`).
        progress: Show a progress bar of the figures on stderr.

    Returns:
        One :class:`Result` per figure.
    """
    configs = Path(configs)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small tensors: threads only contend, and one gives the same numbers
    try:
        return _run(figures, configs, images, quick, progress)
    finally:
        torch.set_num_threads(threads)


def _run(figures, configs: Path, images, quick: bool, progress: bool) -> list[Result]:
    runs: dict[str, Any] = {}
    results = []
    bar = progress_bar(figures, desc="reproduce", unit="fig", enabled=progress, leave=True)
    for fig in bar:
        bar.set_postfix_str(fig.label)
        kind = KINDS[fig.kind]
        if fig.config is not None:
            path = configs / fig.config
            if not path.is_file():
                results.append(_result(fig, missing=f"configs/{fig.config} does not exist yet"))
                continue
            assert kind.schema is not None  # figures with a config have a kind that runs one
            cfg: Any = load_config(path, kind.schema(), kind.quick if quick else ())
            run = kind.run(cfg)
        else:
            absent = [k for k in fig.uses if k not in runs]
            if absent:
                results.append(_result(fig, missing=f"{', '.join(absent)} did not run"))
                continue
            run = kind.run({k: runs[k] for k in fig.uses})
        runs[fig.key] = run
        image = None
        if images is not None:
            kind.draw(run, fig.label, Path(images) / f"{fig.key}.png")
            image = (IMAGES / f"{fig.key}.png").as_posix()
        numbers = tuple(kind.numbers(run))
        checks = tuple(check(run) for check in fig.checks)
        results.append(_result(fig, numbers=numbers, checks=checks, image=image))
    return results


# ----------------------------------------------------------------------------------------------
# The report


def _anchor(label: str) -> str:
    """GitHub's heading anchor of ``label``."""
    return "".join(c for c in label.lower().replace(" ", "-") if c.isalnum() or c == "-")


def render(results: Sequence[Result], quick: bool) -> str:
    """The Markdown report of ``results`` (a pure function of them)."""
    mode = "quick" if quick else "full"
    counts = {
        word: sum(r.verdict.startswith(word) for r in results)
        for word in ("reproduced", "differs", "not run")
    }
    lines = [
        "# Reproducing the paper",
        "",
        "<!-- Generated by `vanet reproduce`"
        + (" --quick" if quick else "")
        + "; do not edit by hand: tests/test_reproduce.py regenerates and diffs it. -->",
        "",
        "Each figure of Tsuji, Nakayama & Ito (1997) beside what vanet measures when it runs the "
        "figure's config: the paper's setting and claim (quoted), vanet's picture, the measured "
        "numbers and a verdict. A claim is turned into checks with stated thresholds; the verdict "
        "is *reproduced* when every check passes, else *differs* with the unmet checks and what was "
        "measured. Settings the paper does not print are chosen in each config's header and in "
        "`docs/training.md`, `docs/generation.md`, `docs/planning.md` and `docs/control.md`.",
        "",
        f"This is the **{mode}** run (`vanet reproduce{' --quick' if quick else ''}`)"
        + (
            ": training and the dynamic simulations are shortened (the quick command of each "
            "figure), so their verdicts judge the shortened runs."
            if quick
            else "."
        )
        + f" Numbers have {DIGITS} significant digits: `tests/test_reproduce.py` re-renders the "
        "report from its results (`images/reproduction/results.json`), reruns the figures whose "
        "quick run is their full run and diffs their sections at this precision.",
        "",
        f"**{counts['reproduced']} reproduced, {counts['differs']} differ, "
        f"{counts['not run']} not run** of {len(results)} figures.",
        "",
        "| figure | verdict |",
        "|---|---|",
    ]
    lines += [_row(f"[{r.label}](#{_anchor(r.label)})", r.summary) for r in results]
    for r in results:
        lines += ["", *_section(r)]
    return "\n".join(lines) + "\n"


def _section(r: Result) -> list[str]:
    """One figure's section (the same in the quick and the full report when its runs are)."""
    lines = [
        f"## {r.label}",
        "",
        f"> **Setting.** {r.setting}",
        ">",
        f"> **Claim.** {r.claim}",
        "",
        f"Run: `{r.full}`" + ("" if r.quick == r.full else f" (quick: `{r.quick}`)"),
        "",
    ]
    if r.image is not None:
        lines += [f"![{r.label} as vanet reproduces it]({r.image})", ""]
    if r.numbers:
        lines += ["| measured | value |", "|---|---|"]
        lines += [_row(n.name, fmt(n.value, n.unit)) for n in r.numbers]
        lines.append("")
    if r.checks:
        lines += ["| the claim requires | measured | |", "|---|---|---|"]
        lines += [_row(c.claim, c.measured, "✓" if c.passed else "✗") for c in r.checks]
        lines.append("")
    word, _, reason = r.verdict.partition(": ")
    lines.append(f"**Verdict: {word}**" + (f" — {reason}." if reason else "."))
    return lines


def _row(*cells: str) -> str:
    """A Markdown table row; ``|`` inside a cell is escaped."""
    return "| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |"


def write_results(path: str | Path, results: Sequence[Result], quick: bool) -> None:
    """The results as JSON (``quick`` and one entry per figure)."""
    data = {"quick": quick, "figures": [r.to_dict() for r in results]}
    Path(path).write_text(json.dumps(data, indent=1, ensure_ascii=False) + "\n")


def read_results(path: str | Path) -> tuple[list[Result], bool]:
    """The results and mode of :func:`write_results`' file."""
    data = json.loads(Path(path).read_text())
    return [Result.from_dict(r) for r in data["figures"]], bool(data["quick"])


@contextmanager
def staged_report(out: str | Path) -> Iterator[Path]:
    """Yield a staging directory laid out as ``out`` (``images/reproduction/`` in it).

    On success the staged report and image directory replace ``out/reproduction.md`` and
    ``out/images/reproduction/``; on an error nothing in ``out`` changes.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    stage = Path(tempfile.mkdtemp(prefix=".reproduce.", dir=out))
    try:
        (stage / IMAGES).mkdir(parents=True)
        yield stage
        target = out / IMAGES
        if target.exists():
            shutil.rmtree(target)
        target.parent.mkdir(parents=True, exist_ok=True)
        (stage / IMAGES).replace(target)
        (stage / REPORT).replace(out / REPORT)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


__all__ = [
    "DIGITS",
    "FIGURES",
    "KINDS",
    "Check",
    "Figure",
    "Motion",
    "Number",
    "Result",
    "fmt",
    "read_results",
    "render",
    "reproduce",
    "select",
    "staged_report",
    "write_results",
]
