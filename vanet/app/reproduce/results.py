"""What a figure's reproduction yields: measured numbers, checks and the result, and their format.

Every number in the report is rendered with :data:`DIGITS` significant digits (:func:`fmt`), so that
the report of a run is reproducible to that precision and a test can regenerate and diff it.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

#: Significant digits of every number in the report (the precision a regenerated report is diffed at).
DIGITS = 3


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
        claim: What the claim requires, in words, with its thresholds' values.
        passed: Whether the run meets it.
        measured: What was measured, rendered with :data:`DIGITS` digits.
        thresholds: The names of the :data:`~vanet.app.reproduce.thresholds.THRESHOLDS` it compares
            against (none for a comparison without a tolerance, e.g. "never inside an obstacle").
        paper: Whether the paper claims it; False for a check "beyond the paper", which is reported
            but does not enter the verdict.
    """

    claim: str
    passed: bool
    measured: str
    thresholds: tuple[str, ...] = ()
    paper: bool = True


@dataclasses.dataclass(frozen=True)
class Table:
    """A table of a figure's section beside its checks: a scene family, learned networks, a sweep.

    Attributes:
        title: What the table shows (a sentence).
        columns: The column headers.
        rows: The cells, already rendered.
        note: A paragraph below it ("" for none).
    """

    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple[str, ...], ...]
    note: str = ""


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
        checks: The claim's requirements, measured (and those beyond the paper).
        tables: The figure's other tables.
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
    tables: tuple[Table, ...] = ()
    image: str | None = None
    missing: str | None = None

    @property
    def verdict(self) -> str:
        """``reproduced``, ``differs: <the unmet requirements, measured>`` or ``not run: <why>``."""
        if self.missing is not None:
            return f"not run: {self.missing}"
        failed = [f"{c.claim} (measured: {c.measured})" for c in self.unmet]
        return "reproduced" if not failed else "differs: not met: " + "; ".join(failed)

    @property
    def summary(self) -> str:
        """The verdict in short: the word and, when it differs, the unmet requirements."""
        if self.missing is not None:
            return self.verdict
        failed = [c.claim for c in self.unmet]
        return "reproduced" if not failed else "differs: not met: " + "; ".join(failed)

    @property
    def unmet(self) -> list[Check]:
        """The paper's requirements the run does not meet (those beyond the paper do not count)."""
        return [c for c in self.checks if c.paper and not c.passed]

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
        fields["checks"] = tuple(
            Check(**{**c, "thresholds": tuple(c["thresholds"])}) for c in data["checks"]
        )
        fields["tables"] = tuple(
            Table(
                t["title"],
                tuple(t["columns"]),
                tuple(tuple(row) for row in t["rows"]),
                t["note"],
            )
            for t in data["tables"]
        )
        return cls(**fields)


def _tuple(value: Any) -> Any:
    return tuple(value) if isinstance(value, list) else value
