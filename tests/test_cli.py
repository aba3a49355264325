"""The command line: ``vanet info``, one-line errors, and no output left behind by a bad config."""

from __future__ import annotations

import pytest
import yaml
from conftest import CONFIGS, ROOT

from vanet.app.cli import available_commands, main
from vanet.app.run_directory import run_directory

BAD_SCENE = {
    "arm": {"links": [{"length": 0.4} for _ in range(3)]},
    "points": ["end-effector"],
    "theta0": [0.0, 9.0, 0.0],  # outside |θ| <= π
}


def test_info_prints_arm_points_and_case(capsys):
    assert main(["info", str(CONFIGS / "planar5.yaml")]) == 0
    out = capsys.readouterr().out
    assert "PlanarArm(name='planar5'" in out
    assert "joint 3" in out and "end-effector" in out
    assert "case     over-constrained" in out


def test_info_with_override(capsys):
    assert main(["info", str(CONFIGS / "planar5.yaml"), "--set", "points=[end-effector]"]) == 0
    assert "case     redundant" in capsys.readouterr().out


def test_bad_config_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(BAD_SCENE))
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [
        f"vanet: error: {bad}: theta0[1]: 9 rad is outside joint 2's limits [-3.14159, 3.14159]"
    ]


@pytest.mark.parametrize(
    "name", [n for n, m in available_commands().items() if hasattr(m, "SECTION")]
)
def test_writing_commands_leave_nothing_on_a_bad_config(tmp_path, capsys, name):
    module = available_commands()[name]
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({**BAD_SCENE, module.SECTION: {}}))
    out = tmp_path / "out"
    assert main([name, str(bad), "--out", str(out)]) == 2
    assert "vanet: error:" in capsys.readouterr().err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == ["bad.yaml"]


def test_run_directory_is_all_or_nothing(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(RuntimeError):
        with run_directory(out) as stage:
            (stage / "half.npz").write_text("x")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    with run_directory(out) as stage:
        (stage / "done.txt").write_text("ok")
    assert (out / "done.txt").read_text() == "ok"
    with run_directory(out) as stage:  # a rerun replaces what the old run wrote
        (stage / "new.txt").write_text("ok")
    assert sorted(p.name for p in out.iterdir()) == [".vanet-run", "new.txt"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_every_shipped_config_loads():
    from vanet.app.config import load_config
    from vanet.app.recipes.info_recipe import schema_for

    for path in sorted(CONFIGS.rglob("*.yaml")):
        if path.parent.name == "arms":
            continue
        load_config(path, schema_for(path))


def test_scripts_are_thin_wrappers():
    for script in (ROOT / "scripts").glob("*.py"):
        assert "from vanet.app.cli import main" in script.read_text(), script.name
