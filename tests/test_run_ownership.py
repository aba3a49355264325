"""A run directory's ownership is exact, one writer at a time, and signals clean up (issue #26).

Each case runs real ``vanet`` processes and checks the exit status, the one line on stderr, and
that the tree (the user's files included) is byte-for-byte unchanged except the run directory.
A signal is sent at a chosen phase by the process to itself (a driver wraps the function that
marks the phase), so the phase is exact, not a matter of timing.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
from conftest import CONFIGS, ROOT, tree

from vanet.app.cli import main
from vanet.app.run_directory import MARKER, STAGING
from vanet.uninterruptible import uninterruptible

FIG8A = str(CONFIGS / "fig8a.yaml")
FIG12A = str(CONFIGS / "fig12a.yaml")
TRAIN = str(CONFIGS / "train.yaml")
#: Two accepted steps: a complete run that costs little to plot.
GEN_SHORT = ["--set", "generation.solver.max_steps=2", "--quiet"]
CTL_SHORT = ["--set", "control.t_final=0.05", "--quiet"]
#: Iterations over the 2^5 postures of a two-value grid, a checkpoint every one.
TRAIN_SHORT = ["--set", "data.grid=[0.0, 1.0]", "--set", "training.checkpoint_every=1", "--quiet"]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
#: The refusal of a run into a directory another process is writing.
BUSY = (
    "vanet: error: --out race: another vanet process is writing there; wait for it to end or "
    "name another directory"
)

#: Runs ``vanet ARGS``; with PHASE=module:function, that function sends SIGNAL to this process
#: (after doing its work if WHEN=after) the first time it is called.
DRIVER = textwrap.dedent(
    """
    import importlib, os, signal, sys
    phase, when, signum = os.environ.get("PHASE"), os.environ.get("WHEN"), os.environ.get("SIGNAL")
    if phase:
        module, name = phase.split(":")
        mod = importlib.import_module(module)
        original, fired = getattr(mod, name), []

        def wrapped(*args, **kwargs):
            if when != "after" and not fired:
                fired.append(1)
                os.kill(os.getpid(), getattr(signal, signum))
            result = original(*args, **kwargs)
            if when == "after" and not fired:
                fired.append(1)
                os.kill(os.getpid(), getattr(signal, signum))
            return result

        setattr(mod, name, wrapped)
    from vanet.app.cli import main
    sys.exit(main(sys.argv[1:]))
    """
)


def vanet(args: list[str], cwd: Path, **env: str) -> subprocess.CompletedProcess:
    """``vanet args`` in a new process in ``cwd`` (``env``: the driver's PHASE, WHEN, SIGNAL)."""
    return subprocess.run(
        [sys.executable, "-c", DRIVER, *args],
        cwd=cwd,
        env={**ENV, **env},
        capture_output=True,
        text=True,
        timeout=600,
    )


def started(args: list[str], cwd: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-c", DRIVER, *args],
        cwd=cwd,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def wait_for(path: Path, proc: subprocess.Popen) -> None:
    """Until ``path`` exists (the process is that far), or fail if the process ends first."""
    while not path.exists():
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.05)


def staging(root: Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob(f"*{STAGING}"))


def entries(out: Path) -> list[str]:
    return json.loads((out / MARKER).read_text())["entries"]


# -- the marker lists what vanet wrote, when it wrote it --------------------------------------


@pytest.mark.slow
def test_a_note_written_while_training_survives_the_rerun(home):
    proc = started(["train", TRAIN, *TRAIN_SHORT, "--set", "training.iterations=3000"], home)
    out = home / "runs" / "train"
    wait_for(out / "checkpoint.pt", proc)
    (out / "note.txt").write_text("written while it trains\n")
    proc.send_signal(signal.SIGINT)
    assert proc.wait(timeout=300) == 130
    assert "note.txt" not in entries(out)
    before = tree(home, skip=out)
    result = vanet(["train", TRAIN, *TRAIN_SHORT, "--overwrite"], home)
    assert result.returncode == 0, result.stderr
    assert (out / "note.txt").read_text() == "written while it trains\n"
    assert "note.txt" not in entries(out)
    assert tree(home, skip=out) == before


@pytest.mark.slow
@pytest.mark.parametrize("signum", ["SIGTERM", "SIGHUP"])
def test_a_file_added_after_a_signal_survives_the_rerun(home, signum):
    phase = {"PHASE": "vanet.training.trainer:save_checkpoint", "WHEN": "after"}
    result = vanet(["train", TRAIN, *TRAIN_SHORT], home, **phase, SIGNAL=signum)
    status = 128 + getattr(signal, signum)
    assert result.returncode == status, result.stderr
    assert result.stderr.splitlines() == [
        "interrupted: runs/train keeps the checkpoint of iteration 1 (continue with --resume)",
        f"vanet: terminated ({signum})",
    ]
    out = home / "runs" / "train"
    assert sorted(entries(out)) == [".checkpoint.pt.tmp", "checkpoint.pt", "config.yaml", "tb"]
    (out / "after.txt").write_text("added after the crash\n")
    before = tree(home, skip=out)
    result = vanet(["train", TRAIN, *TRAIN_SHORT, "--overwrite"], home)
    assert result.returncode == 0, result.stderr
    assert (out / "after.txt").read_text() == "added after the crash\n"
    assert tree(home, skip=out) == before
    assert staging(home) == []


@pytest.mark.slow
def test_a_fresh_training_over_a_trained_model_needs_a_flag(home, capsys):
    args = ["train", TRAIN, *TRAIN_SHORT, "--set", "training.iterations=2"]
    assert main(args) == 0
    before = tree(home)
    assert main(args) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == [
        "vanet: error: --out runs/train: holds a trained model (runs/train/checkpoint.pt of "
        "iteration 2); continue it with --resume, or replace it with --overwrite"
    ]
    assert tree(home) == before  # the 2-iteration model is still there, untouched
    assert main([*args, "--set", "training.iterations=3", "--resume"]) == 0
    assert main([*args, "--overwrite"]) == 0


@pytest.mark.slow
def test_a_comparison_run_over_trained_models_needs_a_flag(home, capsys):
    args = ["train", str(CONFIGS / "fig6.yaml"), *TRAIN_SHORT, "--set", "training.iterations=1"]
    assert main([*args, "--out", "fig6"]) == 0
    before = tree(home)
    assert main([*args, "--out", "fig6"]) == 2
    line = capsys.readouterr().err.splitlines()[-1]
    assert line.startswith("vanet: error: --out fig6: holds a trained model (fig6/cumulative/")
    assert tree(home) == before


def test_resume_and_overwrite_exclude_each_other(home, capsys):
    assert main(["train", TRAIN, "--resume", "--overwrite"]) == 2
    assert "not allowed with argument" in capsys.readouterr().err


# -- one writer at a time -----------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    "command, args",
    [
        ("train", [TRAIN, *TRAIN_SHORT]),
        ("generate", [FIG8A, "--quiet"]),
        ("control", [FIG12A, "--quiet"]),
    ],
)
def test_a_second_run_into_a_directory_being_written_is_refused(home, command, args):
    long = {  # runs that outlast the second process's start (eager: a kernel in the user's
        # cache would finish them in a second or two)
        "train": [
            "--set",
            "training.iterations=1000000",
            "--set",
            "training.checkpoint_every=1000000",
        ],
        "generate": [
            "--set", "generation.random_goals=2000", "--set", "generation.solver.backend=eager"
        ],
        "control": ["--set", "control.random_goals=64", "--set", "control.backend=eager"],
    }[command]  # fmt: skip
    first = started([command, *args, *long, "--out", "race"], home)
    out = home / "race"
    wait_for(out, first)

    def outside() -> dict:  # the tree but the first run's directory and its staging
        return {k: v for k, v in tree(home, skip=out).items() if STAGING not in k}

    before = outside()
    second = vanet([command, *args, "--out", "race"], home)
    assert second.returncode == 2
    assert second.stderr.splitlines() == [BUSY]
    assert outside() == before
    first.send_signal(signal.SIGTERM)
    assert first.wait(timeout=300) == 143
    assert staging(home) == []


@pytest.mark.slow
def test_a_training_being_written_is_refused_for_that_not_for_its_model(home):
    long = ["--set", "training.iterations=1000000", "--out", "race"]
    first = started(["train", TRAIN, *TRAIN_SHORT, *long], home)
    wait_for(home / "race" / "checkpoint.pt", first)  # a trained model, still being trained
    for flag in ([], ["--resume"]):  # neither "continue it with --resume" nor a lost model
        second = vanet(["train", TRAIN, *TRAIN_SHORT, "--out", "race", *flag], home)
        assert (second.returncode, second.stderr.splitlines()) == (2, [BUSY])
    first.send_signal(signal.SIGTERM)
    assert first.wait(timeout=300) == 143


# -- signals at each phase -----------------------------------------------------------------------

PHASES = {
    "generate-computing": ("generate", FIG8A, "vanet.app.recipes.generate_recipe:motions", ""),
    "generate-writing": ("generate", FIG8A, "vanet.app.recipes.generate_recipe:save_npz", "after"),
    "control-computing": ("control", FIG12A, "vanet.app.recipes.control_recipe:run_batch", ""),
    "control-writing": ("control", FIG12A, "vanet.app.recipes.control_recipe:save_npz", "after"),
    "train-outputs": ("train", TRAIN, "vanet.app.recipes.train_recipe:save_npz", "after"),
}
SHORT = {"generate": GEN_SHORT, "control": CTL_SHORT, "train": TRAIN_SHORT}


@pytest.mark.slow
@pytest.mark.parametrize("signum", ["SIGTERM", "SIGHUP", "SIGINT"])
@pytest.mark.parametrize("phase", sorted(PHASES))
def test_a_signal_at_any_phase_leaves_no_staging_and_the_tree_unchanged(home, phase, signum):
    command, config, where, when = PHASES[phase]
    out = home / "prev"
    args = [command, config, *SHORT[command], "--out", str(out)]
    assert vanet(args, home).returncode == 0  # a previous run, which must stay as it was
    (out / "mine.txt").write_text("the user's\n")
    before = tree(home, skip=out if command == "train" else None)
    result = vanet([*args, "--overwrite"] if command == "train" else args, home, PHASE=where,
                   WHEN=when, SIGNAL=signum)  # fmt: skip
    status = 128 + getattr(signal, signum)
    assert result.returncode == status, result.stderr
    word = "interrupted" if signum == "SIGINT" else f"terminated ({signum})"
    assert result.stderr.splitlines()[-1] == f"vanet: {word}"
    assert staging(home) == []
    assert tree(home, skip=out if command == "train" else None) == before
    assert (out / "mine.txt").read_text() == "the user's\n"


def test_a_signal_in_an_uninterruptible_block_is_delivered_at_its_end():
    got: list[int] = []

    def handler(signum, frame):
        got.append(signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        with uninterruptible():
            os.kill(os.getpid(), signal.SIGTERM)
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)  # room for the handler to run, were it not held
            assert got == []
        assert got == [signal.SIGTERM]  # once, to the handler the block found
        assert signal.getsignal(signal.SIGTERM) is handler
    finally:
        signal.signal(signal.SIGTERM, previous)


@pytest.mark.slow
def test_a_signal_while_the_run_moves_into_place_waits_for_the_move(home):
    out = home / "runs" / "fig8a"
    phase = {"PHASE": "vanet.app.run_directory:_clear", "WHEN": "", "SIGNAL": "SIGTERM"}
    result = vanet(["generate", FIG8A, *GEN_SHORT], home, **phase)
    assert result.returncode == 143
    assert result.stderr.splitlines() == ["vanet: terminated (SIGTERM)"]
    assert staging(home) == []
    assert sorted(entries(out)) == sorted(p.name for p in out.iterdir() if p.name != MARKER)
    assert "trajectory.npz" in entries(out) and "curves.png" in entries(out)  # complete


@pytest.mark.slow
def test_a_staging_directory_of_a_killed_run_is_removed_by_the_next_run_only(home):
    phase = {"PHASE": "vanet.app.recipes.generate_recipe:save_npz", "WHEN": "after"}
    killed = vanet(["generate", FIG8A, *GEN_SHORT], home, **phase, SIGNAL="SIGKILL")
    assert killed.returncode == -signal.SIGKILL
    runs = home / "runs"
    (left,) = staging(home)  # kill -9 cleans nothing up
    other = runs / f".fig8a-b.abcd1234{STAGING}"  # a killed run's of another name, and
    other.mkdir()
    (other / MARKER).write_text(json.dumps({"vanet": "staging", "entries": ["fig8a-b"]}))
    (runs / f".fig8a.mine{STAGING}").mkdir()  # the user's: no marker of vanet's
    (runs / f".fig8a.mine{STAGING}" / "keep.txt").write_text("mine\n")
    assert main(["generate", FIG8A, *GEN_SHORT]) == 0
    assert not (home / left).exists()
    assert staging(home) == [f"runs/.fig8a-b.abcd1234{STAGING}", f"runs/.fig8a.mine{STAGING}"]
    assert (runs / f".fig8a.mine{STAGING}" / "keep.txt").read_text() == "mine\n"


def _ranks(pid: int) -> list[int]:
    """The live rank processes of ``pid`` (Linux /proc): its children that multiprocessing spawned.

    Not its other children: multiprocessing's resource tracker, which ends by itself once its
    parent is gone, a moment after it.
    """
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            try:
                if b"spawn_main" in Path(f"/proc/{child}/cmdline").read_bytes():
                    found.append(int(child))
            except OSError:  # ended meanwhile
                pass
    return found


@pytest.mark.slow
@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs Linux /proc")
def test_a_signal_to_a_run_over_processes_ends_them_all_and_leaves_no_staging(home):
    args = ["generate", str(CONFIGS / "fig8c.yaml"), "--quiet", "--nproc", "2"]
    proc = started([*args, "--set", "generation.random_goals=3000", "--split", "goals"], home)
    wait_for(home / "runs" / "fig8c-random3000", proc)
    while len(_ranks(proc.pid)) < 2:  # the two ranks run
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.1)
    ranks = _ranks(proc.pid)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 143
    assert proc.stderr is not None and proc.stderr.read().splitlines()[-1] == (
        "vanet: terminated (SIGTERM)"
    )
    assert staging(home) == [] and not (home / "runs" / "fig8c-random3000").exists()
    for pid in ranks:  # no rank outlives the run
        assert (
            not Path(f"/proc/{pid}").exists() or "zombie" in Path(f"/proc/{pid}/status").read_text()
        )
