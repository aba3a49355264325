"""The README and the ``--help`` examples cannot rot: every command in them runs (issue #12).

The commands of the README's ``bash`` blocks and the examples at the end of every command's
``--help`` run in order on a temporary copy of the repository, in-process, shortened only by the
arguments :data:`SHORTENING` appends. The README's Python example runs too, and its first
motion is the command's file of the same config, bitwise. Install steps, the test suite itself,
``tensorboard`` and ``torchrun`` are not run; the files they name must exist.
"""

from __future__ import annotations

import py_compile
import re
import runpy
import shlex
import shutil
import sys
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest
from conftest import ROOT

from vanet.app.cli import available_commands, build_parser, main

README = (ROOT / "README.md").read_text()
#: What the copy of the repository leaves out: version control, outputs, caches.
IGNORE = shutil.ignore_patterns(
    ".git", "runs", ".venv", "__pycache__", "*.egg-info", ".*_cache", ".hypothesis", "build", "dist"
)


def shell_commands(block: str) -> list[list[str]]:
    """The simple commands of a ``bash`` block: lines joined at ``\\``, split at ``&&``."""
    found = []
    for line in block.replace("\\\n", " ").splitlines():
        words = shlex.split(line, comments=True)
        while words:
            cut = words.index("&&") if "&&" in words else len(words)
            found.append(words[:cut])
            words = words[cut + 1 :]
    return [[w for i, w in enumerate(c) if not _assignment(c, i)] for c in found if c]


def _assignment(words: list[str], i: int) -> bool:
    """Whether ``words[i]`` is a leading environment assignment (``NAME=value cmd``)."""
    return all(re.fullmatch(r"[A-Z_][A-Z0-9_]*=\S*", w) for w in words[: i + 1])


def readme_commands() -> list[list[str]]:
    """Every command of the README's ``bash`` blocks, in order."""
    blocks = re.findall(r"```bash\n(.*?)```", README, re.S)
    return [c for block in blocks for c in shell_commands(block)]


#: How the long commands are shortened: command prefix -> the arguments appended (None: not run,
#: only compiled: the benchmarks take minutes each and rewrite benchmarks/results/).
SHORTENING: dict[str, list[str] | None] = {
    "vanet train": [
        "--set",
        "training.iterations=1",
        "--set",
        "data.grid=[0.0,1.0]",
        "--set",
        "data.samples=256",
    ],
    "vanet generate": ["--set", "generation.solver.max_steps=2"],
    "vanet control": ["--set", "control.t_final=0.1"],
    "vanet reproduce": ["--quick", "--only", "fig8a"],
    "python benchmarks/": None,
}
for _script, _command in (("train", "train"), ("generate", "generate"), ("control", "control")):
    SHORTENING[f"python scripts/{_script}.py"] = SHORTENING[f"vanet {_command}"]
SHORTENING["python scripts/reproduce.py"] = SHORTENING["vanet reproduce"]


def shortening() -> dict[str, list[str] | None]:
    """Command prefix -> the arguments appended (None: not run)."""
    return dict(SHORTENING)


def shortened(words: list[str], table: dict[str, list[str] | None]) -> list[str] | None:
    """``words`` with the table's arguments appended (None: the table says it is not run)."""
    line = " ".join(words)
    for prefix, appended in table.items():
        if line == prefix or line.startswith(prefix + ("" if prefix.endswith("/") else " ")):
            return None if appended is None else [*words, *appended]
    return words


def named_files(words: list[str]) -> list[str]:
    """The repository files a command names (scripts, configs)."""
    return [w for w in words if re.fullmatch(r"(configs|scripts|benchmarks)/\S+\.(py|yaml)", w)]


@pytest.fixture
def copy(tmp_path, monkeypatch) -> Path:
    """A copy of the repository as the current directory."""
    repo = tmp_path / "repo"
    shutil.copytree(ROOT, repo, ignore=IGNORE)
    monkeypatch.chdir(repo)
    return repo


def run(words: list[str], repo: Path, table, capsys) -> str | None:
    """Run one command in the copy; return why it failed (None: it ran, or is not to be run)."""
    for name in named_files(words):
        if not (repo / name).is_file():
            return f"{name} does not exist"
    if words[0] == "pip" or words[:3] == ["python", "-m", "pytest"]:
        return None  # install steps, and this test suite itself
    if words[0] in ("tensorboard", "torchrun"):
        return None  # long-running or multi-process launchers: their files exist (above)
    argv = shortened(words, table)
    if argv is None:
        for name in named_files(words):
            py_compile.compile(str(repo / name), doraise=True)
        return None
    if argv[0] == "vanet":
        status = main(argv[1:])
    elif argv[0] == "python" and argv[1].startswith("scripts/"):
        saved = sys.argv
        sys.argv = argv[1:]
        try:
            runpy.run_path(str(repo / argv[1]), run_name="__main__")
            status = 0
        except SystemExit as exc:
            status = exc.code
        finally:
            sys.argv = saved
    else:
        return "not a command this test knows how to run: add it to test_readme.run"
    plt.close("all")  # commands run in-process: their figures would pile up
    err = capsys.readouterr().err
    return None if status == 0 else f"exit status {status}: {err.strip().splitlines()[-1:]}"


def run_all(commands: list[list[str]], repo: Path, capsys) -> list[str]:
    """Run ``commands`` in order (each distinct one once); the failures, one line each."""
    table, seen, failures = shortening(), set(), []
    for words in commands:
        if tuple(words) in seen:
            continue
        seen.add(tuple(words))
        why = run(words, repo, table, capsys)
        if why is not None:
            failures.append(f"{shlex.join(words)}: {why}")
    return failures


def help_examples() -> list[list[str]]:
    """The examples that end each command's ``--help``, and its ``--set`` example.

    The ``--set`` example is checked on the config of the command's examples by ``vanet info``,
    which reads a config with its command's schema: the key must exist there.
    """
    found = []
    subparsers = build_parser()._subparsers._group_actions[0].choices  # noqa: SLF001 - argparse's
    for name, module in available_commands().items():
        examples = [shlex.split(e, comments=True) for e in getattr(module, "EXAMPLES", ())]
        found += examples
        texts = [a.help or "" for a in subparsers[name]._actions if a.dest == "overrides"]  # noqa: SLF001
        config = next((w for e in examples for w in e if w.endswith(".yaml")), None)
        for key in re.findall(r"e\.g\. --set (\S+)", " ".join(texts)):
            assert config is not None, f"vanet {name} --help: an example with a config is needed"
            found.append(["vanet", "info", config, "--set", key])
    return found


def test_the_readme_is_parsed():
    commands = readme_commands()
    table = shortening()
    assert ["python", "scripts/train.py"] in commands  # the quick start's main job ...
    assert ["python", "scripts/generate.py", "--config", "configs/fig8b_trained.yaml"] in commands
    assert sum(c[0] == "vanet" for c in commands) >= 10
    assert table["vanet train"][:2] == ["--set", "training.iterations=1"]
    assert table["python benchmarks/"] is None
    assert shortened(["vanet", "generate", "x.yaml"], table) == [
        "vanet",
        "generate",
        "x.yaml",
        "--set",
        "generation.solver.max_steps=2",
    ]


def test_every_command_has_help_examples():
    examples = help_examples()
    assert {c[1] for c in examples} >= {"info", "generate", "control", "train"}
    assert ["vanet", "info", "configs/fig8a.yaml", "--set", "generation.solver.max_steps=500"] in (
        examples
    )


def test_the_quick_start_is_two_commands():
    quick = README.split("## Quick start", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```bash\n(.*?)```", quick, re.S)
    lines = [ln for b in blocks for ln in b.splitlines() if ln and not ln.startswith("#")]
    assert len(lines) == 2
    assert lines[1] == 'pip install torch==2.13.0 && pip install -e ".[test]" && python -m pytest'


@pytest.mark.slow
def test_every_command_of_the_readme_and_the_help_runs(copy, capsys):
    # One sequence on one copy: the quick start's training feeds its generation, and a command
    # in both the README and a --help runs once.
    assert run_all(readme_commands() + help_examples(), copy, capsys) == []


@pytest.mark.slow
def test_the_python_example_runs_and_is_the_commands_run(tmp_path, monkeypatch, capsys):
    blocks = re.findall(r"```python\n(.*?)```", README, re.S)
    assert len(blocks) == 1 and "import vanet" in blocks[0]
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "readme"}
    exec(compile(blocks[0], "README.md[python]", "exec"), namespace)  # noqa: S102 - our README
    traj, fig8b = namespace["traj"], namespace["fig8b"]
    assert [s.value for s in traj.status] == ["converged"]  # Fig. 8(a) reaches G
    assert fig8b.status[0].value in {"converged", "stationary"}  # at rest (learned networks)
    out = tmp_path / "fig8a"
    assert (
        main(["generate", str(ROOT / "configs" / "fig8a.yaml"), "--out", str(out), "--quiet"]) == 0
    )
    saved = np.load(out / "trajectory.npz")
    for key, value in traj.arrays().items():
        expected = np.asarray(value)
        assert np.array_equal(saved[key], expected, equal_nan=expected.dtype.kind == "f"), key
