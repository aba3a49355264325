"""The surface a user meets: every mistake is one line on stderr with exit status 2, refused before
any computation, and nothing outside the run directory changes (issue #12).

Each case checks the exit status, the one line, and that the whole temporary tree (the user's files
included) is byte-for-byte unchanged except for the run directory.
"""

from __future__ import annotations

import ctypes
import json
import math
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from conftest import CONFIGS, ROOT, refused, tree

from vanet import parallel
from vanet.app.cli import main
from vanet.app.config import SceneConfig, load_config
from vanet.app.run_directory import MARKER, run_directory, run_in_place
from vanet.errors import OutputError, ParameterError, VanetError
from vanet.planning.field import FieldConfig
from vanet.planning.field_planner import PotentialFieldPlanner

FIG8A = str(CONFIGS / "fig8a.yaml")
#: Two accepted steps: a complete run (status max_steps) that costs little to plot.
SHORT = ["--set", "generation.solver.max_steps=2", "--quiet"]
#: One iteration over the 2^5 postures of a two-value grid.
TRAIN_SHORT = ["--set", "training.iterations=1", "--set", "data.grid=[0.0, 1.0]", "--quiet"]


@pytest.fixture
def home(home) -> Path:
    """conftest's working directory of a user, with a binary file of theirs too."""
    (home / "data.bin").write_bytes(bytes(range(256)))
    return home


# -- --out: refused up front, nothing touched ---------------------------------------------------


@pytest.mark.parametrize(
    "out, reason",
    [
        ("thesis", "--out thesis: directory is not empty and not a vanet run (holds thesis.tex)"),
        ("notes.txt", "--out notes.txt: is a file, not a directory"),
        (".", "--out .: is the current directory or contains it"),
        ("..", "--out ..: is the current directory or contains it"),
        ("/proc/vanet-run", "--out /proc/vanet-run: under /proc, a kernel filesystem"),
        ("missing/run", "--out missing/run: its parent"),
        ("notes.txt/run", "--out notes.txt/run: its parent"),
    ],
)
def test_out_is_refused_in_one_line_and_nothing_changes(home, capsys, out, reason):
    before = tree(home)
    line = refused(["generate", FIG8A, "--out", out, *SHORT], capsys)
    assert reason in line
    assert tree(home) == before  # no .notes.txt.old, no ..xxxx staging directory, nothing


def test_out_missing_parent_names_it(home, capsys):
    line = refused(["generate", FIG8A, "--out", "missing/run", *SHORT], capsys)
    assert line.endswith(f"its parent {home / 'missing'} does not exist (create it first)")


def _as_an_ordinary_user() -> None:
    """In the child before exec: drop root's licence to ignore file permissions, if root."""
    if os.geteuid() == 0:
        libc = ctypes.CDLL(None, use_errno=True)
        for cap in (1, 2):  # CAP_DAC_OVERRIDE, CAP_DAC_READ_SEARCH, via prctl(PR_CAPBSET_DROP)
            if libc.prctl(24, cap, 0, 0, 0) != 0:
                raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


@pytest.mark.slow
def test_out_in_a_read_only_parent_is_refused(tmp_path):
    shutil.copytree(CONFIGS, tmp_path / "configs")
    ro = tmp_path / "readonly"
    ro.mkdir()
    (ro / "kept.txt").write_text("mine\n")
    ro.chmod(0o555)
    before = tree(tmp_path)
    proc = subprocess.run(
        [sys.executable, "-m", "vanet.app.cli", "generate", "configs/fig8a.yaml"]
        + ["--out", "readonly/run", *SHORT],
        cwd=tmp_path,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
        preexec_fn=_as_an_ordinary_user,
        capture_output=True,
        text=True,
    )
    ro.chmod(0o755)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        f"vanet: error: --out readonly/run: cannot write in {ro} (Permission denied)"
    ]
    assert tree(tmp_path) == before


@pytest.mark.parametrize("name", ["../escaped", "a/b", "..", ".hidden", "tab\there", ""])
def test_run_name_that_would_leave_runs_is_refused(home, capsys, name):
    before = tree(home)
    line = refused(["generate", FIG8A, "--set", f"name={json.dumps(name)}", *SHORT], capsys)
    assert f"name: {name!r} must be a plain directory name" in line
    assert tree(home) == before


def test_out_refusals_come_before_any_computation(home, capsys, monkeypatch):
    def boom(*args, **kwargs):
        raise AssertionError("computed before refusing --out")

    from vanet.app.recipes import control_recipe as control
    from vanet.app.recipes import generate_recipe as generate

    monkeypatch.setattr(generate, "generate", boom)
    monkeypatch.setattr(control, "run_config", boom)
    refused(["generate", FIG8A, "--out", "notes.txt"], capsys)
    refused(["control", str(CONFIGS / "fig12a.yaml"), "--out", "thesis"], capsys)
    refused(["train", str(CONFIGS / "train.yaml"), "--out", "."], capsys)


# -- --out: what is accepted, and that only vanet's files are replaced --------------------------


@pytest.mark.slow
def test_a_rerun_replaces_only_what_vanet_wrote(home, capsys):
    out = home / "runs" / "fig8a"
    assert main(["generate", FIG8A, *SHORT]) == 0
    first = tree(out)
    assert json.loads((out / MARKER).read_text())["entries"] == sorted(
        p.name for p in out.iterdir() if p.name != MARKER
    )
    (out / "my-notes.md").write_text("looked at this run\n")
    before = tree(home, skip=out)
    assert main(["generate", FIG8A, "--set", "generation.solver.max_steps=3", "--quiet"]) == 0
    assert tree(home, skip=out) == before
    assert (out / "my-notes.md").read_text() == "looked at this run\n"
    assert tree(out)["config.yaml"] != first["config.yaml"]  # the new run's config
    assert "my-notes.md" not in json.loads((out / MARKER).read_text())["entries"]
    # A batch of random goals has its own default directory: the single run stays as it was.
    single = tree(out)
    assert main(["generate", FIG8A, *SHORT, "--set", "generation.random_goals=3"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"run in {home}/runs/fig8a-random3/"
    assert tree(out) == single
    assert (home / "runs" / "fig8a-random3" / "trajectory.npz").is_file()


def test_an_empty_directory_is_accepted(tmp_path):
    (tmp_path / "empty").mkdir()
    with run_directory(tmp_path / "empty") as stage:
        (stage / "a.txt").write_text("a")
    assert sorted(p.name for p in (tmp_path / "empty").iterdir()) == [MARKER, "a.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty"]


def test_stale_entries_of_the_previous_run_go_and_the_users_stay(tmp_path):
    out = tmp_path / "run"
    with run_directory(out) as stage:
        (stage / "a.txt").write_text("old a")
        (stage / "b.txt").write_text("old b")
    (out / "mine.txt").write_text("mine")
    with run_directory(out) as stage:
        (stage / "a.txt").write_text("new a")
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "a.txt", "mine.txt"]
    assert (out / "a.txt").read_text() == "new a" and (out / "mine.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no staging left


def test_a_users_file_under_a_run_files_name_is_never_overwritten(tmp_path):
    out = tmp_path / "run"
    with run_directory(out) as stage:
        (stage / "a.txt").write_text("vanet's")
    (out / "b.txt").write_text("the user's b")  # named like a file of the next run
    with pytest.raises(OutputError, match=r"b.txt there were not written by vanet; the finished"):
        with run_directory(out) as stage:
            (stage / "a.txt").write_text("new")
            (stage / "b.txt").write_text("new")
    assert (out / "b.txt").read_text() == "the user's b" and (
        out / "a.txt"
    ).read_text() == "vanet's"
    kept = [p for p in tmp_path.iterdir() if p.name.startswith(".run.")]
    assert len(kept) == 1 and (kept[0] / "b.txt").read_text() == "new"  # the run is not lost


def test_a_run_in_place_lists_only_what_it_claimed(tmp_path):
    out = tmp_path / "train"
    with run_in_place(out) as run:
        run.claim("checkpoint.pt").write_text("x")
        (out / "mine.txt").write_text("mine")  # the user's, added while the run writes
        run.claim("history.npz").write_text("y")
    assert json.loads((out / MARKER).read_text()) == {
        "vanet": "run directory",
        "entries": ["checkpoint.pt", "history.npz"],
    }
    with run_in_place(out):  # a fresh rerun deletes the run's files, not the user's
        pass
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "mine.txt"]


def test_a_run_in_place_refuses_the_users_file_under_a_name_it_writes(tmp_path):
    out = tmp_path / "train"
    with run_in_place(out):
        pass
    (out / "history.npz").write_text("the user's")
    with pytest.raises(OutputError, match="history.npz there were not written by vanet"):
        with run_in_place(out, names=["history.npz"]):
            pass
    with run_in_place(out) as run:  # or when it comes to write it
        with pytest.raises(OutputError, match="history.npz there were not written by vanet"):
            run.claim("history.npz")
    assert (out / "history.npz").read_text() == "the user's"


@pytest.mark.slow
def test_training_reruns_keep_the_users_files(home, capsys):
    args = ["train", str(CONFIGS / "train.yaml"), *TRAIN_SHORT]
    assert main(args) == 0
    out = home / "runs" / "train"
    (out / "notes.txt").write_text("mine")
    before = tree(home, skip=out)
    assert main([*args, "--overwrite"]) == 0
    assert (out / "notes.txt").read_text() == "mine"
    assert tree(home, skip=out) == before


@pytest.mark.slow
def test_a_comparison_run_is_one_vanet_run(home, capsys):
    args = ["train", str(CONFIGS / "fig6.yaml"), *TRAIN_SHORT]
    assert main([*args, "--out", "fig6"]) == 0
    (home / "fig6" / "recursive" / "notes.txt").write_text("mine")
    assert main([*args, "--out", "fig6", "--overwrite"]) == 0  # replaced, except the notes
    assert (home / "fig6" / "recursive" / "notes.txt").read_text() == "mine"
    marker = json.loads((home / "fig6" / MARKER).read_text())
    assert marker["entries"] == ["config.yaml", "cumulative", "learning_curves.png", "recursive"]


# -- tracebacks that became one line -------------------------------------------------------------


def test_binary_garbage_as_a_config(home, capsys):
    (home / "garbage.yaml").write_bytes(bytes(range(128, 256)) * 4)
    before = tree(home)
    line = refused(["info", "garbage.yaml"], capsys)
    assert line == "vanet: error: garbage.yaml: not a text file (YAML must be UTF-8)"
    refused(["generate", "garbage.yaml"], capsys)
    assert tree(home) == before


@pytest.mark.parametrize(
    "value", ["[1, 2", "{a: 1", "a: b: c", "'open", "!!python/object:os.system"]
)
def test_yaml_syntax_error_inside_set(home, capsys, value):
    before = tree(home)
    line = refused(["generate", FIG8A, "--set", f"generation.goals={value}"], capsys)
    assert (
        line
        == f"vanet: error: --set generation.goals={value}: the value {value!r} is not valid YAML"
    )
    assert tree(home) == before


@pytest.mark.parametrize(
    "flags, reason",
    [
        (["--nproc", "11"], "--nproc 11: more processes than the 10 subsystems of"),
        (["--nproc", "64"], "--nproc 64: more processes than the 10 subsystems of"),
        (["--nproc", "3", "--split", "goals"], "--nproc 3: more processes than the 1 goals of"),
        (["--nproc", "0"], "argument --nproc: must be >= 1, got 0"),
        (["--nproc", "-1"], "argument --nproc: must be >= 1, got -1"),
        (["--nproc", "two"], "argument --nproc: expected an integer >= 1, got 'two'"),
        (["--nproc", "2", "--timeout", "0"], "argument --timeout: must be a finite number > 0"),
        (["--nproc", "2", "--timeout", "nan"], "argument --timeout: must be a finite number > 0"),
        (["--nproc", "2", "--timeout", "0.001"], "argument --timeout: must be at least 1 s"),
    ],
)
def test_process_counts_are_checked_before_any_process_starts(
    home, capsys, monkeypatch, flags, reason
):
    def boom(*args, **kwargs):
        raise AssertionError("a process was started")

    monkeypatch.setattr(parallel, "spawn", boom)
    before = tree(home)
    assert reason in refused(["generate", str(CONFIGS / "fig8c.yaml"), *flags], capsys)
    assert tree(home) == before


@pytest.mark.parametrize(
    "override, key",
    [
        ("arm.links.0.length=.inf", "arm.links[0].length"),
        ("arm.links.2.limits=[-.inf, .inf]", "arm.links[2].limits[0]"),
        ("arm.links.1.mass=1e400", "arm.links[1].mass"),
        ("theta0=[.nan, 0.3, 0.3, 0.3, 0.3]", "theta0[0]"),
        ("generation.solver.tol=.inf", "generation.solver.tol"),
        ("generation.solver.eta=.nan", "generation.solver.eta"),
        ("generation.planners=[{kind: goal, goal: [.nan, 0.6]}]", "generation.planners[0].goal[0]"),
        ("generation.goals=[[-0.2, .inf]]", "generation.goals[0][1]"),
        ("generation.failures={'3': .nan}", "generation.failures.3"),
        ("generation.field.influence=-.inf", "generation.field.influence"),
    ],
)
def test_nan_and_inf_are_refused_naming_the_key(home, capsys, override, key):
    before = tree(home)
    line = refused(["generate", FIG8A, "--set", override, *SHORT], capsys)
    assert f"{FIG8A}: {key}: must be a finite number, got " in line
    assert tree(home) == before


def test_nan_in_the_control_and_training_sections(capsys):
    line = refused(
        ["control", str(CONFIGS / "fig12a.yaml"), "--set", "control.t_final=.nan"], capsys
    )
    assert "control.t_final: must be a finite number, got nan" in line
    line = refused(["train", str(CONFIGS / "train.yaml"), "--set", "training.lr=.inf"], capsys)
    assert "training.lr: must be a finite number, got inf" in line


def test_a_nan_in_an_included_arm_file_is_refused(tmp_path, capsys):
    arm = yaml.safe_load((CONFIGS / "arms" / "planar5.yaml").read_text())
    arm["links"][3]["limits"] = [-math.pi, float("nan")]
    (tmp_path / "arm.yaml").write_text(yaml.safe_dump(arm))
    scene = {"arm": "arm.yaml", "points": ["end-effector"]}
    (tmp_path / "scene.yaml").write_text(yaml.safe_dump(scene))
    assert "arm.links[3].limits[1]: must be a finite number, got nan" in refused(
        ["info", str(tmp_path / "scene.yaml")], capsys
    )


def test_tol_inf_no_longer_reports_converged_far_from_the_goal():
    with pytest.raises(VanetError, match="generation.solver.tol: must be a finite number"):
        from vanet.app.recipes.generate_recipe import GenerateConfig

        load_config(FIG8A, GenerateConfig, ["generation.solver.tol=.inf"])


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "generation.seed=100000000000000000000",
            "generation.seed: 100000000000000000000 is out of range",
        ),
        ("generation.solver.tol='pi**pi**pi'", "generation.solver.tol: expected a number"),
        ("generation.solver.tol=1e400", "generation.solver.tol: must be a finite number, got"),
        ("generation.solver.tol='pi/0'", "generation.solver.tol: cannot read 'pi/0' as a number"),
    ],
)
def test_numbers_out_of_range(capsys, override, message):
    assert message in refused(["info", FIG8A, "--set", override], capsys)


def test_control_characters_in_a_message_stay_on_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text('arm: {links: [{length: 1}]}\n"line\\nbreak": 1\n')
    line = refused(["info", str(bad)], capsys)
    assert "line\\nbreak: unknown key" in line


def test_flag_errors_are_one_line(capsys):
    assert "invalid choice: 'frobnicate'" in refused(["frobnicate"], capsys)
    assert "the following arguments are required: COMMAND" in refused([], capsys)
    assert "unrecognized arguments: --bogus" in refused(["info", FIG8A, "--bogus"], capsys)


def test_help_exits_zero(capsys):
    assert main(["generate", "--help"]) == 0
    assert "vanet generate configs/fig8a.yaml" in capsys.readouterr().out


# -- one error type at the surface ---------------------------------------------------------------


def test_an_invalid_field_is_a_vanet_error():
    with pytest.raises(ParameterError, match="influence: must be > 0, got -1"):
        PotentialFieldPlanner(field=FieldConfig(influence=-1))
    assert issubclass(ParameterError, VanetError) and issubclass(ParameterError, ValueError)


def test_a_planner_goal_of_the_wrong_size_is_a_vanet_error():
    from vanet.planning.planners import PlannerConfig, build_planner

    with pytest.raises(VanetError, match="goal: expected 2 coordinates, got 3"):
        build_planner(PlannerConfig(kind="goal", goal=(1.0, 2.0, 3.0)), 2)


def test_the_scene_of_a_config_with_inf_limits_is_refused_by_info(capsys):
    line = refused(
        ["info", str(CONFIGS / "planar5.yaml"), "--set", "arm.links.0.limits=[0, .inf]"], capsys
    )
    assert "arm.links[0].limits[1]: must be a finite number, got inf" in line
    assert load_config(CONFIGS / "planar5.yaml", SceneConfig).arm.n_joints == 5


def test_a_planner_goal_of_the_wrong_size_is_refused_at_load(capsys):
    line = refused(
        ["generate", FIG8A, "--set", "generation.planners=[{kind: goal, goal: [1, 2, 3]}]"], capsys
    )
    assert line.endswith("generation.planners[0].goal: expected 2 coordinates")


@pytest.mark.parametrize(
    "config, override, message",
    [
        (
            "fig8a.yaml",
            "generation.random_goals=1000000000000",
            "generation.random_goals: must be in",
        ),
        ("train.yaml", "data.samples=1000000000000", "data.samples: must be in [1, 1e+07]"),
        ("train.yaml", "data.validation=1000000000000", "data.validation: must be in [0, 1e+07]"),
        ("train.yaml", "network.hidden=[1000000000000]", "network.hidden: layers wider than 3162"),
        (
            "train.yaml",
            "data.grid=[0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1, 1.1, 1.2, 1.3, 1.4, 1.5, 1.6, 1.7, 1.8, 1.9, 2, 2.1, 2.2, 2.3, 2.4, 2.5, 2.6, 2.7, 2.8, 2.9, 3]",
            "data.grid: 31^5 postures exceed 1e+07",
        ),
        (
            "fig12a.yaml",
            "control.record_dt=1e-99",
            "control.record_dt: t_final / record_dt exceeds",
        ),
        (
            "fig12a.yaml",
            "control.integrator={name: rk4, dt: 1.0e-9}",
            "control.integrator.dt: t_final / dt exceeds",
        ),
        ("fig8a.yaml", "arm.links.0.length=1e300", "arm.links[0].length: 1e+300 is out of range"),
    ],
)
def test_huge_requests_are_refused_before_allocating(capsys, config, override, message):
    # Each of these was an allocation of terabytes (a traceback) or hours of stepping.
    assert message in refused(["info", str(CONFIGS / config), "--set", override], capsys)


@pytest.mark.parametrize(
    "content, reason",
    [
        (None, "cannot read (No such file or directory)"),
        ("", "arm: missing required key"),
        ("- a\n- list\n", "expected a mapping at the top level"),
        ("arm: [unclosed\n", "line 2 not valid YAML"),
        (
            "\ufeffarm: {links: [{length: .nan}]}\n",
            "arm.links[0].length: must be a finite number, got nan",
        ),
    ],
)
def test_odd_config_files_are_one_line(home, capsys, content, reason):
    path = home / "odd.yaml"
    if content is not None:
        path.write_text(content, encoding="utf-8")
    before = tree(home)
    for command in ("info", "generate", "control", "train"):
        assert refused([command, "odd.yaml"], capsys) == f"vanet: error: odd.yaml: {reason}"
    assert tree(home) == before


def test_a_directory_as_the_config_is_one_line(home, capsys):
    assert (
        refused(["info", "thesis"], capsys) == "vanet: error: thesis: cannot read (Is a directory)"
    )


@pytest.mark.parametrize(
    "out, reason",
    [
        ("notes.txt", "--out notes.txt: is a file, not a directory"),
        ("/proc/report", "--out /proc/report: under /proc, a kernel filesystem"),
        ("missing/report", "--out missing/report: its parent"),
    ],
)
def test_reproduce_out_is_refused_before_any_figure_runs(home, capsys, out, reason):
    before = tree(home)
    assert reason in refused(["reproduce", "--only", "fig8a", "--quick", "--out", out], capsys)
    assert tree(home) == before
