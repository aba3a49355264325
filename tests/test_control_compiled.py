"""The fused step of the closed loop (vanet.control.compiled) against the reference loop.

The fused step is what ``control.compile: true`` compiles; compiling takes minutes of CPU (gcc), so
the tests run the fused function eagerly against the eager loop, and check the two
decompositions the compiled graph uses (the mass matrix's Cholesky solve, the masked cumsum)
against torch; the compiled run itself is compared with the eager one in
``benchmarks/control.py`` (its last table).
"""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, build_batch, run_batch, run_config
from vanet.control import Status, simulate_batch
from vanet.control.compiled import cholesky_solve, masked_cumsum
from vanet.errors import ConfigError, VanetError

F64 = torch.float64
KEYS = ("t", "theta", "dtheta", "q", "tau", "points", "H", "dissipated")


def simulate(cfg: ControlConfig, mode: str):
    controller, theta0, q0 = build_batch(cfg)
    c = cfg.control
    return simulate_batch(
        controller,
        theta0,
        q0,
        c.integrator.build(),
        c.t_final,
        c.record_dt,
        c.rest_velocity,
        c.rest_delta,
        mode=mode,
    )


def assert_same_runs(a, b) -> None:
    assert a.status == b.status
    assert torch.equal(a.steps, b.steps)  # each row accepts and rejects the same steps
    assert torch.equal(a.samples, b.samples)
    for key in KEYS:
        # the same operations on the same rows; only a batched product's summation order over
        # the rows it is given may differ (1e-16 relative), far below 1e-12 over these runs
        x, y = getattr(a, key), getattr(b, key)
        torch.testing.assert_close(x, y, atol=1e-12, rtol=0, equal_nan=True, msg=key)


@pytest.mark.parametrize(
    ("name", "overrides"),
    [
        ("fig12a", ("control.t_final=0.2",)),  # dopri5 (FSAL), one run
        # a batch whose runs take different numbers of steps: the first to reach t_final is
        # masked while the others go on
        ("fig14a", ("control.t_final=0.3", "control.random_goals=3")),
        ("iiwa14_control", ("control.t_final=0.03",)),  # rodas3: the Jacobian in the step
    ],
)
def test_the_fused_step_equals_the_eager_loop(name, overrides):
    cfg = load_config(CONFIGS / f"{name}.yaml", ControlConfig, overrides)
    eager, fused = simulate(cfg, "eager"), simulate(cfg, "fused")
    assert_same_runs(eager, fused)
    assert fused.compile_seconds is None  # nothing compiled
    for b in range(len(fused)):
        h = fused.H[b, : fused.samples[b]]
        # as in tests/test_control.py: the integrators' tolerances keep H's rounding below
        # 1e-7 H(0) (rtol 1e-6 for dopri5, 1e-5 for the iiwa's rodas3 over 0.1 s)
        assert float(torch.diff(h).max()) <= 1e-7 * float(h[0])


def test_the_batch_above_ends_its_runs_at_different_iterations():
    # guards the test above: its runs must take different numbers of steps (the masking acts)
    overrides = ("control.t_final=0.3", "control.random_goals=3")
    cfg = load_config(CONFIGS / "fig14a.yaml", ControlConfig, overrides)
    assert len(set(simulate(cfg, "fused").steps.tolist())) > 1


def test_a_batch_of_iiwa_runs_equals_its_runs_one_by_one():
    span = "control.t_final=0.05"
    goals = "control.goals=[[0.55,0.33,0.23],[0.35,0.3,0.6]]"
    cfg = load_config(CONFIGS / "iiwa14_control.yaml", ControlConfig, (span, goals))
    batch = run_batch(cfg)
    assert len(batch) == 2
    for b, goal in enumerate(cfg.control.goals):
        s0, s1 = cfg.control.subsystems  # the batch replaces the coordinate target (s1's)
        ctl = dataclasses.replace(
            cfg.control, goals=(), subsystems=(s0, dataclasses.replace(s1, target=goal))
        )
        alone, mine = run_config(dataclasses.replace(cfg, control=ctl)), batch.element(b)
        assert mine.steps == alone.steps
        assert mine.status == alone.status == Status.TIME_CAP
        for key in ("t", "theta", "dtheta", "q", "tau", "points", "H"):
            # the same steps; batched products' summation order only (1e-16 relative)
            torch.testing.assert_close(
                getattr(mine, key), getattr(alone, key), atol=1e-10, rtol=0, msg=key
            )


@pytest.mark.parametrize("m", [1, 2, 3, 5, 7])
def test_the_unrolled_cholesky_solve_equals_torch(m):
    gen = torch.Generator().manual_seed(m)
    a = torch.randn(4, m, m, generator=gen, dtype=F64)
    spd = a @ a.mT + 0.1 * torch.eye(m, dtype=F64)  # symmetric positive definite, as M is
    b = torch.randn(4, m, generator=gen, dtype=F64)
    expected = torch.linalg.solve(spd, b)
    # condition numbers here are below ~1e4: both solves agree to ~1e-12 relative
    torch.testing.assert_close(cholesky_solve(spd, b), expected, atol=1e-10, rtol=1e-10)


@pytest.mark.parametrize("dim", [0, 1, -1])
def test_the_masked_cumsum_equals_torch(dim):
    x = torch.randn(3, 4, 5, generator=torch.Generator().manual_seed(1), dtype=F64)
    # sums of at most 5 numbers of order 1, in another order: rounding only
    torch.testing.assert_close(masked_cumsum(x, dim), torch.cumsum(x, dim), atol=1e-14, rtol=0)


def test_an_unknown_mode_is_refused():
    cfg = load_config(CONFIGS / "fig12a.yaml", ControlConfig, ("control.t_final=0.01",))
    with pytest.raises(VanetError, match="mode 'fast' unknown"):
        simulate(cfg, "fast")


def test_control_compile_takes_a_boolean():
    with pytest.raises(ConfigError, match="control.compile"):
        load_config(CONFIGS / "fig12a.yaml", ControlConfig, ("control.compile=3",))
    cfg = load_config(CONFIGS / "fig12a.yaml", ControlConfig, ("control.compile=true",))
    assert cfg.control.compile is True
