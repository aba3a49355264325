"""The control kernels (vanet.kernels.control_*) against the eager closed loop, without compiling.

A kernel is a pure tensor function; run eagerly, it is the same arithmetic that inductor compiles.
Here it is held against the reference on every shipped control config: its right-hand side at
random states, one integrator attempt, and whole (short) runs through the kernel loop with the
same statuses, step counts and samples. The compiled kernels are tests/test_control_compiled.py.
"""

from __future__ import annotations

import dataclasses

import pytest
import torch
from conftest import CONFIGS
from control_cases import attempt_inputs, closed_loop, kernel_run, random_states

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig
from vanet.control import Controller, ControlOptions, simulate_batch
from vanet.control.compiled_loop import gains
from vanet.control.control_backend import Plan
from vanet.errors import ArgumentError, ConfigError, VanetError
from vanet.integrators import jacobian_by_differences
from vanet.kernels.control_rhs import Gains, rhs
from vanet.kernels.control_step import control_key, step_function
from vanet.kernels.control_structure import structure_of
from vanet.kernels.unrolled import cholesky_solve, inverse

F64 = torch.float64
#: Every shipped control config, and two variants: the joint stops, and a batch of goals.
SHIPPED = [
    ("fig12a", ()),
    ("fig12b", ()),
    ("fig12c", ()),
    ("fig14a", ()),
    ("fig14b", ()),
    ("fig14c", ()),
    ("iiwa14_control", ()),
    ("iiwa14_control_elbow", ()),
    ("fig14a", ("control.stops={}",)),
    ("fig14a", ("control.random_goals=3",)),
]


@pytest.mark.parametrize(("name", "overrides"), SHIPPED)
def test_the_kernels_right_hand_side_equals_the_controllers(name, overrides):
    cfg, controller, theta0, q0 = closed_loop(name, overrides)
    s = structure_of(controller, cfg.control.integrator.build())
    assert not isinstance(s, str), s
    y = random_states(controller, theta0, q0)
    if "stops" in str(overrides):
        y[:, 0] = 3.4  # joint 1 beyond its limit π: the stops push
    with torch.inference_mode():
        want = controller.rhs(None, y)
        got = rhs(s, y.T, Gains(*gains(controller, y.shape[0], y))).T  # the kernel's columns
    # the bar, 1e-12: the same formulas, mostly in the same order (~1e-16 per
    # operation), amplified in θ̈ = M⁻¹(...) by cond(M): ~60 (fig12), ~1.5e3 (fig14), ~5e3
    # (iiwa14), so 1e-12 holds only while the solve's rounding stays well below its bound
    # m ε cond(M) (8e-12 for the iiwa); the compiled kernel, whose loops reorder the sums more,
    # is held to that bound (tests/test_control_compiled.py)
    torch.testing.assert_close(got, want, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize(("name", "overrides"), SHIPPED)
def test_one_kernel_step_equals_the_integrators_attempt(name, overrides):
    cfg, controller, theta0, q0 = closed_loop(name, overrides)
    integrator = cfg.control.integrator.build()
    s = structure_of(controller, integrator)
    # near the start of the run (its first steps are tried from here)
    y = random_states(controller, theta0, q0, seed=1, speed=0.01, spread=0.01)
    with torch.inference_mode():
        args = attempt_inputs(cfg, controller, y)
        t, y_new, h_next, _, _, steps, code, _ = step_function(s)(*args)
        y_new, slope, h = y_new.T, args[3].T, args[2]  # the kernel's columns as rows
        jac = controller.jacobian(args[0], y, slope) if integrator.needs_jacobian else None
        want = integrator.attempt(controller.rhs, args[0], y, h, slope, jac)
    ok = want.error <= 1.0
    assert torch.equal(code, ok.to(code.dtype))  # accepted (1) or rejected (0) alike
    assert torch.equal(steps, ok.to(steps.dtype))
    assert torch.equal(t, torch.where(ok, h, 0.0))
    if integrator.needs_jacobian:
        # ∂f/∂y by forward differences, δ = √ε max(|y|, 1) ≈ 1.5e-8: f's rounding (~1e-16
        # |f| cond(M), different in the kernel) enters J as ~1e-8 relative and the stages
        # through h J: agreement to ~1e-7 of the step's increment, not to rounding
        tol = 1e-7 * float((want.y - y).abs().max())
    else:
        # the stages' rounding (1e-16 relative, amplified ≤ 1e3 by M⁻¹) over a 0.2 ms step
        tol = 1e-12
    torch.testing.assert_close(y_new, torch.where(ok[:, None], want.y, y), rtol=0, atol=tol)
    # the error estimate is a sum of the stages' increments (~|Δy|) in units of the scale
    # atol + rtol |y|: their rounding, 1e-16 × cond(M) (≤ 1e3) of |Δy|, is ≤ 1e-13 |Δy| / scale
    # in those units (1e5 times more through the Rosenbrock methods' J, above), and the next
    # step h 0.9 error^(-1/p) moves by at most Δerror/error of itself
    scale = integrator.atol + integrator.rtol * torch.maximum(y.abs(), want.y.abs())
    units = ((want.y - y).abs() / scale).amax(-1)
    slack = (1e-8 if integrator.needs_jacobian else 1e-13) * units
    expected = integrator.resize(h, want.error)
    assert bool(((h_next - expected).abs() <= expected * slack / want.error).all())


#: Short runs: the kernel loop against the eager loop step by step (the full runs: benchmarks).
RUNS = [
    ("fig12a", ("control.t_final=0.4",)),  # dopri5 (FSAL), one run
    ("fig14a", ("control.t_final=0.3", "control.random_goals=3")),  # runs end at other steps
    (
        "fig14a",
        (
            "control.t_final=2",
            "control.goals=[[0.3,0.6],[0.5,0.3]]",
            "control.rest_velocity=0.5",
            "control.rest_delta=50",
        ),
    ),  # fmt: skip
    ("fig12b", ("control.t_final=0.2", "control.integrator.name=bosh3")),
    ("fig12c", ("control.t_final=0.05", "control.integrator.name=rk4")),
    ("iiwa14_control", ("control.t_final=0.03",)),  # rodas3: the Jacobian in the step
]


@pytest.mark.slow
@pytest.mark.parametrize(("name", "overrides"), RUNS)
def test_the_kernel_loop_takes_the_eager_loops_steps(name, overrides):
    cfg = load_config(CONFIGS / f"{name}.yaml", ControlConfig, overrides)
    eager, kernel = kernel_run(cfg, backend_kernel=False), kernel_run(cfg)
    nudged = kernel_run(cfg, backend_kernel=False, nudged=True)
    assert kernel.backend == "compiled" and eager.backend == "eager"
    assert kernel.status == eager.status
    assert torch.equal(kernel.steps, eager.steps)
    assert torch.equal(kernel.samples, eager.samples)
    if "control.rest_delta=50" in overrides:  # guards the case: one run ends first, at rest
        assert {s.value for s in kernel.status} & {"at_goal", "at_rest_elsewhere"}
        assert len(set(kernel.samples.tolist())) == 2
    for key in ("t", "theta", "dtheta", "q", "H", "dissipated"):
        # The kernel's arithmetic differs from the reference's by rounding only; an adaptive
        # step size amplifies rounding (each error estimate is a difference of stages), and
        # forward differences amplify it further (the Rosenbrock methods' J). The yardstick is
        # the reference's own response to rounding: its run with f one ulp larger. The kernel
        # stays within ten times that (and 1e-12 where both are exact: the fixed-step rk4).
        a, b, c = getattr(kernel, key), getattr(eager, key), getattr(nudged, key)
        own = float((b - c).abs().nan_to_num(0).max())
        torch.testing.assert_close(a, b, rtol=0, atol=10 * own + 1e-12, equal_nan=True, msg=key)


def test_the_kernel_keeps_float32():
    cfg, controller, theta0, q0 = closed_loop("fig14a")
    s = structure_of(controller, cfg.control.integrator.build())
    y = random_states(controller, theta0, q0).float()
    g = [x.float() for x in gains(controller, 1, y)]
    out = rhs(s, y.T, Gains(*g)).T
    assert out.dtype == torch.float32
    want = controller.rhs(None, y.double())
    # float32 arithmetic: ~1e-7 relative per operation, amplified by M⁻¹ (≤ 1e3)
    torch.testing.assert_close(out.double(), want, rtol=1e-3, atol=1e-3)
    assert control_key(s, torch.float32, "cpu").digest() != control_key(s, F64, "cpu").digest()


def test_other_structures_have_other_keys():
    keys = set()
    for name in ("fig12a", "fig12b", "fig12c", "fig14a", "fig14b", "iiwa14_control"):
        cfg, controller, _, _ = closed_loop(name)
        keys.add(
            control_key(
                structure_of(controller, cfg.control.integrator.build()), F64, "cpu"
            ).digest()
        )
    assert len(keys) == 6
    same = {
        control_key(structure_of(c, cfg.control.integrator.build()), F64, "cpu").digest()
        for cfg, c, _, _ in (closed_loop("fig14b"), closed_loop("fig14c"))
    }
    assert len(same) == 1  # 14(b) and 14(c) differ in their targets only: inputs, not structure


def test_a_trained_network_has_no_kernel():
    cfg, controller, _, _ = closed_loop("fig14a", ("control.kinematics=exact-network",))
    why = structure_of(controller, cfg.control.integrator.build())
    assert isinstance(why, str) and "exact kinematics" in why
    options = ControlOptions(t_final=0.01, backend="compiled")
    with pytest.raises(
        ArgumentError, match="backend compiled, but no kernel covers this closed loop"
    ):
        simulate_batch(
            controller, *closed_loop("fig14a")[2:], cfg.control.integrator.build(), options
        )
    auto = simulate_batch(
        controller,
        *closed_loop("fig14a")[2:],
        cfg.control.integrator.build(),
        ControlOptions(t_final=0.01),
    )
    assert auto.backend == "eager" and "no kernel" in auto.backend_note


def test_a_network_object_instead_of_its_kinematics_is_refused():
    cfg, controller, theta0, q0 = closed_loop("fig14a")
    network = controller.subsystems.kinematics.__self__
    wrong = Controller(
        controller.dynamics,
        dataclasses.replace(controller.subsystems, kinematics=network),
        controller.potential,
        controller.multiplier,
    )
    with pytest.raises(VanetError, match="pass its points_and_jacobian"):
        simulate_batch(
            wrong, theta0, q0, cfg.control.integrator.build(), ControlOptions(t_final=0.01)
        )


def test_the_options_check_their_values():
    with pytest.raises(ArgumentError) as err:
        ControlOptions(backend="fast")
    assert err.value.argument == "backend"
    with pytest.raises(ArgumentError) as err:
        ControlOptions(t_final=0.0)
    assert err.value.argument == "t_final"


def test_control_compile_is_refused_with_a_hint():
    with pytest.raises(
        ConfigError, match=r"control.compile: replaced by control.backend .* backend: compiled"
    ):
        load_config(CONFIGS / "fig12a.yaml", ControlConfig, ("control.compile=true",))
    with pytest.raises(ConfigError, match="control.backend: expected one of eager, compiled, auto"):
        load_config(CONFIGS / "fig12a.yaml", ControlConfig, ("control.backend=fast",))


@pytest.mark.parametrize("m", [1, 2, 3, 5, 7, 8])
def test_the_unrolled_solves_equal_torch(m):
    gen = torch.Generator().manual_seed(m)
    a = torch.randn(4, m, m, generator=gen, dtype=F64)
    spd = a @ a.mT + 0.1 * torch.eye(m, dtype=F64)  # symmetric positive definite, as M is
    b = torch.randn(4, m, generator=gen, dtype=F64)

    def last(x):  # the kernels' layout: the batch last
        return x.movedim(0, -1)

    # condition numbers here are below ~1e4: the solves agree to ~1e-12 relative
    torch.testing.assert_close(
        cholesky_solve(last(spd), last(b)),
        last(torch.linalg.solve(spd, b)),
        atol=1e-10,
        rtol=1e-10,
    )
    if m > 1:
        a[:, 0, 0] = 0.0  # a zero first pivot: only row exchanges solve this one
    got = (inverse(last(a)) * last(b)[None]).sum(1)
    torch.testing.assert_close(got, last(torch.linalg.solve(a, b)), atol=1e-10, rtol=1e-10)


def test_the_block_solve_equals_the_whole_rosenbrock_system():
    from vanet.kernels.control_step import BlockSolve

    cfg, controller, theta0, q0 = closed_loop("iiwa14_control")
    y = random_states(controller, theta0, q0)
    with torch.inference_mode():
        slope = controller.rhs(None, y)
        jac = jacobian_by_differences(controller.rhs, torch.zeros(1, dtype=F64), y, slope)
    m = controller.dynamics.n_joints
    assert torch.equal(jac[:, :m, :m], torch.zeros_like(jac[:, :m, :m]))  # J_PP = 0 exactly
    assert torch.equal(jac[:, :, -1], torch.zeros_like(jac[:, :, -1]))  # no rate reads D
    a = torch.tensor([1 / (0.5 * 0.01)], dtype=F64)
    r = torch.randn(1, y.shape[1], generator=torch.Generator().manual_seed(3), dtype=F64)
    g = torch.eye(y.shape[1], dtype=F64) * a[:, None, None] - jac
    # the same linear system solved by elimination in another order: cond(G) ~1e4 here
    got = BlockSolve(jac.movedim(0, -1), a, m).solve(r.T).T  # the kernels' columns
    torch.testing.assert_close(got, torch.linalg.solve(g, r), rtol=1e-10, atol=1e-12)


def test_auto_compiles_only_when_the_rest_of_the_run_repays_it(monkeypatch, own_cache):
    from vanet.control import control_backend as backend

    cfg, controller, theta0, q0 = closed_loop("fig14a")
    plan = Plan(ControlOptions(), controller, cfg.control.integrator.build(), theta0)
    assert plan.requested == "auto" and plan.kernel is None and plan.structure is not None
    compiled = []
    monkeypatch.setattr(plan, "compile", compiled.append)
    monkeypatch.setattr(plan, "expected_compile_seconds", lambda: 60.0)
    # before the probe's CPU time nothing is estimated
    assert not plan.worth_compiling(backend.PROBE_SECONDS / 2, 0.1, 29.9)
    # 2 s of CPU for 1 s of simulated time: 29 s ahead cost ~58 s eager, under 2 × 60 s
    assert not plan.worth_compiling(2.0, 1.0, 29.0)
    assert not compiled
    # 2 s for 0.1 s: ~600 s ahead, five times a compile
    assert plan.worth_compiling(2.0, 0.1, 29.9)
    assert len(compiled) == 1 and "auto: compiled after 2.0 s of CPU" in compiled[0]


def test_a_large_batch_keeps_only_its_sampled_rows(monkeypatch):
    from vanet.control import compiled_loop

    cfg = load_config(CONFIGS / "fig14a.yaml", ControlConfig, RUNS[1][1])
    whole = kernel_run(cfg)
    monkeypatch.setattr(compiled_loop, "KEEP_WHOLE", 1)  # every step gathers its sampled rows
    gathered = kernel_run(cfg)
    assert torch.equal(gathered.samples, whole.samples)
    for key in ("t", "theta", "H"):
        assert torch.equal(getattr(gathered, key).nan_to_num(), getattr(whole, key).nan_to_num())


def test_a_batch_stepped_in_slices_takes_the_steps_of_one_call(monkeypatch):
    from vanet.control import compiled_loop

    cfg = load_config(CONFIGS / "fig14a.yaml", ControlConfig, RUNS[1][1])  # three runs
    whole = kernel_run(cfg)
    monkeypatch.setattr(compiled_loop, "SLICE", 2)  # two calls a step: runs (0, 1) and (2)
    sliced = kernel_run(cfg)
    assert sliced.status == whole.status
    assert torch.equal(sliced.steps, whole.steps)
    assert torch.equal(sliced.samples, whole.samples)
    for key in ("t", "theta", "H"):
        # each run's arithmetic is its own; eager torch may order a reduction over the joints
        # differently at another batch size (rounding, 1e-16 relative, through ~50 steps)
        a, b = getattr(sliced, key), getattr(whole, key)
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-12, equal_nan=True)


def test_a_config_asking_for_a_kernel_that_does_not_exist_is_refused():
    from vanet.app.recipes.control_recipe import run_batch

    overrides = (
        "control.kinematics=exact-network",
        "control.backend=compiled",
        "control.t_final=0.01",
    )
    cfg = load_config(CONFIGS / "fig14a.yaml", ControlConfig, overrides)
    with pytest.raises(
        ConfigError, match=r"^fig14a: control.backend: compiled, but no kernel covers"
    ):
        run_batch(cfg)
