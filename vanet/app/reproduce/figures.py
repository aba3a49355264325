"""What a figure is to the report: how its kind runs, its scene family, its sweeps, its checks."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

from vanet.app.reproduce.batch import run_control_batch, run_generation_batch
from vanet.app.reproduce.cases import case_numbers, draw_cases, run_cases
from vanet.app.reproduce.checks import CheckFn
from vanet.app.reproduce.figure_runs import (
    Comparison,
    comparison_numbers,
    draw_comparison,
    draw_motion,
    draw_postures,
    draw_training,
    motion_numbers,
    posture_numbers,
    run_control,
    run_generation,
    run_training,
    training_numbers,
)
from vanet.app.reproduce.results import Number

# The quick mode: the figures that are cheap run as in full; training and control are shortened.
QUICK_TRAINING = ("training.iterations=20",)
QUICK_CONTROL = (
    "control.t_final=2.0",
    "control.record_dt=0.05",
    "control.integrator.rtol=1.0e-5",
    "control.integrator.atol=1.0e-7",
)


@dataclasses.dataclass(frozen=True)
class Kind:
    """How figures of one kind run: the command, the config schema, the run, its numbers, picture.

    Attributes:
        command: The ``vanet`` command that runs its config ("" for a comparison).
        schema: The config class (a function returning it, to defer imports), or None.
        run: Config (or, for a comparison, the compared runs by key) -> the run.
        numbers: The run's measured numbers.
        draw: Draws the run's picture: ``draw(run, title, path)``.
        quick: The quick mode's overrides.
        batch: Runs many variants of a config at once (scene families, sweeps), or None.
    """

    command: str
    schema: Callable[[], type] | None
    run: Callable[[Any], Any]
    numbers: Callable[[Any], list[Number]]
    draw: Callable[[Any, str, Path], None]
    quick: tuple[str, ...] = ()
    batch: Callable[[Sequence[Any]], list[Any]] | None = None


def _train_schema():
    from vanet.app.recipes.train_recipe import TrainConfig

    return TrainConfig


def _generate_schema():
    from vanet.app.recipes.generate_recipe import GenerateConfig

    return GenerateConfig


def _control_schema():
    from vanet.app.recipes.control_recipe import ControlConfig

    return ControlConfig


KINDS = {
    "train": Kind(
        "train", _train_schema, run_training, training_numbers, draw_training, QUICK_TRAINING
    ),
    "generate": Kind(
        "generate",
        _generate_schema,
        run_generation,
        motion_numbers,
        draw_motion,
        batch=run_generation_batch,
    ),
    "control": Kind(
        "control",
        _control_schema,
        run_control,
        motion_numbers,
        draw_motion,
        QUICK_CONTROL,
        run_control_batch,
    ),
    "cases": Kind("", None, run_cases, case_numbers, draw_cases),
    "postures": Kind("", None, Comparison, posture_numbers, draw_postures),
    "potentials": Kind("", None, Comparison, comparison_numbers, draw_comparison),
}


@dataclasses.dataclass(frozen=True)
class Family:
    """Random scenes of the kind a figure pictures (:mod:`vanet.app.reproduce.scenes`).

    Attributes:
        scene: The kind, a key of :data:`~vanet.app.reproduce.scenes.SCENES`.
        size: Scenes in the full run (seeds 0 .. size − 1).
        quick: Scenes in the quick run (the first ones; 0: none, no table).
    """

    scene: str
    size: int = 100
    quick: int = 4

    def seeds(self, quick: bool) -> range:
        """The seeds of the scenes of a run."""
        return range(self.quick if quick else self.size)


@dataclasses.dataclass(frozen=True)
class Sweep:
    """A setting the paper leaves open, varied over a range: the claim's outcome at each value.

    Attributes:
        setting: What is varied, in words (the table's first column).
        values: The values of the full run.
        apply: ``apply(cfg, value)`` -> the config with that value.
        quick: The values of the quick run (none: no table).
        rule: The value the report's rule gives (marked in the table).
    """

    setting: str
    values: tuple
    apply: Callable[[Any, Any], Any]
    quick: tuple = ()
    rule: Any = None

    def run_values(self, quick: bool) -> tuple:
        """The values of a run."""
        return self.quick if quick else self.values


def virtual_weight(cfg: Any, w: float) -> Any:
    """``cfg`` with weight ``w`` for every subsystem without a goal of its own (hold/base)."""
    if hasattr(cfg, "generation"):
        gen = cfg.generation
        planners = tuple(
            dataclasses.replace(pc, weight=w) if pc.kind in ("hold", "base") else pc
            for pc in gen.planners
        )
        return dataclasses.replace(cfg, generation=dataclasses.replace(gen, planners=planners))
    ctl = cfg.control
    subs = tuple(
        dataclasses.replace(s, weight=(w,) * len(s.weight)) if isinstance(s.target, str) else s
        for s in ctl.subsystems
    )
    return dataclasses.replace(cfg, control=dataclasses.replace(ctl, subsystems=subs))


def multiplier(cfg: Any, value: tuple[float, float]) -> Any:
    """``cfg`` with μ's law (40)-(42) at (γ_max, α/γ'(q)) = ``value``."""
    ctl = cfg.control
    mult = dataclasses.replace(ctl.multiplier, gamma_max=value[0], alpha=value[1])
    return dataclasses.replace(cfg, control=dataclasses.replace(ctl, multiplier=mult))


@dataclasses.dataclass(frozen=True)
class Figure:
    """One figure of the paper: what it sets and claims, how vanet runs it, how the claim is checked.

    Attributes:
        key: Short name (``fig8a``): ``--only`` selects by it, the image is ``<key>.png``.
        label: The paper's name (``Fig. 8(a)``).
        kind: A key of :data:`KINDS`.
        setting: The paper's setting, verbatim (fragments joined by " … ").
        claim: The paper's claim, verbatim.
        checks: The claim's requirements (and those beyond the paper, marked ``beyond``), each a
            function of the run returning a :class:`~vanet.app.reproduce.results.Check`.
        config: The config file (in the configs directory), for run kinds.
        uses: The figures whose runs a comparison compares.
        reference: The figure whose run is this one's reference (:attr:`Motion.reference`).
        family: Random scenes of its kind, where the paper does not print its scene.
        sweeps: Settings the paper leaves open, varied.
        learned: Whether the full run also runs it with the learned networks (Figs. 5(a), 5(b),
            3); the quick run does not train them.
        alternative: Another config of the same figure (another reading of the paper), or None;
            the full run only.
    """

    key: str
    label: str
    kind: str
    setting: str
    claim: str
    checks: tuple[CheckFn, ...]
    config: str | None = None
    uses: tuple[str, ...] = ()
    reference: str | None = None
    family: Family | None = None
    sweeps: tuple[Sweep, ...] = ()
    learned: bool = False
    alternative: str | None = None

    def commands(self) -> tuple[str, str]:
        """The full and the quick run as command lines."""
        kind = KINDS[self.kind]
        if self.config is None:
            full = "from the runs of " + ", ".join(self.uses)
            if not self.uses:  # an analysis, no run
                full = "VirtualArmSet.analyse of each set (vanet.app.reproduce.cases)"
            return full, full
        full = f"vanet {kind.command} configs/{self.config}"
        quick = " ".join([full, *(f"--set {o}" for o in kind.quick)])
        return full, quick

    @property
    def needs(self) -> tuple[str, ...]:
        """The figures whose runs this one needs."""
        return (*self.uses, *(() if self.reference is None else (self.reference,)))
