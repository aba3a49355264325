"""The tables beside a figure's checks: its scene family, its sweeps, another reading of the paper."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from vanet.app.reproduce.figures import Figure, Sweep
from vanet.app.reproduce.results import Check, Table, fmt

#: At most this many failing seeds are listed.
SEEDS_SHOWN = 12


def _seeds(seeds: Sequence[int]) -> str:
    if not seeds:
        return "—"
    shown = ", ".join(map(str, seeds[:SEEDS_SHOWN]))
    return shown + (f", … ({len(seeds) - SEEDS_SHOWN} more)" if len(seeds) > SEEDS_SHOWN else "")


def _span(seeds: Sequence[int]) -> str:
    return f"{seeds[0]}–{seeds[-1]}" if len(seeds) > 1 else str(seeds[0])


def family_table(fig: Figure, seeds: Sequence[int], checks: Sequence[Sequence[Check]]) -> Table:
    """How often each check holds over the figure's scene family, and in which scenes it fails.

    Args:
        fig: The figure.
        seeds: The scenes' seeds.
        checks: Per scene, the figure's checks.
    """
    assert fig.family is not None
    rows = []
    n = len(seeds)
    for i, first in enumerate(checks[0]):
        failed = [s for s, cs in zip(seeds, checks) if not cs[i].passed]
        rows.append(
            (
                first.claim + ("" if first.paper else " (beyond the paper)"),
                f"{n - len(failed)} of {n}",
                _seeds(failed),
            )
        )
    failed = [s for s, cs in zip(seeds, checks) if any(c.paper and not c.passed for c in cs)]
    rows.append(("**all of the paper's claims**", f"{n - len(failed)} of {n}", _seeds(failed)))
    return Table(
        f"The claim on {n} random scenes of the same kind (`{fig.family.scene}` scenes, seeds "
        f"{_span(seeds)}: `vanet.app.reproduce.scenes.scene({fig.family.scene!r}, cfg, seed)`; the "
        "pictured scene above is the config's)",
        ("the claim requires", "holds in", "fails in seeds"),
        tuple(rows),
    )


def _value(value: Any) -> str:
    if isinstance(value, tuple):
        return "(" + ", ".join(fmt(v) for v in value) + ")"
    return fmt(value)


def sweep_table(sweep: Sweep, values: Sequence[Any], runs: Sequence[Any], fig: Figure) -> Table:
    """The figure's checks at every value of a setting the paper leaves open."""
    rows = []
    names: list[str] = []
    for value, run in zip(values, runs):
        checks = [c(run) for c in fig.checks]
        names = [c.claim for c in checks]
        mark = " (the rule)" if value == sweep.rule else ""
        verdict = all(c.passed for c in checks if c.paper)
        errors = [
            f"{run.labels[k]} {fmt(1000 * float(run.error[k]), 'mm')}"
            for k in range(len(run.labels))
            if bool(run.goal[k])
        ]
        rows.append(
            (
                _value(value) + mark,
                *("✓" if c.passed else "✗" for c in checks),
                "reproduced" if verdict else "differs",
                ", ".join(errors) + f" at {run.where()}",
            )
        )
    return Table(
        f"Sensitivity: the claim's outcome over {sweep.setting}, a setting the paper does not print",
        (sweep.setting, *names, "verdict", "final errors"),
        tuple(rows),
    )


def alternative_table(name: str, checks: Sequence[Check]) -> Table:
    """The figure's checks under another reading of the paper (its own config)."""
    return Table(
        f"The other reading, `configs/{name}`",
        ("the claim requires", "measured", ""),
        tuple((c.claim, c.measured, "✓" if c.passed else "✗") for c in checks),
    )
