"""Virtual-arm control of the iiwa14 (#15): the spatial analogue of Fig. 14 on ChainDynamics."""

from __future__ import annotations

import functools

import pytest
import torch
from conftest import CONFIGS

from vanet.app.cli import main
from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, run_config

#: A short horizon: the whole approach takes ~10 s of simulated time (minutes of CPU here).
T = "control.t_final=0.3"


@functools.cache
def run(name: str):
    """One short run per config, shared by the tests of this module."""
    return run_config(load_config(CONFIGS / f"{name}.yaml", ControlConfig, (T,)))


def test_the_flange_heads_for_its_goal_with_h_falling():
    r = run("iiwa14_control_elbow")
    h0 = float(r.H[0])
    # H (39) cannot rise along the exact motion; rodas3 at rtol 1e-5 leaves H's rounding far below
    # 1e-7 H(0) per sample, while H loses about a third of H(0) in the first second
    assert float(r.H.diff().max()) <= 1e-7 * h0
    assert float(r.H[-1]) < h0
    start = (r.points[0, -1] - r.targets[-1]).norm()
    end = (r.points[-1, -1] - r.targets[-1]).norm()
    # the flange covers 0.54 m to G; the elbow's pull is the weaker, and it first gives way
    # (it reaches its own target later: docs/dynamics.md)
    assert float(end) < 0.5 * float(start)


@pytest.mark.slow
def test_a_held_elbow_stays_nearer_its_start_than_a_sent_one(tmp_path):
    held, sent = run("iiwa14_control"), run("iiwa14_control_elbow")
    moved = lambda r: float((r.points[-1, 0] - r.points[0, 0]).norm())  # noqa: E731
    assert moved(held) < moved(sent)
    torch.testing.assert_close(held.targets[0], held.points[0, 0])  # "hold": its own start
    out = tmp_path / "iiwa"
    args = ["control", str(CONFIGS / "iiwa14_control.yaml"), "--out", str(out), "--quiet"]
    assert main([*args, "--set", "control.t_final=0.02"]) == 0
    assert (out / "stick_figure.png").is_file()  # the 3-D picture of a spatial arm
