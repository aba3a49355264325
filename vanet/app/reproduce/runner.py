"""Running the figures: each through the library, its picture, numbers, checks and tables."""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch

from vanet.app.config import load_config
from vanet.app.reproduce import scenes
from vanet.app.reproduce.figure_runs import Comparison
from vanet.app.reproduce.figures import KINDS, Figure, Kind
from vanet.app.reproduce.learned import TrainedNetworks, learned_motions, learned_table
from vanet.app.reproduce.report import IMAGES
from vanet.app.reproduce.results import Result, Table
from vanet.app.reproduce.tables import alternative_table, family_table, sweep_table
from vanet.progress import bar as progress_bar


def _result(fig: Figure, **fields) -> Result:
    full, quick = fig.commands()
    return Result(fig.key, fig.label, fig.setting, fig.claim, full, quick, **fields)


def reproduce(
    figures: Sequence[Figure],
    configs: str | Path = "configs",
    images: str | Path | None = None,
    quick: bool = False,
    progress: bool = True,
    done: Callable[[Result], None] | None = None,
) -> list[Result]:
    r"""Run ``figures`` (in order; a figure after those it needs) and judge each claim.

    Args:
        figures: The figures (:data:`~vanet.app.reproduce.registry.FIGURES` or a
            :func:`~vanet.app.reproduce.registry.select`\\ ion).
        configs: The configs directory.
        images: Where to draw each figure's picture (``<key>.png``); None: draw nothing.
        quick: Apply each kind's quick overrides, run the quick scene families and sweeps only,
            and no learned networks.
        progress: Show a progress bar of the figures on stderr.
        done: Called with each figure's result as soon as it is judged (a benchmark times them).

    Returns:
        One :class:`Result` per figure.
    """
    configs = Path(configs)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small tensors: threads only contend, and one gives the same numbers
    networks = TrainedNetworks(configs)
    try:
        return _Runner(configs, images, quick, networks).run(figures, progress, done)
    finally:
        networks.close()
        torch.set_num_threads(threads)


@dataclasses.dataclass
class _Runner:
    configs: Path
    images: str | Path | None
    quick: bool
    networks: TrainedNetworks
    runs: dict[str, Any] = dataclasses.field(default_factory=dict)
    families: dict[str, list] = dataclasses.field(default_factory=dict)

    def run(self, figures: Sequence[Figure], progress: bool, done) -> list[Result]:
        results = []
        bar = progress_bar(figures, desc="reproduce", unit="fig", enabled=progress, leave=True)
        for fig in bar:
            bar.set_postfix_str(fig.label)
            results.append(self.figure(fig))
            if done is not None:
                done(results[-1])
        return results

    def _config(self, name: str, kind: Kind) -> Any:
        assert kind.schema is not None  # figures with a config have a kind that runs one
        return load_config(self.configs / name, kind.schema(), kind.quick if self.quick else ())

    def figure(self, fig: Figure) -> Result:
        kind = KINDS[fig.kind]
        cfg = None
        if fig.config is not None:
            if not (self.configs / fig.config).is_file():
                return _result(fig, missing=f"configs/{fig.config} does not exist yet")
            cfg = self._config(fig.config, kind)
            run = kind.run(cfg)
        else:
            absent = [k for k in fig.uses if k not in self.runs]
            if absent:
                return _result(fig, missing=f"{', '.join(absent)} did not run")
            run = kind.run({k: self.runs[k] for k in fig.uses})
        if fig.reference is not None:
            if fig.reference not in self.runs:
                return _result(fig, missing=f"{fig.reference} did not run")
            run = dataclasses.replace(run, reference=self.runs[fig.reference])
        tables: list[Table] = []
        other_reading = fig.alternative if not self.quick else None  # the full run's only
        if other_reading is not None and (self.configs / other_reading).is_file():
            other = kind.run(self._config(other_reading, kind))
            tables.append(alternative_table(other_reading, [c(other) for c in fig.checks]))
            run = dataclasses.replace(run, alternative=other)
        self.runs[fig.key] = run
        image = None
        if self.images is not None:
            kind.draw(run, fig.label, Path(self.images) / f"{fig.key}.png")
            image = (IMAGES / f"{fig.key}.png").as_posix()
        numbers = tuple(kind.numbers(run))
        checks = tuple(check(run) for check in fig.checks)
        if fig.family is not None and fig.family.seeds(self.quick):
            family = self.family(fig, cfg, kind)
            if family is not None:
                tables.append(family)
        for sweep in fig.sweeps:
            values = sweep.run_values(self.quick)
            if not values:
                continue
            variants = [sweep.apply(cfg, v) for v in values]
            swept = kind.batch(variants) if fig.kind == "control" and kind.batch else None
            swept = swept or [kind.run(v) for v in variants]
            if fig.reference is not None:
                ref = self.runs[fig.reference]
                swept = [dataclasses.replace(r, reference=ref) for r in swept]
            tables.append(sweep_table(sweep, values, swept, fig))
        if fig.learned and not self.quick:
            learned = learned_motions(fig.kind, cfg, self.networks.get())
            exact = learned.pop("exact", run)
            tables.append(learned_table(exact, learned, self.networks.get()))
        return _result(fig, numbers=numbers, checks=checks, tables=tuple(tables), image=image)

    def family(self, fig: Figure, cfg: Any, kind: Kind) -> Table | None:
        """Run the figure's scene family; its table (None if a figure it needs has none)."""
        assert fig.family is not None
        seeds = list(fig.family.seeds(self.quick))
        if any(k not in self.families for k in fig.needs):
            return None
        if cfg is None:  # a comparison: the compared figures' runs of the same scenes
            runs = [
                Comparison({k: self.families[k][i] for k in fig.uses}) for i in range(len(seeds))
            ]
        else:
            assert kind.batch is not None
            runs = kind.batch(
                [scenes.apply(cfg, scenes.scene(fig.family.scene, cfg, s)) for s in seeds]
            )
        if fig.reference is not None:
            refs = self.families[fig.reference]
            runs = [dataclasses.replace(r, reference=ref) for r, ref in zip(runs, refs)]  # type: ignore[call-arg]
        self.families[fig.key] = runs
        return family_table(fig, seeds, [[c(r) for c in fig.checks] for r in runs])
