"""Strict configs: every bad input is one line naming the file, the key and the reason."""

from __future__ import annotations

import copy
import math

import pytest
import torch
import yaml
from conftest import CONFIGS

from vanet.app.config import (
    ArmConfig,
    SceneConfig,
    dump_yaml,
    load_config,
    parse_config,
)
from vanet.app.config_sources import apply_overrides
from vanet.arms.virtual import VirtualPoint
from vanet.errors import ConfigError, OverrideError

BASE = {
    "name": "t",
    "arm": {
        "links": [{"length": 0.4, "mass": 1.0, "limits": ["-pi", "pi"]} for _ in range(3)],
    },
    "points": [{"joint": 2}, {"midpoint": 3}, "end-effector"],
    "theta0": [0.1, 0.2, 0.3],
}


def mutate(path: str, value):
    data = copy.deepcopy(BASE)
    node = data
    keys = path.split(".")
    for k in keys[:-1]:
        node = node[int(k)] if isinstance(node, list) else node[k]
    last = keys[-1]
    if value is DELETE:
        del node[int(last) if isinstance(node, list) else last]
    elif isinstance(node, list):
        node[int(last)] = value
    else:
        node[last] = value
    return data


DELETE = object()

BAD = [
    ("unknown key", "solverr", 1, "solverr: unknown key"),
    ("unknown nested key", "arm.links.0.lenght", 1.0, "arm.links[0].lenght: unknown key"),
    ("missing key", "arm.links.1.length", DELETE, "arm.links[1].length: missing required key"),
    ("missing section", "arm", DELETE, "arm: missing required key"),
    (
        "wrong type",
        "arm.links.0.mass",
        "heavy",
        "arm.links[0].mass: expected a number, got 'heavy'",
    ),
    ("wrong type list", "theta0", 0.5, "theta0: expected a list"),
    ("bool is not a number", "arm.links.0.length", True, "arm.links[0].length: expected a number"),
    ("zero length", "arm.links.2.length", 0.0, "arm.links[2].length: must be > 0"),
    ("negative length", "arm.links.2.length", -0.4, "arm.links[2].length: must be > 0"),
    ("zero mass", "arm.links.1.mass", 0, "arm.links[1].mass: must be > 0"),
    (
        "limits min >= max",
        "arm.links.0.limits",
        [1.0, 1.0],
        "arm.links[0].limits: min must be < max",
    ),
    (
        "point outside the chain",
        "points.0",
        {"joint": 4},
        "points[0]: joint 4 is outside the 3-link chain",
    ),
    (
        "link outside the chain",
        "points.1",
        {"link": 7},
        "points[1]: link 7 is outside the 3-link chain",
    ),
    ("two kinds of point", "points.0", {"joint": 2, "link": 1}, "points[0]: give exactly one of"),
    (
        "theta0 outside limits",
        "theta0",
        [0.1, 4.0, 0.3],
        "theta0[1]: 4 rad is outside joint 2's limits",
    ),
    ("theta0 wrong length", "theta0", [0.1], "theta0: expected 3 joint angles, got 1"),
    ("bad backend", "arm.backend", "ros", "arm.backend: must be one of 'analytic', 'urdf'"),
]


@pytest.mark.parametrize("case,path,value,message", BAD, ids=[b[0] for b in BAD])
def test_bad_config_is_one_line_naming_file_key_reason(tmp_path, case, path, value, message):
    cfg_file = tmp_path / "bad.yaml"
    cfg_file.write_text(yaml.safe_dump(mutate(path, value)))
    with pytest.raises(ConfigError) as err:
        load_config(cfg_file, SceneConfig)
    text = str(err.value)
    assert "\n" not in text
    assert text.startswith(f"{cfg_file}: ")
    assert message in text


def test_valid_config_and_its_objects():
    cfg = parse_config(BASE, SceneConfig)
    assert cfg.arm.links[0].limits == (-math.pi, math.pi)  # "pi" expressions
    short = parse_config({**BASE, "arm": {"links": [{"length": "4e-1"}] * 3}}, SceneConfig)
    assert short.arm.links[0].length == 0.4  # YAML reads 4e-1 (no dot) as a string
    assert cfg.virtual_points() == (
        VirtualPoint(1, 1.0),
        VirtualPoint(3, 0.5),
        VirtualPoint(3, 1.0),
    )
    torch.testing.assert_close(
        cfg.initial_posture(), torch.tensor([0.1, 0.2, 0.3], dtype=torch.float64)
    )
    assert cfg.arm.build().n_joints == 3


def test_resolved_config_round_trips(tmp_path):
    cfg = load_config(CONFIGS / "planar5.yaml", SceneConfig)
    again = tmp_path / "resolved.yaml"
    again.write_text(dump_yaml(cfg))  # the arm include is inlined
    assert load_config(again, SceneConfig) == cfg


def test_overrides_reach_included_files_and_are_checked():
    cfg = load_config(
        CONFIGS / "planar5.yaml", SceneConfig, ["arm.links.0.length=0.5", "theta0=[0,0,0,0,1]"]
    )
    assert cfg.arm.links[0].length == 0.5 and cfg.theta0 == (0.0, 0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ConfigError, match=r"arm\.links\[0\]\.mass: must be > 0"):
        load_config(CONFIGS / "planar5.yaml", SceneConfig, ["arm.links.0.mass=-1"])
    # The library names the override, not a flag (the command line says --set: test_environment).
    with pytest.raises(OverrideError, match="^override theta0: expected key=value$") as err:
        apply_overrides({}, ["theta0"])
    assert isinstance(err.value, ConfigError) and (err.value.option, err.value.value) == (
        "override",
        "theta0",
    )
    with pytest.raises(ConfigError, match="'name' is not a section"):
        apply_overrides({"name": "x"}, ["name.first=1"])


def test_paper_arm_configs():
    t1 = load_config(CONFIGS / "arms" / "planar3_table1.yaml", ArmConfig)
    assert [lk.length for lk in t1.links] == [0.8, 1.5, 0.5]
    assert [lk.inertia for lk in t1.links] == [0.053333, 0.225, 0.0104166]


def test_unreadable_and_invalid_yaml(tmp_path):
    with pytest.raises(ConfigError, match="cannot read"):
        load_config(tmp_path / "none.yaml", SceneConfig)
    broken = tmp_path / "broken.yaml"
    broken.write_text("arm: [\n")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(broken, SceneConfig)
    listy = tmp_path / "list.yaml"
    listy.write_text("- 1\n")
    with pytest.raises(ConfigError, match="expected a mapping at the top level"):
        load_config(listy, SceneConfig)
