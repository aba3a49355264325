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

from vanet.app.config import load_config
from vanet.app.recipes.generate_recipe import GenerateConfig, build
from vanet.errors import ConfigError
from vanet.generation import (
    FIELDS,
    Generator,
    SolverConfig,
    SubsystemGroup,
    Trajectory,
    kernel_loop,
)
from vanet.generation.generator import COMPACT
from vanet.generation.kernel_spec import spec_of
from vanet.generation.stop_rule import verdict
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


def generator(name: str, overrides=(), backend: str = "eager") -> tuple[Generator, torch.Tensor]:
    cfg = load_config(
        CONFIGS / f"{name.split('-')[0]}.yaml",
        GenerateConfig,
        [*overrides, f"generation.solver.backend={backend}"],
    )
    gen, theta0 = build(cfg)
    return gen, theta0.reshape(-1, theta0.shape[-1])


def kernel_run(gen: Generator, theta0: torch.Tensor, chunk: int = 1) -> Trajectory:
    """The generator's motion with its kernel, uncompiled (op by op)."""
    spec = spec_of(gen, chunk)
    assert not isinstance(spec, str), spec
    with torch.inference_mode():
        rows, steps, codes, arrival = kernel_loop.run(
            gen, build_kernel(spec, verdict), spec, theta0, gen.solver.lambda0, False, COMPACT
        )
    return rows.trajectory(steps, codes, arrival, "kernel")


#: The relative change of θ(0) that probes the flow's conditioning: a few roundings (the machine
#: epsilon of float64 is 2.2e-16; the kernel rounds a few times in every quantity of every step).
PROBE = 1e-15


def moved(theta0: torch.Tensor, up: bool) -> torch.Tensor:
    """θ(0) changed by the relative :data:`PROBE` (in float32, by the same number of roundings)."""
    eps = PROBE * torch.finfo(theta0.dtype).eps / torch.finfo(torch.float64).eps
    return theta0 * (1 + (eps if up else -eps))


@dataclasses.dataclass
class Probe:
    """What rounding-sized changes do to an eager motion (module docstring).

    Attributes:
        rows: Per field, the bound on a row-by-row difference.
        stable: The probes kept every status and step count: compare row by row.
        steps: (2, B) the fewest and the most steps of the eager motion and its probes.
        statuses: The statuses the eager motion and its probes ended with, per element.
        final: The bound on the final posture's difference (also where the steps moved).
        arrival: The bound on the arrival's difference.
    """

    rows: dict[str, float]
    stable: bool = True
    steps: torch.Tensor | None = None
    statuses: list | None = None
    final: float = 0.0
    arrival: float = 0.0


def bounds(name: str, overrides, ref: Trajectory) -> Probe:
    """The :class:`Probe` of a config's eager motion ``ref``."""
    return spread(lambda: generator(name, overrides), ref)


def spread(make, ref: Trajectory) -> Probe:
    """The :class:`Probe` of ``ref``: ``make()`` gives a fresh (generator, θ(0))."""

    def run(up: bool) -> Trajectory:
        gen, theta0 = make()
        return gen.run(moved(theta0, up))

    return spread_of(run, ref)


def spread_of(run, ref: Trajectory) -> Probe:
    """The :class:`Probe` of ``ref``: ``run(up)`` gives the motion from θ(0) :func:`moved`."""
    out = dict.fromkeys(FIELDS, 0.0)
    stable, final, arrival = True, 0.0, 0.0
    steps = [ref.steps]
    statuses = [{st} for st in ref.status]
    for up in (True, False):
        other = run(up)
        steps.append(other.steps)
        for seen, st in zip(statuses, other.status):
            seen.add(st)
        final = max(final, relative(ref.final("theta"), other.final("theta")))
        arrival = max(arrival, relative(ref.arrival, other.arrival))
        if other.status != ref.status or not torch.equal(other.steps, ref.steps):
            stable = False  # the step count moved too: no row-by-row comparison
            continue
        for k in FIELDS:
            out[k] = max(out[k], relative(ref.data[k], other.data[k]))
    counts = torch.stack(steps)
    return Probe(
        {k: 10 * v + 1e-12 for k, v in out.items()},
        stable,
        torch.stack((counts.amin(0), counts.amax(0))),
        statuses,
        10 * final + 1e-12,
        10 * arrival + 1e-12,
    )


def exact() -> Probe:
    """No difference at all (the same arithmetic)."""
    return Probe(dict.fromkeys(FIELDS, 0.0))


def relative(a: torch.Tensor, b: torch.Tensor) -> float:
    """max |a − b| / max(1, |a|), infinities and nans equal where both are."""
    same = (a == b) | (torch.isnan(a) & torch.isnan(b))
    diff = torch.where(same, 0.0, (a - b).abs() / a.abs().clamp_min(1.0))
    return float(diff.max()) if diff.numel() else 0.0


def assert_same_motion(ref: Trajectory, got: Trajectory, probe: Probe) -> None:
    """The same motion, or where rounding-sized changes move the eager one's step count too,
    an end within what they move it (:class:`Probe`)."""
    for k in FIELDS:
        assert got.data[k].dtype == ref.data[k].dtype
    if not probe.stable:
        assert probe.steps is not None and probe.statuses is not None
        assert all(st in seen for st, seen in zip(got.status, probe.statuses))
        assert bool(((probe.steps[0] <= got.steps) & (got.steps <= probe.steps[1])).all())
        assert relative(ref.final("theta"), got.final("theta")) <= probe.final
        assert relative(ref.arrival, got.arrival) <= probe.arrival
        return
    assert got.status == ref.status
    assert torch.equal(got.steps, ref.steps)
    assert torch.equal(got.counts, ref.counts)
    assert relative(ref.arrival, got.arrival) <= probe.rows["s"]
    for k in FIELDS:
        assert relative(ref.data[k], got.data[k]) <= probe.rows[k], k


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
def test_auto_hands_a_long_eager_run_over_to_the_kernel_where_it_stands(monkeypatch, record):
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


def test_auto_runs_eager_without_a_cached_kernel_and_says_so():
    gen, theta0 = generator("fig9", backend="auto")  # no test compiles fig9's kernel
    traj = gen.run(theta0)  # far shorter than a compile: never handed over
    assert traj.backend == "eager"
    assert "no kernel of this structure in the cache" in traj.backend_reason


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
