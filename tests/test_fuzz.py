"""Every shipped config, mutated at random, is either a valid run or one line with exit status 2.

Hypothesis mutates the shipped configs (with their arm files inlined) — values, types, keys, NaN
and ±inf, empty and huge values, deleted and unknown keys — and runs ``vanet info`` on each, and a
1-step ``generate`` / ``control`` / ``train`` on a smaller share (issue #12). Every outcome must be
exit status 0 (then no non-finite number was in the config) or 2 with exactly one line on stderr;
never an exception (a traceback), and no file outside the run directory changes.

The examples are derandomized (the same every run, as CI needs); ``FUZZ_INFO=5000 FUZZ_RUNS=500
python -m pytest tests/test_fuzz.py`` explores further.
"""

from __future__ import annotations

import contextlib
import copy
import io
import math
import os
import tempfile
import warnings
from pathlib import Path
from typing import Any

import matplotlib.pyplot as plt
import pytest
import yaml
from conftest import CONFIGS
from hypothesis import HealthCheck, Phase, event, given, settings
from hypothesis import strategies as st

from vanet.app.cli import main
from vanet.app.config_sources import apply_overrides
from vanet.app.run_directory import MARKER

#: Every shipped config but the arms (included by the others), with its arm file inlined.
SHIPPED = sorted(p for p in CONFIGS.glob("*.yaml"))
#: No "explain" phase: on a failure, the shrunk example is what is needed, sooner.
PHASES = (Phase.explicit, Phase.reuse, Phase.generate, Phase.shrink)
DUMPER = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
#: The command of a config, by the section it has (scene-only configs: ``info`` alone).
COMMANDS = {"generation": "generate", "control": "control", "training": "train"}
#: Overrides that make each command's run a single step (applied after the mutations).
ONE_STEP = {
    "generate": ["generation.solver.max_steps=1"],
    "control": ["control.t_final=0.005"],
    "train": ["training.iterations=1", "data.grid=[0.0, 1.0]", "data.samples=16"],
}


def inlined(path: Path) -> dict:
    """The config at ``path`` with its ``arm:`` file read in (so that mutations reach the arm)."""
    data = yaml.safe_load(path.read_text())
    if isinstance(data.get("arm"), str):
        data["arm"] = yaml.safe_load((path.parent / data["arm"]).read_text())
    return data


BASES = {p.stem: inlined(p) for p in SHIPPED}


def keys_of(node: Any) -> set[str]:
    """Every mapping key in ``node``."""
    if isinstance(node, dict):
        return set(node) | {k for v in node.values() for k in keys_of(v)}
    if isinstance(node, list):
        return {k for v in node for k in keys_of(v)}
    return set()


KEYS = sorted({k for d in BASES.values() for k in keys_of(d)} | {"bogus", ""})
NAN, INF = math.nan, math.inf
SPECIAL = [
    *(0, 1, -1, 2, 3, 7, 2**31, 2**40, 2**63, -(2**63) - 1, 10**30),
    *(0.0, -0.0, 0.5, -2.5, 1e-300, 1e300, -1e300, math.pi, NAN, INF, -INF),
    *(True, False, None, "", "x", "pi", "-pi/2", "pi/0", "2*pi", "1e400", "nan", "inf"),
    *("end-effector", "exact", "goal", "hold", "base", "potential-field", "inverse-distance"),
    *("rk4", "dopri5", "euler", "circle", "capsule", "box", "mlp", "recursive", "cumulative"),
    *("analytic", "urdf", "../escape", "a/b", ".hidden", "sgd", "adam", "cosine", "random"),
]
LEAVES = st.one_of(
    st.sampled_from(SPECIAL),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(min_value=-10, max_value=10),
    st.text(max_size=6),
)
VALUES = st.recursive(
    LEAVES,
    lambda kids: (
        st.lists(kids, max_size=4) | st.dictionaries(st.sampled_from(KEYS), kids, max_size=3)
    ),
    max_leaves=6,
)


def nodes(node: Any, path: tuple = ()) -> list[tuple]:
    """The path of every node below the root (keys and list indices)."""
    found = []
    items = (
        node.items()
        if isinstance(node, dict)
        else enumerate(node)
        if isinstance(node, list)
        else ()
    )
    for k, v in items:
        found.append((*path, k))
        found += nodes(v, (*path, k))
    return found


def at(root: Any, path: tuple) -> Any:
    for k in path:
        root = root[k]
    return root


#: Mutations, weighted by repetition: wild ones for ``info``, mostly plausible ones for the runs.
WILD = ("replace", "replace", "nudge", "nudge", "delete", "insert", "list")
MILD = ("nudge",) * 6 + ("list", "delete")
#: Factors of a nudged number: plausible changes, edges, and huge or undefined ones.
PLAUSIBLE = (0.5, 0.9, 1.1, 2)
EDGES = (-1, 0)
EXTREME = (1e6, 1e300, 10**20, NAN)


def mutate(data: dict, draw, ops: tuple[str, ...] = WILD) -> dict:
    """Apply one to three random mutations to ``data`` in place."""
    for _ in range(draw(st.integers(1, 3))):
        paths = nodes(data)
        op = draw(st.sampled_from(ops))
        if op == "insert" or not paths:
            containers = [()] + [p for p in paths if isinstance(at(data, p), dict)]
            where = at(data, draw(st.sampled_from(containers)))
            where[draw(st.sampled_from(KEYS))] = draw(VALUES)
            continue
        if op == "nudge":
            numbers = [p for p in paths if type(at(data, p)) in (int, float)]
            path = draw(st.sampled_from(numbers or paths))
        else:
            path = draw(st.sampled_from(paths))
        parent, key = at(data, path[:-1]), path[-1]
        if op == "delete":
            del parent[key]
        elif op == "nudge" and type(parent[key]) in (int, float):
            mild = PLAUSIBLE * 4 + EDGES + EXTREME[:1]
            factor = draw(st.sampled_from(mild if ops is MILD else PLAUSIBLE + EDGES + EXTREME))
            value = parent[key] * factor
            parent[key] = (
                round(value) if type(parent[key]) is int and math.isfinite(value) else value
            )
        elif op == "list" and isinstance(parent[key], list):
            parent[key] = draw(st.sampled_from([[], parent[key] * 2, parent[key][:1]]))
        else:
            parent[key] = draw(VALUES)
    return data


def non_finite(node: Any) -> bool:
    """Whether a NaN or ±inf float is anywhere in ``node``."""
    if isinstance(node, float):
        return not math.isfinite(node)
    if isinstance(node, dict):
        return any(non_finite(v) for v in node.values())
    if isinstance(node, list):
        return any(non_finite(v) for v in node)
    return False


def tree(root: Path) -> dict[str, bytes | None]:
    """Every entry under ``root`` but ``runs/``: file -> bytes, directory -> None."""
    return {
        str(p.relative_to(root)): None if p.is_dir() else p.read_bytes()
        for p in sorted(root.rglob("*"))
        if p.relative_to(root).parts[0] != "runs"
    }


def check_outcome(data: dict, argv: list[str]) -> None:
    """Run ``vanet argv`` on ``data`` written as ``fuzz.yaml`` in a fresh directory; judge it."""
    with tempfile.TemporaryDirectory() as tmp:
        home = Path(tmp)
        (home / "fuzz.yaml").write_text(yaml.dump(data, Dumper=DUMPER, allow_unicode=True))
        (home / "notes.txt").write_text("the user's\n")
        before = tree(home)
        cwd = os.getcwd()
        err, out = io.StringIO(), io.StringIO()
        os.chdir(home)
        try:
            with (
                contextlib.redirect_stderr(err),
                contextlib.redirect_stdout(out),
                warnings.catch_warnings(),
            ):
                warnings.simplefilter("error", RuntimeWarning)  # numpy's overflow / invalid value
                status = main([argv[0], "fuzz.yaml", *argv[1:]])
        finally:
            os.chdir(cwd)
            plt.close("all")
        lines = err.getvalue().splitlines()
        event(f"{argv[0]}: exit status {status}")
        assert status in (0, 2), (status, lines)
        if status == 2:
            assert len(lines) == 1 and lines[0].startswith("vanet: error: "), lines
        else:
            sets = [a for flag, a in zip(argv, argv[1:]) if flag == "--set"]
            assert not non_finite(apply_overrides(data, sets)), "a NaN or inf was accepted"
        assert tree(home) == before  # nothing outside the run directory changed
        runs = home / "runs"
        made = sorted(runs.iterdir()) if runs.is_dir() else []
        if status == 2 or argv[0] == "info":
            assert made == []  # a refused run leaves nothing
        else:
            assert len(made) == 1 and (made[0] / MARKER).is_file(), made


@pytest.mark.slow
@settings(
    max_examples=int(os.environ.get("FUZZ_INFO", 400)),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    phases=PHASES,
)
@given(st.data())
def test_info_on_mutated_configs(data):
    name = data.draw(st.sampled_from(sorted(BASES)))
    config = mutate(copy.deepcopy(BASES[name]), data.draw)
    check_outcome(config, ["info"])


@pytest.mark.slow
@settings(
    max_examples=int(os.environ.get("FUZZ_RUNS", 25)),
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    phases=PHASES,
)
@given(st.data())
def test_one_step_runs_of_mutated_configs(data):
    name = data.draw(st.sampled_from(sorted(n for n, d in BASES.items() if set(d) & set(COMMANDS))))
    base = BASES[name]
    command = next(c for s, c in COMMANDS.items() if s in base)
    config = mutate(copy.deepcopy(base), data.draw, MILD)
    overrides = [a for o in ONE_STEP[command] for a in ("--set", o)]
    check_outcome(config, [command, *overrides, "--quiet"])
