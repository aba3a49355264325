"""Batched control (#15): B runs side by side equal the same runs one at a time, each its own status."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch
from conftest import CONFIGS

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, run_batch, run_config
from vanet.control import Status

#: Short horizons: the runs are compared step by step, not at rest (that is tests/test_control.py).
T = "control.t_final=0.4"


def fig14a(*overrides: str) -> ControlConfig:
    return load_config(CONFIGS / "fig14a.yaml", ControlConfig, (T, *overrides))


def variants() -> list[ControlConfig]:
    """Runs that differ in start, goals, weights, damping and every μ setting but ``scaled``."""
    base = fig14a()
    moved = fig14a("theta0=[-0.3,0.6,0.2,0.5,0.1]")
    s0, s1 = moved.control.subsystems
    moved = dataclasses.replace(
        moved,
        control=dataclasses.replace(
            moved.control, subsystems=(s0, dataclasses.replace(s1, target=(0.1, 0.7)))
        ),
    )
    s0, s1 = base.control.subsystems
    gains = dataclasses.replace(
        base.control,
        subsystems=(
            dataclasses.replace(s0, weight=(120.0, 90.0)),
            dataclasses.replace(s1, damping=(6.0, 5.0, 3.0, 2.0, 1.5)),
        ),
        multiplier=dataclasses.replace(
            base.control.multiplier, gamma_max=20.0, q0=0.3, alpha=1.0e-6
        ),
    )
    return [base, moved, dataclasses.replace(base, control=gains)]


def test_a_batch_equals_its_runs_one_by_one():
    cfgs = variants()
    batch = run_batch(cfgs)
    assert len(batch) == len(cfgs)
    for b, cfg in enumerate(cfgs):
        alone, mine = run_config(cfg), batch.element(b)
        assert mine.steps == alone.steps  # each row accepts and rejects exactly its own steps
        assert mine.status == alone.status == Status.TIME_CAP
        for key in ("t", "theta", "dtheta", "q", "tau", "tau_i", "points", "H"):
            # the same steps on the same numbers; only the batched matrix products' summation
            # order may differ (1e-16 relative), which 0.4 s of motion keeps far below 1e-10
            torch.testing.assert_close(
                getattr(mine, key), getattr(alone, key), atol=1e-10, rtol=0, msg=key
            )


def test_random_goals_from_the_command_line_give_one_status_and_a_falling_h_per_run(tmp_path):
    out = tmp_path / "batch"
    args = ["control", str(CONFIGS / "fig14a.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "control.random_goals=4", "--set", T]) == 0
    data = np.load(out / "trajectory.npz")
    assert data["theta"].shape[0] == 4 and len(data["status"]) == 4
    assert set(data["status"]) <= {s.value for s in Status}
    goals = data["targets"][:, -1]
    assert len({tuple(g) for g in goals.round(6)}) == 4  # four different goals
    for b in range(4):
        h = data["H"][b, : data["samples"][b]]
        # as in tests/test_control.py: dopri5 at rtol 1e-6 keeps H's rounding below 1e-7 H(0)
        assert np.diff(h).max() <= 1e-7 * h[0]
