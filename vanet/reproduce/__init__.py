"""Reproduce the paper end to end: a registry of its figures, their runs, numbers and verdicts.

Every figure vanet reproduces is one :class:`Figure` in :data:`FIGURES`
(:mod:`~vanet.reproduce.figures`): the paper's setting and claim quoted verbatim (fragments of one
passage are joined by " … "), the config that runs it and the overrides of the quick mode, and the
checks (:mod:`~vanet.reproduce.checks`, thresholds in :mod:`~vanet.reproduce.thresholds`) that turn
the claim into measured numbers and a verdict. :func:`reproduce` (:mod:`~vanet.reproduce.runner`)
runs the figures through the library (training, generation, control; :mod:`~vanet.reproduce.runs`),
draws each one's picture and returns a :class:`Result` per figure (:mod:`~vanet.reproduce.results`);
:func:`render` (:mod:`~vanet.reproduce.report`) turns the results into the Markdown report
(``docs/reproduction.md``). Every number in the report is rendered with :data:`DIGITS` significant
digits, so that the report of a run is reproducible to that precision and a test can regenerate and
diff it; the results are also written as JSON beside the images, and the report is a pure function
of them (:func:`render`).

A figure whose config does not exist yet is reported as "not run" with the missing file: no numbers
are invented for it.
"""

from vanet.reproduce.checks import (
    both_learn,
    displacement_smallest_with_q2,
    every_joint_turns,
    fixed_joints_hold,
    h_never_rises,
    limits_hold,
    links_never_overlap,
    links_overlap,
    manipulability_largest_with_q3,
    no_collision,
    reaches,
    recursive_learns_faster,
    virtual_points_toward_base,
    virtual_points_toward_goal,
    weights_converge,
)
from vanet.reproduce.figures import FIGURES, KINDS, Figure, Kind, select
from vanet.reproduce.report import (
    IMAGES,
    REPORT,
    RESULTS,
    read_results,
    render,
    staged_report,
    write_results,
)
from vanet.reproduce.results import DIGITS, Check, Number, Result, fmt
from vanet.reproduce.runner import reproduce
from vanet.reproduce.runs import Comparison, Motion, Training

__all__ = [
    "DIGITS",
    "FIGURES",
    "IMAGES",
    "KINDS",
    "REPORT",
    "RESULTS",
    "Check",
    "Comparison",
    "Figure",
    "Kind",
    "Motion",
    "Number",
    "Result",
    "Training",
    "both_learn",
    "displacement_smallest_with_q2",
    "every_joint_turns",
    "fixed_joints_hold",
    "fmt",
    "h_never_rises",
    "limits_hold",
    "links_never_overlap",
    "links_overlap",
    "manipulability_largest_with_q3",
    "no_collision",
    "reaches",
    "read_results",
    "recursive_learns_faster",
    "render",
    "reproduce",
    "select",
    "staged_report",
    "virtual_points_toward_base",
    "virtual_points_toward_goal",
    "weights_converge",
    "write_results",
]
