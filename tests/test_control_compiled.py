"""The compiled control kernel (``control.backend: compiled``) against the eager loop; slow: it compiles.

One step kernel is compiled for the whole module (Fig. 14(a)'s closed loop: the 5-link arm, two
subsystems, dopri5) into the session's temporary cache (tests/conftest.py), and reused: by the
batch, by its runs one by one, by ``auto``, and by a second process, which loads it without
compiling; and the same step as a single-row kernel (a static batch of one), for one run. The compiled
right-hand side alone is held against the controller's to 1e-12 on three more shipped configs,
one for each of the plants' code paths (a cold compile each: ~20-60 s of CPU). The kernel's
arithmetic against the reference on every shipped config is tests/test_control_kernels.py (run
eagerly, it is what inductor compiles); the full runs are in benchmarks/control.py.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import torch
from conftest import CONFIGS, ROOT
from control_cases import F64, closed_loop, kernel_run, random_states

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, build_batch, run_batch
from vanet.control.compiled_loop import gains
from vanet.kernels import cache
from vanet.kernels.control_rhs import Gains, rhs
from vanet.kernels.control_step import BATCHED, MODULES, control_key, example_inputs, step_function
from vanet.kernels.control_structure import structure_of

pytestmark = pytest.mark.slow

SHORT = ("control.t_final=0.3", "control.random_goals=3")


def fig14a(*overrides: str) -> ControlConfig:
    return load_config(CONFIGS / "fig14a.yaml", ControlConfig, overrides)


@pytest.fixture(scope="module")
def compiled_batch():
    """Fig. 14(a)'s batch of three goals with ``backend: compiled`` (compiled here if not cached)."""
    return run_batch(fig14a(*SHORT, "control.backend=compiled"))


def one_goal(cfg: ControlConfig, goal: tuple[float, ...]) -> ControlConfig:
    """``cfg`` as a single run to ``goal`` (both subsystems' target)."""
    s0, s1 = cfg.control.subsystems
    ctl = dataclasses.replace(
        cfg.control,
        random_goals=0,
        subsystems=(dataclasses.replace(s0, target=goal), dataclasses.replace(s1, target=goal)),
    )
    return dataclasses.replace(cfg, control=ctl)


@pytest.fixture(scope="module")
def single_row_kernel():
    """Fig. 14(a)'s step as a single-row kernel (compiled here if not cached)."""
    one = one_goal(fig14a(*SHORT), (1.0, 0.5))
    controller, _, _ = build_batch(one)
    s = structure_of(controller, one.control.integrator.build())
    key = cache.for_rows(control_key(s, F64, "cpu"), 1)
    assert key.batch == 1
    return s, cache.compiled(key, step_function(s), example_inputs(s, F64, "cpu", 1), BATCHED)


@functools.cache
def yardstick() -> dict[str, float]:
    """The eager loop's own response to rounding on the batch above: its run against its run
    with f one ulp larger, per field."""
    cfg = fig14a(*SHORT)
    eager = kernel_run(cfg, backend_kernel=False)
    nudged = kernel_run(cfg, backend_kernel=False, nudged=True)
    return {
        key: float((getattr(eager, key) - getattr(nudged, key)).abs().nan_to_num(0).max())
        for key in ("t", "theta", "dtheta", "H")
    }


def test_the_compiled_kernel_takes_the_eager_loops_steps(compiled_batch):
    cfg = fig14a(*SHORT)
    eager = kernel_run(cfg, backend_kernel=False)
    assert compiled_batch.backend == "compiled"
    assert compiled_batch.status == eager.status
    assert torch.equal(compiled_batch.steps, eager.steps)
    assert torch.equal(compiled_batch.samples, eager.samples)
    for key in ("t", "theta", "dtheta", "H"):
        # as in tests/test_control_kernels.py: within ten times the reference's own response
        # to a one-ulp change of its rates (the adaptive step size amplifies rounding)
        tol = 10 * yardstick()[key] + 1e-12
        torch.testing.assert_close(
            getattr(compiled_batch, key), getattr(eager, key), rtol=0, atol=tol, equal_nan=True
        )


def test_a_compiled_batch_equals_its_runs_one_by_one(compiled_batch, single_row_kernel):
    cfg = fig14a(*SHORT, "control.backend=compiled")
    goals = [tuple(g) for g in compiled_batch.targets[:, -1].tolist()]
    for b, goal in enumerate(goals):
        # alone: on the single-row kernel, from the cache
        alone, mine = run_batch(one_goal(cfg, goal)), compiled_batch.element(b)
        assert alone.backend == "compiled" and "from the cache" in alone.backend_note
        assert int(alone.steps[0]) == mine.steps
        assert alone.status[0].value == mine.status
        # every row's arithmetic is its own; a row's place in the batch can only change which
        # of the kernel's loops (vectorised or not) computes it: rounding, as above
        tol = 10 * yardstick()["theta"] + 1e-12
        torch.testing.assert_close(alone.element(0).theta, mine.theta, rtol=0, atol=tol)


def test_one_run_on_the_single_row_kernel_takes_the_eager_loops_steps(
    compiled_batch, single_row_kernel
):
    # a static batch of one whose outputs the next call overwrites (the loop copies the samples
    # it keeps: a lost copy would leave every sample the last one)
    s, kernel = single_row_kernel
    assert kernel.reuses_outputs
    inputs = example_inputs(s, F64, "cpu", rows=1)
    first, second = kernel(*inputs), kernel(*inputs)  # its outputs: in buffers it keeps
    assert all(a.data_ptr() == b.data_ptr() for a, b in zip(first, second))
    one = one_goal(fig14a(*SHORT), tuple(compiled_batch.targets[1, -1].tolist()))
    ctl = one.control
    eager = kernel_run(one, backend_kernel=False)
    got = run_batch(dataclasses.replace(one, control=dataclasses.replace(ctl, backend="compiled")))
    assert got.backend == "compiled" and "from the cache" in got.backend_note
    assert got.status == eager.status
    assert torch.equal(got.steps, eager.steps) and torch.equal(got.samples, eager.samples)
    assert len(set(got.t[0].tolist())) == int(got.samples[0])  # every sample its own time
    for key_ in ("t", "theta", "dtheta", "H"):
        tol = 10 * yardstick()[key_] + 1e-12
        torch.testing.assert_close(
            getattr(got, key_), getattr(eager, key_), rtol=0, atol=tol, equal_nan=True
        )


def test_auto_uses_the_cached_kernel(compiled_batch):
    before = cache.STATS["compiled"]
    run = run_batch(fig14a(*SHORT))  # backend: auto, the default
    assert run.backend == "compiled" and run.backend_note == "compiled (kernel from the cache)"
    assert cache.STATS["compiled"] == before
    assert torch.equal(run.steps, compiled_batch.steps)


SECOND = """
import json, sys
from vanet.app.cli import main
from vanet.control.compiled_loop import gains
from vanet.kernels import cache
from vanet.kernels.control_rhs import Gains, rhs
from vanet.kernels.control_step import MODULES
from vanet.kernels.control_structure import structure_of
status = main(sys.argv[1:])
print(json.dumps({"status": status, "stats": dict(cache.STATS)}))
"""


def test_a_second_process_loads_the_kernel_without_compiling(compiled_batch, tmp_path):
    out = tmp_path / "run"
    args = ["control", str(CONFIGS / "fig14a.yaml"), "--quiet", "--out", str(out)]
    args += ["--set", "control.t_final=0.2", "--set", "control.random_goals=3"]
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join((str(ROOT), os.environ.get("PYTHONPATH", ""))),
    }
    proc = subprocess.run(
        [sys.executable, "-c", SECOND, *args], env=env, capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr
    lines = proc.stdout.strip().splitlines()
    result = json.loads(lines[-1])
    assert result["status"] == 0
    assert result["stats"].get("compiled", 0) == 0 and result["stats"]["loaded"] == 1
    assert any("backend: compiled (kernel from the cache)" in line for line in lines)
    data = np.load(out / "trajectory.npz")
    assert str(data["backend"]) == "compiled"
    meta = json.loads((out / "trajectory.json").read_text())
    assert meta["backend"] == "compiled (kernel from the cache)"


#: The right-hand side compiled on its own: the planar plant with Q3's manipulability and its
#: closed-form gradient (fig12c), nine subsystems holding their places (fig14b), the URDF chain's
#: CRBA/RNEA and its points (iiwa14_control). The other shipped configs are these plants with
#: fewer terms (tests/test_control_kernels.py holds every one's kernel arithmetic, run eagerly).
COMPILED_RHS = ("fig12c", "fig14b", "iiwa14_control")


@pytest.mark.parametrize("name", COMPILED_RHS)
def test_the_compiled_right_hand_side_equals_the_controllers(name):
    cfg, controller, theta0, q0 = closed_loop(name)
    s = structure_of(controller, cfg.control.integrator.build())
    y = random_states(controller, theta0.expand(4, -1), q0.expand(4))
    g = gains(controller, 4, y)
    key = cache.KernelKey("control.rhs", s.description(), torch.float64, "cpu", None, MODULES)
    kernel = cache.compiled(
        key, lambda y, *g: (rhs(s, y, Gains(*g)),), [y.T.contiguous(), *g], (-1,) * 7
    )
    with torch.inference_mode():
        got, want = kernel(y.T.contiguous(), *g)[0].T, controller.rhs(None, y)
    assert got.dtype == torch.float64
    m = theta0.shape[-1]
    acc = slice(m, 2 * m)
    # θ̇, q̇, Ḣ: the same formulas summed in other orders (inductor's loops), ~1e-16 relative
    rest = (torch.cat((v[:, :m], v[:, 2 * m :]), -1) for v in (got, want))
    torch.testing.assert_close(*rest, rtol=1e-12, atol=1e-12)
    # θ̈ = M⁻¹(...): a backward-stable m×m solve in other orders differs by up to about
    # m ε cond(M) of |θ̈| (normwise); cond(M) is ~60 (fig12c), ~1.5e3 (fig14b) and ~5e3
    # (iiwa14, whose wrist inertias are small) at these states: 1e-13 to 8e-12
    cond = torch.linalg.cond(controller.dynamics.mass_matrix(y[:, :m]))
    bound = m * torch.finfo(torch.float64).eps * cond * want[:, acc].abs().amax(-1) + 1e-12
    assert bool(((got[:, acc] - want[:, acc]).abs().amax(-1) <= bound).all())
