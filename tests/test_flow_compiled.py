"""The compiled generation kernels: compiling changes nothing beyond rounding, one kernel serves
every batch size, another process loads it, and ``solver.backend`` chooses it.

Slow: four kernels are compiled (AOTInductor: fig8a's two modes for one element and its path
mode for a batch, tens of seconds of CPU each, and iiwa14_pose's for one element, about a
minute: a URDF chain on pose coordinates) into the session's cache (``tests/conftest.py``), and
every test here reuses them. The bounds are those of
``tests/test_flow_kernel.py`` (the eager flow's response to rounding-sized changes).
"""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import torch
from conftest import CONFIGS, ROOT
from flow_cases import assert_same_motion, bounds, generator

from vanet.generation import Generator, SubsystemGroup, flow_backend
from vanet.kernels import cache
from vanet.planning.planners import GoalPlanner

pytestmark = pytest.mark.slow


def compiled_and_eager(name: str, overrides=()):
    gen, theta0 = generator(name, overrides)
    ref = gen.run(theta0)
    gen, theta0 = generator(name, overrides, backend="compiled")
    return ref, gen.run(theta0), gen


def single_row(gen: Generator, theta0) -> bool:
    """Whether ``gen``'s run of ``theta0`` took a single-row kernel: a static batch of one whose
    temporaries are on the stack, so that two calls return their outputs in the same buffers."""
    choice = flow_backend.choose(gen, theta0)
    if choice.key is None or choice.key.batch != 1 or not choice.kernel.reuses_outputs:
        return False
    assert choice.spec is not None
    inputs = flow_backend.examples(choice.spec, theta0, rows=1)
    first, second = choice.kernel(*inputs), choice.kernel(*inputs)
    return all(a.data_ptr() == b.data_ptr() for a, b in zip(first, second))


def test_the_compiled_kernel_moves_as_the_eager_loop():
    # one element: the single-row kernel, whose outputs the next call overwrites (the loop
    # copies the record rows it keeps: a lost copy would leave every row the last one)
    ref, got, gen = compiled_and_eager("fig8a")
    assert got.backend == "compiled"
    assert single_row(gen, generator("fig8a")[1])
    assert_same_motion(ref, got, bounds("fig8a", [], ref))
    # the trajectory owns its tensors: another run on the same kernel (its output buffers and
    # the loop's start tensors reused) changes nothing in it, and none is an inference tensor
    kept = {k: v.clone() for k, v in got.data.items()}, got.steps.clone(), got.arrival.clone()
    other = gen.run(generator("fig8a")[1] * 0.9)
    assert not torch.equal(other.final("theta"), got.final("theta"))  # another motion
    assert all(torch.equal(kept[0][k], got.data[k]) for k in kept[0])
    assert torch.equal(kept[1], got.steps)
    assert torch.allclose(kept[2], got.arrival, rtol=0, atol=0, equal_nan=True)
    assert not any(t.is_inference() for t in [*got.data.values(), got.steps, got.counts])
    assert_same_motion(ref, gen.run(generator("fig8a")[1]), bounds("fig8a", [], ref))


def test_one_kernel_serves_every_batch_size_and_an_element_moves_as_it_does_alone():
    generator("fig8a", backend="compiled")[0].run(generator("fig8a")[1])  # one element's kernel
    overrides = ["generation.random_goals=5"]
    ref, batch, gen = compiled_and_eager("fig8a", overrides)  # the batch's kernel
    before = cache.STATS["compiled"]
    three = generator("fig8a", ["generation.random_goals=3"], backend="compiled")
    assert three[0].run(three[1]).backend == "compiled"
    assert cache.STATS["compiled"] == before  # B = 3 after B = 5: no new compile
    tol = bounds("fig8a", overrides, ref)
    assert_same_motion(ref, batch, tol)
    theta0 = generator("fig8a", overrides)[1]
    group, pl = gen.groups[0], gen.groups[0].planners[0]
    for b in range(5):
        one = GoalPlanner(pl.goal[b], weight=pl.weight, schedule=pl.schedule)
        alone = Generator([SubsystemGroup(group.network, [one])], gen.limits, gen.solver)
        # alone: on the single-row kernel, from the cache
        assert_same_motion(alone.run(theta0[b : b + 1]), batch.element(b), tol)
    assert cache.STATS["compiled"] == before


def test_the_equilibrium_modes_kernel_moves_as_its_eager_loop():
    overrides = ["generation.solver.mode=equilibrium"]
    ref, got, _ = compiled_and_eager("fig8a", overrides)
    assert got.backend == "compiled"
    assert_same_motion(ref, got, bounds("fig8a", overrides, ref))


def test_the_pose_kernel_of_a_urdf_chain_moves_as_the_eager_loop():
    ref, got, _ = compiled_and_eager("iiwa14_pose")  # two points, l = 6, the iiwa's URDF chain
    assert got.backend == "compiled"
    assert_same_motion(ref, got, bounds("iiwa14_pose", [], ref))


def test_auto_takes_the_cached_kernel_and_another_process_loads_it(kernel_cache):
    generator("fig8a", backend="compiled")[0].run(generator("fig8a")[1])  # compiled (or cached)
    gen, theta0 = generator("fig8a", backend="auto")
    traj = gen.run(theta0)
    assert traj.backend == "compiled" and "from the cache" in traj.backend_reason
    env = {**os.environ, "PYTHONPATH": str(ROOT), cache.ENV: str(kernel_cache)}
    out = subprocess.run(
        [sys.executable, "-m", "vanet.app.cli", "generate", str(CONFIGS / "fig8a.yaml"),
         "--out", str(kernel_cache.parent / "fig8a-run"), "--quiet"],
        capture_output=True, text=True, env=env, cwd=ROOT, check=True,
    )  # fmt: skip
    assert "backend: compiled (the kernel of this structure, from the cache)" in out.stdout
    assert "compiling" not in out.stderr
