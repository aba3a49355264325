"""Running the figures: each through the library, its picture, its numbers and its checks."""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import torch
from tqdm import tqdm

from vanet.config import load_config
from vanet.reproduce.figures import KINDS, Figure
from vanet.reproduce.report import IMAGES
from vanet.reproduce.results import Result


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
    bar = tqdm(figures, desc="reproduce", unit="fig", file=sys.stderr, disable=not progress)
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
