"""The generation kernels (vanet.kernels.flow_*) against the eager generator, the reference.

The kernel is a pure function of tensors; run op by op (uncompiled) it is checked on every shipped
generation config it covers: the same statuses and step counts, and every recorded quantity equal
to what the flow's own conditioning allows (below). The slow tests compile it (AOTInductor, the
session's cache) and check that compiling changes nothing beyond rounding, that one kernel serves
every batch size, and what ``solver.backend`` chooses.

Tolerances. The kernel computes the same equations as the eager loop in another order of rounding
(columns instead of batched products, Cholesky instead of LU), so the two differ by rounding at
every step, propagated by the flow. How far the flow carries a rounding-sized change is measured,
not assumed: the eager run is repeated from θ(0) moved by a few roundings (:data:`PROBE`) up and
down, and the largest change of each recorded quantity, times 10 (rounding enters at every step,
not once), plus 1e-12 relative (a quantity the probe happens not to move) is the bound for that
quantity. Where the probes move the eager motion's step count (a run that ends at the flow's rest
can end a step earlier or later when the last steps are stiff), the kernel's count must lie within
the probes' and its final posture within their spread (times 10, plus 1e-12).
"""

from __future__ import annotations

import dataclasses
import json

import pytest
import torch
from conftest import CONFIGS
from flow_cases import (
    assert_same_motion,
    bounds,
    exact,
    generator,
    kernel_run,
    moved,
    relative,
    spread,
    spread_of,
)

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig
from vanet.errors import ConfigError
from vanet.generation import (
    FIELDS,
    Generator,
    SolverConfig,
    SubsystemGroup,
)
from vanet.generation.kernel_spec import spec_of
from vanet.generation.stop_rule import verdict
from vanet.generation.trajectory import Fields
from vanet.kernels.flow_kernel import build as build_kernel
from vanet.networks import RecursiveNetwork
from vanet.planning.planners import GoalPlanner

#: Shipped generation configs the kernels cover (iiwa14_random with fewer goals: op by op, the
#: uncompiled kernel is slow).
COVERED = {
    "fig8a": [],
    "fig8b": [],
    "fig8c": [],
    "fig8d": [],
    "fig9": [],
    "iiwa14_generate": [],
    "iiwa14_pose": [],
    "iiwa14_random": ["generation.random_goals=6"],
    "fig8a-equilibrium": ["generation.solver.mode=equilibrium"],
}
#: Shipped generation configs the kernels do not cover, and why (auto runs them eager).
NOT_COVERED = {
    "fig10a": "PotentialFieldPlanner",
    "fig10b": "PotentialFieldPlanner",
    "fig10c": "PotentialFieldPlanner",
    "fig10_failure": "joints fail",
    "iiwa14_shelf": "PotentialFieldPlanner",
}


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(COVERED))
def test_the_kernel_equals_the_eager_loop_on_every_covered_config(name):
    overrides = COVERED[name]
    gen, theta0 = generator(name, overrides)
    ref = gen.run(theta0)
    gen, theta0 = generator(name, overrides)
    got = kernel_run(gen, theta0)
    assert_same_motion(ref, got, bounds(name, overrides, ref))


@pytest.mark.parametrize("name", sorted(NOT_COVERED))
def test_configs_the_kernels_do_not_cover_run_eager_under_auto_and_say_why(name):
    gen, theta0 = generator(name, backend="auto")
    reason = spec_of(gen)
    assert isinstance(reason, str) and NOT_COVERED[name] in reason
    gen, _ = generator(name, backend="compiled")
    with pytest.raises(ConfigError, match="solver.backend: compiled: no kernel covers this run"):
        gen.run(theta0)


@pytest.mark.parametrize("integrator", ["euler", "heun", "rkf45", "ros34pw2"])
def test_every_integrator_of_the_kernel_equals_the_eager_one(integrator):
    overrides = [f"generation.solver.integrator={integrator}"]
    gen, theta0 = generator("fig8a", overrides)
    ref = gen.run(theta0)
    gen, theta0 = generator("fig8a", overrides)
    assert_same_motion(ref, kernel_run(gen, theta0), bounds("fig8a", overrides, ref))


def test_chunks_of_iterations_equal_single_iterations():
    gen, theta0 = generator("fig8b")
    one = kernel_run(gen, theta0, chunk=1)
    gen, theta0 = generator("fig8b")
    three = kernel_run(gen, theta0, chunk=3)  # 3 does not divide the iterations: an idle tail
    assert_same_motion(one, three, exact())  # the same arithmetic, bitwise


def test_record_final_keeps_each_elements_first_and_last_row():
    overrides = ["generation.random_goals=4", "generation.solver.record=final"]
    gen, theta0 = generator("iiwa14_random", overrides)
    ref = gen.run(theta0)
    gen, theta0 = generator("iiwa14_random", overrides)
    got = kernel_run(gen, theta0)
    assert ref.counts.tolist() == got.counts.tolist() == [2, 2, 2, 2]
    assert_same_motion(ref, got, bounds("iiwa14_random", overrides, ref))


def test_a_batch_moves_as_its_elements_alone():
    overrides = ["generation.random_goals=3"]
    gen, theta0 = generator("fig8a", overrides)
    ref = gen.run(theta0)
    tol = bounds("fig8a", overrides, ref)
    gen, theta0 = generator("fig8a", overrides)
    batch = kernel_run(gen, theta0)
    assert_same_motion(ref, batch, tol)
    group = gen.groups[0]
    pl = group.planners[0]
    for b in range(3):
        planner = GoalPlanner(pl.goal[b], weight=pl.weight, schedule=pl.schedule)
        one = Generator([SubsystemGroup(group.network, [planner])], gen.limits, gen.solver)
        alone = kernel_run(one, theta0[b : b + 1])
        assert_same_motion(alone, batch.element(b), tol)


def test_a_fig5_network_runs_on_the_kernel_with_its_learned_coefficients(planar5):
    from vanet.arms.virtual import VirtualPoint

    points = [VirtualPoint.joint(3), VirtualPoint(5)]
    net = RecursiveNetwork(points, 5, generator=torch.Generator().manual_seed(3))
    net.weight.data.add_(0.2)  # weights that are not the link lengths: the network's own arm
    planners = [
        GoalPlanner((-0.2, 0.6), schedule="inverse-distance"),
        GoalPlanner((-0.2, 0.6), schedule="inverse-distance"),
    ]
    theta0 = torch.full((1, 5), 0.3, dtype=torch.float64)
    gen = Generator([SubsystemGroup(net, planners)], planar5.limits(), SolverConfig())
    ref = gen.run(theta0)
    got = kernel_run(gen, theta0)
    assert got.status == ref.status and torch.equal(got.steps, ref.steps)
    assert relative(ref.data["theta"], got.data["theta"]) < 1e-9  # a well-conditioned run


def test_float32_stays_float32():
    gen, theta0 = generator("fig8a")
    theta0 = theta0.float()

    def make():
        return Generator(gen.groups, gen.limits, gen.solver), theta0

    ref = make()[0].run(theta0)
    got = kernel_run(*make())
    assert all(got.data[k].dtype == torch.float32 for k in FIELDS)
    assert_same_motion(ref, got, spread(make, ref))


def test_the_old_compile_key_is_refused_with_a_hint():
    with pytest.raises(ConfigError, match="compile: replaced by solver.backend"):
        load_config(CONFIGS / "fig8a.yaml", GenerateConfig, ["generation.solver.compile=true"])


def test_a_kernel_structure_is_data_that_names_what_it_was_generated_for():
    gen, _ = generator("fig9")
    spec = spec_of(gen)
    assert not isinstance(spec, str)
    assert spec.m == 5 and spec.n == 1 and spec.l == 2 and spec.kinematics == "planar"
    other, _ = generator("fig8a")
    assert spec_of(other) != spec  # fig9's joint limits are constants of its kernel
    assert json.loads(json.dumps(spec.describe())) == json.loads(json.dumps(spec.describe()))


def _uncompiled(choice, like, why):
    """flow_backend.compile_now without a compiler: the kernel function itself."""
    return dataclasses.replace(
        choice, backend="compiled", kernel=build_kernel(choice.spec, verdict), reason=why
    )


@pytest.mark.parametrize("record", ["full", "final"])
def test_auto_hands_a_long_eager_run_over_to_the_kernel_where_it_stands(
    monkeypatch, record, own_cache
):
    from vanet.generation import flow_backend
    from vanet.generation import generator as generator_module

    overrides = ["generation.random_goals=3", f"generation.solver.record={record}"]
    gen, theta0 = generator("fig8a", overrides)
    ref = gen.run(theta0)
    monkeypatch.setattr(flow_backend, "compile_now", _uncompiled)
    monkeypatch.setattr(generator_module, "SWITCH_AFTER", -1.0)  # hand over after one iteration
    gen, theta0 = generator("fig8a", overrides, backend="auto")
    got = gen.run(theta0)
    assert got.backend == "compiled" and "after" in got.backend_reason
    assert_same_motion(ref, got, bounds("fig8a", overrides, ref))
    again = gen.run(theta0)  # the generator keeps its kernel: compiled from the start now
    assert again.backend == "compiled" and "from the cache" in again.backend_reason


def test_one_elements_kernel_runs_as_many_iterations_a_call_as_its_budget_allows(own_cache):
    from vanet.generation import flow_backend

    for name, overrides in (
        ("fig8a", []),
        ("iiwa14_pose", []),
        ("fig8a", ["generation.random_goals=3"]),
    ):
        gen, theta0 = generator(name, overrides, backend="auto")
        choice = flow_backend.choose(gen, theta0)  # nothing cached: the key it would compile
        assert choice.spec is not None and choice.key is not None
        assert choice.key.structure["chunk"] == choice.spec.chunk
        if theta0.shape[0] > 1:  # a batch's kernel: one iteration a call
            assert choice.key.batch is None and choice.spec.chunk == 1
            continue
        calls = flow_backend._operations(dataclasses.replace(choice.spec, chunk=1))
        # as many whole iterations as fit in the budget of torch calls, at least one
        assert choice.key.batch == 1
        assert choice.spec.chunk == max(1, flow_backend.CHUNK_OPERATIONS // calls)
        assert (choice.spec.chunk > 1) == (name == "fig8a")  # ~1,000 calls; the pose ~4,000


def test_auto_runs_eager_without_a_cached_kernel_and_says_so(own_cache):
    gen, theta0 = generator("fig9", backend="auto")
    traj = gen.run(theta0)  # far shorter than a compile: never handed over
    assert traj.backend == "eager"
    assert "no kernel of this structure in the cache" in traj.backend_reason


@pytest.mark.slow
def test_solve_poses_takes_the_backend_and_keeps_its_answers(monkeypatch):
    """solve_poses through ``backend: compiled`` (the kernel run op by op): the same retries,
    kept answers and successes, and the kept motions within the eager ones' probes."""
    from vanet.app.config import ArmConfig
    from vanet.arms.virtual import VirtualPoint
    from vanet.generation import flow_backend
    from vanet.generation.pose_solve import POSE_SOLVER, pose_goals, solve_poses

    arm = load_config(CONFIGS / "arms" / "iiwa14_pose.yaml", ArmConfig).build()
    lim = arm.limits()
    draw = torch.rand(1024, 7, generator=torch.Generator().manual_seed(2026), dtype=torch.float64)
    p, r = arm.frames(
        lim[:, 0] + draw[[266, 545, 754]] * (lim[:, 1] - lim[:, 0]), [VirtualPoint(7)]
    )
    # goals 266, 545, 754 of tests/test_pose.py: one reached, one retry kept, one retry refused
    goals = pose_goals(p[:, 0], r[:, 0])
    ready = torch.tensor([0.0, 0.5, 0.0, -1.2, 0.0, 0.8, 0.0], dtype=torch.float64)
    eager = dataclasses.replace(POSE_SOLVER, backend="eager")
    ref = solve_poses(arm, goals, ready, solver=eager)
    probe = spread_of(
        lambda up: solve_poses(arm, goals, moved(ready, up), solver=eager).trajectory,
        ref.trajectory,
    )
    monkeypatch.setattr(flow_backend, "compile_now", _uncompiled)
    got = solve_poses(arm, goals, ready, solver=dataclasses.replace(eager, backend="compiled"))
    assert got.trajectory.backend == "compiled" and ref.trajectory.backend == "eager"
    assert bool(got.retried.any()) and bool(got.kept.any())  # both of the retry's branches
    for k in ("retried", "kept", "success"):
        assert torch.equal(getattr(got, k), getattr(ref, k)), k
    assert_same_motion(ref.trajectory, got.trajectory, probe)


def test_the_priority_composition_runs_eager_under_auto_and_is_refused_under_compiled():
    overrides = ["generation.solver.composition=priority"]
    gen, theta0 = generator("fig8a", overrides, backend="auto")
    reason = spec_of(gen)
    assert isinstance(reason, str) and "composition: priority" in reason
    gen, _ = generator("fig8a", overrides, backend="compiled")
    with pytest.raises(ConfigError, match="solver.backend: compiled: no kernel covers this run"):
        gen.run(theta0)


def test_the_trajectorys_fields_are_views_of_its_rows_made_when_read():
    layout = {"s": (), "theta": (3,), "points": (2, 2)}
    rows = torch.arange(4 * 8, dtype=torch.float64).reshape(4, 8)
    fields = Fields(rows, layout)
    assert list(fields) == ["s", "theta", "points"] and len(fields) == 3
    assert torch.equal(fields["s"], rows[:, 0])
    assert torch.equal(fields["theta"], rows[:, 1:4])
    assert torch.equal(fields["points"], rows[:, 4:].reshape(4, 2, 2))
    assert fields["theta"] is fields["theta"]  # made once
    assert fields["points"].data_ptr() == rows[:, 4:].data_ptr()  # a view, not a copy
    with pytest.raises(KeyError):
        fields["lam"]
    with pytest.raises(ValueError, match="7 columns for a layout of 8"):
        Fields(rows[:, :7], layout)


def test_repeated_kernel_runs_of_one_generator_do_not_share_their_results():
    # the loop's start tensors are made once per batch size and reused
    gen, theta0 = generator("fig8a")
    first = kernel_run(gen, theta0)
    kept = {k: v.clone() for k, v in first.data.items()}
    second = kernel_run(gen, theta0 * 0.9)
    assert not torch.equal(second.final("theta"), first.final("theta"))  # another motion
    assert all(torch.equal(kept[k], first.data[k]) for k in kept)
    assert torch.equal(kernel_run(gen, theta0).data["theta"], first.data["theta"])
