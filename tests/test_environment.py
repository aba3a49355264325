"""The machine fails too: disk full, permissions, names, links, memory; and configs read strictly.

Each case checks the exit status, the one line on stderr, and that the tree (the user's files and
a previous run included) is byte-for-byte unchanged except the run directory (issue #26). A full
disk is a tiny tmpfs where this process may mount one (root), and a patched writer everywhere.
"""

from __future__ import annotations

import errno
import os
import re
import shutil
import subprocess
import sys
import uuid
from pathlib import Path

import matplotlib.figure
import matplotlib.pyplot as plt
import numpy as np
import pytest
import yaml
from conftest import CONFIGS, ROOT, refused, tree

from vanet.app.cli import main
from vanet.app.recipes import memory
from vanet.app.run_directory import STAGING
from vanet.networks import persistence
from vanet.training import checkpoint

FIG8A = str(CONFIGS / "fig8a.yaml")
FIG12A = str(CONFIGS / "fig12a.yaml")
FIG14A = str(CONFIGS / "fig14a.yaml")
TRAIN = str(CONFIGS / "train.yaml")
GEN_SHORT = ["--set", "generation.solver.max_steps=2", "--quiet"]
CTL_SHORT = ["--set", "control.t_final=0.05", "--quiet"]
TRAIN_SHORT = ["--set", "data.grid=[0.0, 1.0]", "--set", "training.iterations=2", "--quiet"]
SHORT = {
    "generate": [FIG8A, *GEN_SHORT],
    "control": [FIG12A, *CTL_SHORT],
    "train": [TRAIN, *TRAIN_SHORT],
}


@pytest.fixture(autouse=True)
def no_figures_left():
    """Runs whose pictures fail to write leave their figures open: close them."""
    yield
    plt.close("all")


def staging(root: Path) -> list[Path]:
    return sorted(root.rglob(f"*{STAGING}"))


# -- a full disk ----------------------------------------------------------------------------------


def _no_space(*args, **kwargs):
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


@pytest.mark.parametrize("command", ["generate", "control"])
@pytest.mark.parametrize("writer", ["pictures", "arrays"])
def test_a_full_disk_while_writing_is_one_line_and_the_previous_run_stays(
    home, capsys, monkeypatch, command, writer
):
    assert main([command, *SHORT[command], "--out", "run"]) == 0  # a previous run
    capsys.readouterr()
    before = tree(home)
    target = (matplotlib.figure.Figure, "savefig") if writer == "pictures" else (np, "savez")
    monkeypatch.setattr(*target, _no_space)
    line = refused([command, *SHORT[command], "--out", "run"], capsys)
    assert line == (
        "vanet: error: --out run: cannot write the run: No space left on device; nothing was "
        "kept (run is as it was)"
    )
    assert tree(home) == before
    assert staging(home) == []


def test_a_full_disk_at_a_checkpoint_keeps_the_last_complete_one(home, capsys, monkeypatch):
    calls = []
    fsync = os.fsync

    def full_on_the_second(fd):
        calls.append(fd)
        if len(calls) == 2:
            _no_space()
        fsync(fd)

    monkeypatch.setattr(persistence.os, "fsync", full_on_the_second)
    args = ["train", *SHORT["train"], "--set", "training.checkpoint_every=1"]
    line = refused(args, capsys)
    assert line == (
        "vanet: error: --out runs/train: cannot write the run: No space left on device; "
        "runs/train keeps the checkpoint of iteration 1"
    )
    out = home / "runs" / "train"
    assert checkpoint.read_checkpoint(out / checkpoint.FILE)["iteration"] == 1  # whole
    assert not persistence.temporary(out / checkpoint.FILE).exists()


def test_a_permission_refused_while_writing_is_one_line(home, capsys, monkeypatch):
    def denied(*args, **kwargs):
        raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), "/some/where/curves.png")

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", denied)
    line = refused(["generate", *SHORT["generate"], "--out", "run"], capsys)
    assert line == (
        "vanet: error: --out run: cannot write the run: Permission denied [curves.png]; "
        "nothing was kept (run is as it was)"
    )
    assert not (home / "run").exists() and staging(home) == []


def _tmpfs(path: Path, size: str) -> None:
    path.mkdir(exist_ok=True)
    result = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(path)], capture_output=True
    )
    if result.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here ({result.stderr.decode().strip()})")


@pytest.fixture
def small_disk(home):
    """A tmpfs of 64 kB at ``home/disk`` (skipped where mounting is not allowed)."""
    if os.geteuid() != 0 or shutil.which("mount") is None:
        pytest.skip("mounting a tmpfs needs root")
    disk = home / "disk"
    _tmpfs(disk, "64k")
    yield disk
    subprocess.run(["umount", str(disk)], check=True)


@pytest.mark.parametrize("command", ["generate", "control", "train"])
def test_a_really_full_disk_is_one_line(small_disk, home, capsys, command):
    before = tree(home)
    line = refused([command, *SHORT[command], "--out", str(small_disk / "run")], capsys)
    assert "cannot write the run: No space left on device" in line
    if command == "train":  # in place: what was complete stays
        assert line.endswith(f"{small_disk / 'run'} keeps the checkpoint of iteration 2")
        checkpoint.read_checkpoint(small_disk / "run" / checkpoint.FILE)
    else:
        assert line.endswith(f"nothing was kept ({small_disk / 'run'} is as it was)")
        assert tree(home) == before
    assert staging(home) == []


def test_a_rerun_on_a_full_disk_keeps_the_previous_run(small_disk, home, capsys):
    subprocess.run(["mount", "-o", "remount,size=1m", str(small_disk)], check=True)
    out = small_disk / "run"
    assert main(["control", *SHORT["control"], "--out", str(out)]) == 0
    capsys.readouterr()
    used = shutil.disk_usage(small_disk).used
    room = f"{used // 1024 + 16}k"  # the first run and a little: not a second copy
    subprocess.run(["mount", "-o", f"remount,size={room}", str(small_disk)], check=True)
    before = tree(home)
    assert "No space left on device" in refused(
        ["control", *SHORT["control"], "--out", str(out)], capsys
    )
    assert tree(home) == before
    assert staging(home) == []


# -- names and links --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "out, reason",
    [
        ("x" * 300, "a name of 300 bytes; the filesystem allows at most 255"),
        ("runs/" + "x" * 300 + "/sub", "a name of 300 bytes; the filesystem allows at most 255"),
        ("loop1", "is a symbolic link loop"),
        ("loop1/run", "is a symbolic link loop"),
    ],
    ids=["long-name", "long-parent", "loop", "under-a-loop"],
)
def test_impossible_names_are_refused_up_front(home, capsys, out, reason):
    (home / "loop1").symlink_to("loop2")
    (home / "loop2").symlink_to("loop1")
    before = tree(home)
    for command in ("generate", "control", "train"):
        assert refused([command, *SHORT[command], "--out", out], capsys) == (
            f"vanet: error: --out {out}: {reason}"
        )
    assert tree(home) == before


# -- memory ---------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "command, config, key",
    [("generate", FIG8A, "generation.random_goals"), ("control", FIG14A, "control.random_goals")],
)
def test_a_batch_this_machine_cannot_hold_is_refused_with_the_numbers(
    home, capsys, monkeypatch, command, config, key
):
    monkeypatch.setattr(memory, "available_memory", lambda: 2 * 10**9)  # 2 GB free
    before = tree(home)
    line = refused([command, config, "--set", f"{key}=10000000", "--quiet"], capsys)
    per_goal = {"generate": memory.generation_bytes, "control": memory.control_bytes}[command]
    from vanet.app.config import load_config
    from vanet.app.recipes.info_recipe import schema_for

    each = per_goal(load_config(config, schema_for(config)))
    assert line.startswith(f"vanet: error: {key}: 10000000 goals need about ")
    assert f"({memory._size(each)} each); this machine has 2 GB available" in line
    assert line.endswith(f"enough for about {memory._count(2 * 10**9 // each)} goals")
    assert tree(home) == before


def test_the_documented_maximum_is_refused_on_this_machine_unless_it_fits(home, capsys):
    free = memory.available_memory()
    from vanet.app.config import load_config
    from vanet.app.recipes.generate_recipe import GenerateConfig

    need = 10**7 * memory.generation_bytes(load_config(FIG8A, GenerateConfig))
    if free is None or need <= free:
        pytest.skip(f"this machine holds {need / 1e9:.0f} GB")
    line = refused(["generate", FIG8A, "--set", "generation.random_goals=10000000"], capsys)
    assert "generation.random_goals: 10000000 goals need about" in line


def test_estimates_are_of_the_measured_size():
    from vanet.app.config import load_config
    from vanet.app.recipes.generate_recipe import GenerateConfig

    # The fitted model reproduces the peak resident memory per goal it was fitted to (fig8a,
    # 3418 B at max_steps 2, i.e. 3 samples; the estimate counts 2 samples: at most 2.3 R
    # floats, 390 B, less), within the scatter of the measurement (10 %).
    each = memory.generation_bytes(load_config(FIG8A, GenerateConfig))
    assert 0.9 * (3418 - 2.3 * 21 * 8) <= each <= 1.1 * 3418


@pytest.mark.parametrize(
    "failure",
    [MemoryError(), RuntimeError("[enforce fail at alloc_cpu.cpp:127] DefaultCPUAllocator: "
                                 "can't allocate memory: you tried to allocate 1120000000 bytes")],
    ids=["MemoryError", "torch"],
)  # fmt: skip
def test_running_out_of_memory_midway_is_one_line(home, capsys, monkeypatch, failure):
    from vanet.app.recipes import generate_recipe

    def allocate(*args, **kwargs):
        raise failure

    monkeypatch.setattr(generate_recipe, "motions", allocate)
    before = tree(home)
    line = refused(["generate", *SHORT["generate"]], capsys)
    assert line.startswith("vanet: error: out of memory: the run needs more memory than")
    assert tree(home) == before and staging(home) == []


# -- strict YAML ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "text, where",
    [
        (
            "name: dup\narm: arms/planar5.yaml\narm: arms/planar5.yaml\n",
            "'arm' given twice, on lines 2 and 3",
        ),
        (
            "arm: arms/planar5.yaml\ngeneration:\n  solver: {max_steps: 3}\n  solver: {tol: 1.0e-3}\n",
            "'solver' given twice, on lines 3 and 4",
        ),
        ("arm: {links: [{length: 1, length: 2}]}\n", "'length' given twice, on line 1"),
    ],
    ids=["top", "nested", "same-line"],
)
def test_a_key_given_twice_is_refused_with_both_lines(home, capsys, text, where):
    shutil.copytree(CONFIGS / "arms", home / "arms")
    (home / "dup.yaml").write_text(text)
    before = tree(home)
    assert refused(["generate", "dup.yaml"], capsys) == f"vanet: error: dup.yaml: key {where}"
    assert tree(home) == before


def test_a_key_given_twice_in_an_included_file_or_a_set_value(home, capsys):
    arm = (CONFIGS / "arms" / "planar5.yaml").read_text() + "name: again\n"
    (home / "arm.yaml").write_text("name: first\n" + arm)
    (home / "scene.yaml").write_text("arm: arm.yaml\npoints: [end-effector]\n")
    line = refused(["info", "scene.yaml"], capsys)
    assert (
        line.startswith("vanet: error: ")
        and "arm.yaml: key 'name' given twice, on lines 1 and" in line
    )
    line = refused(["info", FIG8A, "--set", "theta0={a: 1, a: 2}"], capsys)
    assert line.endswith("the value is refused: key 'a' given twice, on line 1")


def test_an_alias_bomb_is_refused_without_its_expansion(home, capsys):
    rows = ['a: &a ["lol","lol","lol","lol","lol","lol","lol","lol","lol"]']
    for prev, name in zip("abcdefgh", "bcdefghi"):
        rows.append(f"{name}: &{name} [{', '.join([f'*{prev}'] * 9)}]")
    (home / "bomb.yaml").write_text("\n".join(rows) + "\narm: {links: [{length: 1}]}\n")
    line = refused(["info", "bomb.yaml"], capsys)
    found = re.fullmatch(
        r"vanet: error: bomb\.yaml: its aliases \(\*name\) expand to (\S+) values, more than "
        r"the 1e\+06 a config may hold",
        line,
    )
    assert found is not None, line
    assert float(found[1]) >= 9**9  # the last list alone stands for 9^9 strings


# -- paths in a config --------------------------------------------------------------------------


def test_a_missing_urdf_path_is_an_error_not_the_bundled_file(home, capsys):
    line = refused(
        [
            "info",
            FIG8A,
            "--set",
            "arm.backend=urdf",
            "--set",
            "arm.urdf=/nonexistent/dir/planar5.urdf",
        ],
        capsys,
    )
    # the arm's own message under the section's key (vanet.app.config._build)
    assert line.endswith("arm: urdf: file '/nonexistent/dir/planar5.urdf' not found")
    line = refused(
        ["info", FIG8A, "--set", "arm.backend=urdf", "--set", "arm.urdf=nosuch.urdf"], capsys
    )
    assert "arm.urdf: 'nosuch.urdf' is neither beside the config" in line


def test_paths_in_a_config_are_relative_to_it(home, capsys):
    project = home / "project"
    (project / "robots").mkdir(parents=True)
    shutil.copy(ROOT / "vanet" / "assets" / "planar5.urdf", project / "robots" / "mine.urdf")
    scene = {"arm": {"backend": "urdf", "urdf": "robots/mine.urdf"}, "points": ["end-effector"]}
    (project / "scene.yaml").write_text(yaml.safe_dump(scene))
    elsewhere = home / "elsewhere"
    elsewhere.mkdir()
    os.chdir(elsewhere)
    assert main(["info", "../project/scene.yaml"]) == 0
    assert "ChainArm(name='mine'" in capsys.readouterr().out
    # --set is the shell's: relative to the current directory
    assert (
        main(["info", "../project/scene.yaml", "--set", "arm.urdf=../project/robots/mine.urdf"])
        == 0
    )


def test_a_checkpoint_named_in_a_config_is_found_from_any_directory(home, capsys):
    assert main(["train", TRAIN, *TRAIN_SHORT, "--out", "model"]) == 0
    project = home / "project"
    project.mkdir()
    cfg = yaml.safe_load((CONFIGS / "fig8b_trained.yaml").read_text())
    cfg["arm"] = str(CONFIGS / "arms" / "planar5.yaml")
    cfg["generation"]["network"] = "../model/checkpoint.pt"
    (project / "trained.yaml").write_text(yaml.safe_dump(cfg))
    os.chdir(home / "thesis")
    assert main(["generate", "../project/trained.yaml", *GEN_SHORT, "--out", "../g"]) == 0
    written = yaml.safe_load((home / "g" / "config.yaml").read_text())
    assert written["generation"]["network"] == str(home / "model" / "checkpoint.pt")


def test_the_default_run_root_is_printed_in_full(home, capsys):
    os.chdir(home / "thesis")
    assert main(["control", *SHORT["control"]]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"run in {home}/thesis/runs/fig12a/"


# -- refusals that name the real cause ----------------------------------------------------------


def test_nothing_to_reproduce_is_refused(home, capsys):
    (home / "empty").mkdir()
    before = tree(home)
    line = refused(["reproduce", "--configs", "empty", "--quick", "--only", "fig8a"], capsys)
    assert line == (
        "vanet: error: --configs empty: holds none of the figures' configs (fig8a.yaml); name "
        "the configs/ of a vanet checkout"
    )
    assert tree(home) == before


@pytest.mark.parametrize(
    "override, message",
    [
        (
            "generation.solver.lambda0=[1, 2, 3]",
            "generation.solver.lambda0: expected one value, got 3",
        ),
        ("generation.field.circulation=-1", "generation.field.circulation: must be >= 0"),
        (
            "generation.solver.required_direction=least-squares",
            "generation.solver.required_direction: least-squares orders the priority composition",
        ),
        ("=5", "--set =5: expected key=value with a key such as a.b"),
        ("generation..solver=5", "--set generation..solver=5: expected key=value with a key"),
    ],
)
def test_refusals_name_the_real_cause(capsys, override, message):
    assert message in refused(["info", FIG8A, "--set", override], capsys)


def test_inverted_urdf_limits_are_blamed_not_theta0(home, capsys):
    text = (ROOT / "vanet" / "assets" / "planar5.urdf").read_text()
    first = text.index("<limit ")
    end = text.index("/>", first)
    text = text[:first] + '<limit lower="1.0" upper="-1.0" effort="100" velocity="10"' + text[end:]
    (home / "bad.urdf").write_text(text)
    (home / "bad.yaml").write_text("arm: {backend: urdf, urdf: bad.urdf}\npoints: [end-effector]\n")
    line = refused(["info", "bad.yaml"], capsys)
    assert "has limits lower 1 > upper -1 rad" in line and "theta0" not in line


@pytest.mark.slow
def test_random_goals_of_control_have_their_own_run_directory(home, capsys):
    args = [FIG14A, *CTL_SHORT]
    assert main(["control", *args]) == 0
    single = tree(home / "runs" / "fig14a")
    assert main(["control", *args, "--set", "control.random_goals=2"]) == 0
    assert capsys.readouterr().out.splitlines()[-1] == f"run in {home}/runs/fig14a-random2/"
    assert tree(home / "runs" / "fig14a") == single


# -- benchmarks ---------------------------------------------------------------------------------

BLOCK = """
import sys
class Missing:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] == "roboticstoolbox":
            raise ModuleNotFoundError(f"No module named {name!r}")
sys.meta_path.insert(0, Missing())
"""


@pytest.mark.slow
@pytest.mark.parametrize("script", ["peers", "poses"])
def test_a_benchmark_without_its_extra_says_which_to_install(tmp_path, script):
    (tmp_path / "sitecustomize.py").write_text(BLOCK)  # as if roboticstoolbox were not installed
    env = {**os.environ, "PYTHONPATH": f"{tmp_path}{os.pathsep}{ROOT}"}
    run = [sys.executable, str(ROOT / "benchmarks" / f"{script}.py")]
    shown = subprocess.run([*run, "--help"], env=env, capture_output=True, text=True, cwd=tmp_path)
    assert shown.returncode == 0 and 'pip install -e ".[bench]"' in shown.stdout
    result = subprocess.run(run, env=env, capture_output=True, text=True, cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.splitlines() == [
        f"python benchmarks/{script}.py: needs roboticstoolbox (No module named "
        f"'roboticstoolbox'): pip install -e \".[bench]\""
    ]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["sitecustomize.py"]  # wrote nothing


def test_benchmarks_write_only_where_out_says(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "benchmarks"))
    import _common

    args = _common.parser("poses", "doc", extra="bench").parse_args([])
    assert args.out == Path("runs") / "benchmarks" / "poses.md"  # not benchmarks/results/
    monkeypatch.chdir(tmp_path)
    written = _common.write_results("poses", ["| a |"], args.out)
    assert written.read_text() == "| a |\n"
    name = f"x-{uuid.uuid4().hex}"
    _common.write_results(name, ["b"], tmp_path / "elsewhere.md")
    assert not (ROOT / "benchmarks" / "results" / f"{name}.md").exists()
    assert (tmp_path / "elsewhere.md").read_text() == "b\n"
