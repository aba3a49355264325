"""Reproduce the paper end to end: a registry of its figures, their runs, numbers and verdicts.

Every figure vanet reproduces is one :class:`Figure` in :data:`FIGURES`
(:mod:`~vanet.app.reproduce.registry`): the paper's setting and claim quoted verbatim (fragments of one
passage are joined by " … "), the config that runs it and the overrides of the quick mode, and the
checks (:mod:`~vanet.app.reproduce.checks`, ``vanet.app.reproduce.checks.reaches`` etc., thresholds declared in :mod:`~vanet.app.reproduce.thresholds`)
that turn the claim into measured numbers and a verdict; where the paper does not print a scene, a
family of random scenes of its kind (:mod:`~vanet.app.reproduce.scenes`, run in batches by
:mod:`~vanet.app.reproduce.batch`); where it leaves a setting open, a sweep of it; and for the
generation figures and Fig. 14 the same runs with learned networks
(:mod:`~vanet.app.reproduce.learned`). :func:`reproduce` (:mod:`~vanet.app.reproduce.runner`) runs the
figures through the library (training, generation, control; :mod:`~vanet.app.reproduce.figure_runs`), draws
each one's picture and returns a :class:`Result` per figure (:mod:`~vanet.app.reproduce.results`);
:func:`render` (:mod:`~vanet.app.reproduce.report`) turns the results into the Markdown report
(``docs/reproduction.md``), opened by the deviations from the printed text and the rule for the
settings the paper leaves open (:mod:`~vanet.app.reproduce.deviations`). Every number in the report is
rendered with :data:`DIGITS` significant digits, so that the report of a run is reproducible to that
precision and a test can regenerate and diff it; the results are also written as JSON beside the
images, and the report is a pure function of them (:func:`render`).

A figure whose config does not exist yet is reported as "not run" with the missing file: no numbers
are invented for it.
"""

from vanet.app.reproduce import checks
from vanet.app.reproduce.deviations import DEVIATIONS, RULES
from vanet.app.reproduce.figure_runs import Comparison, Motion, Training
from vanet.app.reproduce.figures import KINDS, Family, Figure, Kind, Sweep
from vanet.app.reproduce.registry import FIGURES, select
from vanet.app.reproduce.report import (
    IMAGES,
    REPORT,
    RESULTS,
    Stage,
    check_out,
    main_part,
    read_results,
    render,
    staged_report,
    write_results,
)
from vanet.app.reproduce.results import DIGITS, Check, Number, Result, Table, fmt
from vanet.app.reproduce.runner import reproduce
from vanet.app.reproduce.thresholds import THRESHOLDS, Threshold

__all__ = [
    "DEVIATIONS",
    "DIGITS",
    "FIGURES",
    "IMAGES",
    "KINDS",
    "REPORT",
    "RESULTS",
    "RULES",
    "THRESHOLDS",
    "Check",
    "Comparison",
    "Family",
    "Figure",
    "Kind",
    "Motion",
    "Number",
    "Result",
    "Stage",
    "Sweep",
    "Table",
    "Threshold",
    "Training",
    "check_out",
    "checks",
    "fmt",
    "main_part",
    "read_results",
    "render",
    "reproduce",
    "select",
    "staged_report",
    "write_results",
]
