"""Progress on stderr: a tqdm bar on a terminal, a few plain lines in a log, nothing with --quiet."""

from __future__ import annotations

import io

import pytest
from conftest import CONFIGS
from tqdm import tqdm

from vanet import progress
from vanet.app.cli import main


class Clock:
    """A monotonic clock that the test moves."""

    def __init__(self):
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_lines_come_every_period_and_at_the_end():
    clock, out = Clock(), io.StringIO()
    bar = progress.Lines(desc="train", total=100, unit="it", file=out, period=5.0, clock=clock)
    for _ in range(100):
        clock.now += 0.3  # 30 s in all: lines at 5.1, 10.2, 15.3, 20.4, 25.5 s and the end
        bar.update(1)
        bar.set_postfix(E_v="1e-3")
    bar.close()
    bar.close()  # once
    text = out.getvalue()
    assert "\r" not in text and text.endswith("\n")
    lines = text.splitlines()
    assert len(lines) == 6
    assert lines[0] == "train: 17/100 it (17%) [00:05<00:24] E_v=1e-3"
    assert lines[-1].startswith("train: 100/100 it (100%) [00:30<00:00]")


def test_a_float_count_without_a_total_and_the_final_line():
    clock, out = Clock(), io.StringIO()
    bar = progress.Lines(desc="control", unit="s", decimals=2, file=out, clock=clock)
    bar.update(0.125)
    clock.now = 1.0
    with bar:
        bar.update(0.5)
    assert out.getvalue() == "control: 0.62 s [00:01]\n"  # 0.625 s, fewer than 5 s: only the end


def test_iterating_counts_each_item_and_disabled_prints_only_messages():
    out = io.StringIO()
    assert list(progress.Lines(range(3), desc="fig", file=out, period=0.0)) == [0, 1, 2]
    assert [line.split(" [")[0] for line in out.getvalue().splitlines()] == [
        "fig: 1/3 it (33%)",  # the iterable's length is the total: a share done, a time left
        "fig: 2/3 it (67%)",
        "fig: 3/3 it (100%)",
    ]
    quiet = io.StringIO()
    bar = progress.Lines(desc="x", total=2, file=quiet, enabled=False, period=0.0)
    bar.update(2)
    bar.write("interrupted: kept")
    bar.close()
    assert quiet.getvalue() == "interrupted: kept\n"


def test_a_terminal_gets_a_tqdm_bar_and_a_log_plain_lines(monkeypatch):
    monkeypatch.setattr("sys.stderr", Terminal())
    for enabled, kind in ((True, tqdm), (False, progress.Lines)):
        with progress.bar(desc="x", total=3, enabled=enabled) as bar:
            assert isinstance(bar, kind)
    monkeypatch.setattr("sys.stderr", io.StringIO())
    with progress.bar(desc="x", total=3) as bar:
        assert isinstance(bar, progress.Lines)


@pytest.mark.parametrize("quiet", [False, True])
def test_a_training_run_logs_a_few_plain_lines_or_none(tmp_path, capsys, monkeypatch, quiet):
    monkeypatch.setattr(progress, "PERIOD", 0.0)  # a line per iteration: 3 iterations, 3 lines
    args = ["train", "--set", "training.iterations=3", "--out", str(tmp_path / "run")]
    assert main(args + ["--quiet"] * quiet) == 0
    err = capsys.readouterr().err  # not a terminal: pytest captures it
    assert "\r" not in err
    if quiet:
        assert err == ""
    else:
        lines = err.splitlines()
        assert err.endswith("\n") and len(lines) == 3
        assert all(line.startswith("train recursive: ") for line in lines)
        assert lines[-1].startswith("train recursive: 3/3 it (100%)")


def test_a_generation_run_in_a_log_prints_its_end(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(
        "vanet.app.recipes.generate_recipe.viz.animation", lambda *a, **k: None
    )  # the GIF
    monkeypatch.setattr(progress, "PERIOD", 1e9)  # no periodic line: only the end
    assert main(["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(tmp_path / "g")]) == 0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "\r" not in err
    assert err.startswith("generation: ") and err.endswith(" running=0\n")  # all elements done


def test_a_block_that_ends_early_ends_the_bar_at_its_total(monkeypatch):
    # A simulation at rest at t = 10.8 s of t_final = 30 s is done: 100 %, not 36 %.
    clock, out = Clock(), io.StringIO()
    with progress.Lines(desc="control", total=30.0, unit="s", file=out, clock=clock) as bar:
        bar.update(10.8)
    assert out.getvalue().startswith("control: 30/30 s (100%)")
    out = io.StringIO()
    with pytest.raises(KeyboardInterrupt):  # interrupted: the count where it stopped
        with progress.Lines(desc="control", total=30.0, unit="s", file=out, clock=clock) as bar:
            bar.update(10.8)
            raise KeyboardInterrupt
    assert out.getvalue().startswith("control: 10.8/30 s (36%)")
    monkeypatch.setattr("sys.stderr", Terminal())
    with progress.bar(desc="control", total=30.0) as live:
        live.update(10.8)
    assert isinstance(live, tqdm) and live.n == 30.0


def test_a_batched_generation_counts_its_goals(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(progress, "PERIOD", 1e9)  # no periodic line: only the end
    args = ["generate", str(CONFIGS / "fig8a.yaml"), "--out", str(tmp_path / "g")]
    sets = ["--set", "generation.random_goals=3", "--set", "generation.solver.max_steps=3"]
    monkeypatch.setattr("vanet.app.recipes.generate_recipe.viz.animation", lambda *a, **k: None)
    assert main([*args, *sets]) == 0
    err = capsys.readouterr().err
    assert err.startswith("generation: 3/3 goal (100%) [") and err.endswith(" running=0\n")
