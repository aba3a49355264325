"""The control entry point of ``import vanet`` (vanet.control_arm) and its options record."""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import CONFIGS

import vanet
from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, run_config
from vanet.errors import ArgumentError

F64 = torch.float64


def test_control_arm_is_the_config_run_in_one_call():
    cfg = load_config(CONFIGS / "fig12a.yaml", ControlConfig, ("control.t_final=0.5",))
    want = run_config(
        dataclasses.replace(cfg, control=dataclasses.replace(cfg.control, backend="eager"))
    )
    arm = cfg.arm.build()
    sub = cfg.control.subsystems[0]
    got = vanet.control_arm(
        arm,
        cfg.virtual_points(),
        targets=[sub.target],
        theta0=cfg.theta0,
        weights=[sub.weight],
        damping=[sub.damping],
        multiplier=cfg.control.multiplier.build(),  # Fig. 12's α₀ = 1, not the default 1e-7
        options=vanet.ControlOptions(t_final=0.5, backend="eager"),
    )
    assert got.status == want.status and got.steps == want.steps and got.backend == "eager"
    for key, value in want.arrays().items():
        assert torch.equal(getattr(got, key), value), key  # the same objects, the same run


def test_control_arm_needs_the_plant_of_a_chain():
    chain = vanet.ChainArm.from_urdf("iiwa14.urdf")
    with pytest.raises(ArgumentError) as err:
        vanet.control_arm(
            chain, [vanet.VirtualPoint(7)], [[0.5, 0.3, 0.2]], [0.0] * 7,
            weights=[[1.0] * 3], damping=[[1.0] * 7],
        )  # fmt: skip
    assert err.value.argument == "plant"
