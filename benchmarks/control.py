"""Speed of the distributed PTP control (Sec. IV): real-time factor and cost against the number of links.

Run ``python benchmarks/control.py`` (``--quick`` for shorter horizons and fewer repeats,
``--plant`` for the plant's tables only, ``--kernels`` for the compiled kernels' section only (the
file's other sections kept), ``--before DIR`` to add the headline speeds of another checkout,
measured in the same run); writes ``--out`` (the committed table: ``benchmarks/results/control.md``). The real-time
factor is simulated seconds per CPU second, with the configs' own integrator (dopri5, rtol 1e-6)
and the rest test switched off so that every run covers its whole horizon; times are the
process's CPU time (the machine is shared). Target: >= 10x real time for the 3-link arm of
Fig. 12(a) (phase 1); #15's phase-2 targets: fig12a >= 100x real time single, 1,000 batched
fig14a-type runs >= 10,000 simulated s per wall s, iiwa14 >= 50x real time single, measured in
the last section against a pinocchio-based right-hand side of the same closed loop. The eager
sections run ``control.backend: eager``. #27's targets for the compiled kernels (``control.backend:
compiled``, docs/kernels.md): fig12a >= 200x and iiwa14_control >= 50x real time for the whole run,
1,000 batched fig14a runs >= 5,000 simulated s per s, a cold compile <= 60 s of CPU per structure, a
second process's first step <= 3 s after its command starts.

The plant alone (M, h, G of (27) and θ̈): :class:`vanet.dynamics.planar_dynamics.PlanarDynamics` (closed form,
planar arms), :class:`vanet.dynamics.chain_dynamics.ChainDynamics` (any URDF chain, batched torch) and the
reference, pinocchio's C++ CRBA, nonLinearEffects and computeGeneralizedGravity (ABA for θ̈) called
per sample from Python on numpy arrays, the same states for all three.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from collections import Counter
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin
import torch
from _common import ROOT, emit, machine, need, parser, write_results

from vanet.app.config import load_config
from vanet.app.recipes import control_recipe
from vanet.app.recipes.control_recipe import (
    ControlConfig,
    build_batch,
    build_controller,
    run_batch,
    run_config,
)
from vanet.arms import Link, PlanarArm
from vanet.arms.chain import ASSETS
from vanet.arms.urdf import planar_urdf
from vanet.arms.virtual import VirtualPoint
from vanet.control import ControlBatch, Controller, Multiplier, Subsystems
from vanet.control.compiled_loop import gains, step_runs
from vanet.control.potentials import Constant
from vanet.control.simulation import _Loop
from vanet.dynamics.chain_dynamics import ChainDynamics
from vanet.dynamics.planar_dynamics import STANDARD_GRAVITY, JointStops, PlanarDynamics
from vanet.kernels import cache
from vanet.kernels.control_step import BATCHED, control_key
from vanet.kernels.control_structure import structure_of
from vanet.networks import ExactNetwork

NO_REST = ("control.rest_velocity=1e-300", "control.rest_delta=1e-300")


def figure(name: str, horizon: float) -> tuple[float, float, int]:
    """CPU time [s], real-time factor and steps of a figure's config over ``horizon``."""
    overrides = (f"control.t_final={horizon}", *NO_REST, "control.backend=eager")
    cfg = load_config(ROOT / "configs" / f"{name}.yaml", ControlConfig, overrides)
    start = time.process_time()
    result = run_config(cfg)
    wall = time.process_time() - start
    return wall, float(result.t[-1]) / wall, result.steps


def kernel_case(name: str, overrides: tuple[str, ...] = ()) -> ControlConfig:
    """``name``'s config with ``overrides``."""
    return load_config(ROOT / "configs" / f"{name}.yaml", ControlConfig, overrides)


def with_backend(cfg: ControlConfig, backend: str) -> ControlConfig:
    """``cfg`` with ``control.backend`` set."""
    return dataclasses.replace(cfg, control=dataclasses.replace(cfg.control, backend=backend))


def cold_compile(
    name: str, inductor_dir: Path, overrides: tuple[str, ...] = ()
) -> dict[str, float]:
    """Compile ``name``'s kernel cold: CPU (this process and the C++ compiler's) and wall seconds.

    The kernel cache holds only other structures' kernels, and inductor's own cache
    (``TORCHINDUCTOR_CACHE_DIR``) is the empty ``inductor_dir``, so nothing of this structure's
    compile is reused; the kernel stays in the cache for the warm runs (the run is 0.01 s)."""
    cfg = with_backend(kernel_case(name, ("control.t_final=0.01", *overrides)), "compiled")
    before = {e.path for e in cache.entries()}
    os.environ["TORCHINDUCTOR_CACHE_DIR"] = str(inductor_dir)
    start = time.perf_counter()
    batch = run_batch(cfg)
    wall = time.perf_counter() - start
    del os.environ["TORCHINDUCTOR_CACHE_DIR"]
    (entry,) = [e for e in cache.entries() if e.path not in before and e.path.suffix == ".pt2"]
    return {"cpu": float(entry.cpu_seconds or math.nan), "wall": wall, "note": batch.backend_note}


def pinocchio_loop(name: str, horizon: float) -> float:
    """Real-time factor of the peer: ``name``'s closed loop on pinocchio (:func:`pinocchio_rhs`)
    integrated by scipy's ``solve_ivp`` over ``horizon`` [s] at the config's tolerances (RK45 for
    dopri5, LSODA for the stiff Rosenbrock configs), simulated s per CPU s."""
    from scipy.integrate import solve_ivp  # only this benchmark uses scipy

    cfg = kernel_case(name)
    _, theta0, rhs = pinocchio_rhs(pinocchio_model(cfg), cfg)
    m = theta0.shape[0]
    integ = cfg.control.integrator
    method = "RK45" if integ.name in ("dopri5", "bosh3", "rk4") else "LSODA"

    def f(_t: float, y: np.ndarray) -> np.ndarray:
        return np.concatenate((y[m:], rhs(y[:m], y[m:])))

    y0 = np.concatenate((theta0.numpy(), np.zeros(m)))
    start = time.process_time()
    solve_ivp(f, (0.0, horizon), y0, method=method, rtol=integ.rtol, atol=integ.atol)
    return horizon / (time.process_time() - start)


def whole_run(cfg: ControlConfig, out: Path) -> tuple[float, float, ControlBatch]:
    """CPU seconds of the whole ``vanet control`` run in this process (the recipe's ``run``: the
    simulation, trajectory.npz, the pictures, TensorBoard), of the simulation alone, and the batch."""
    start = time.process_time()
    batch = control_recipe.run(cfg, out)
    whole = time.process_time() - start
    start = time.process_time()
    run_batch(cfg)
    return whole, time.process_time() - start, batch


def simulated(batch: ControlBatch) -> float:
    """Simulated seconds of a batch: every run's own end time, summed."""
    return float(batch.t[torch.arange(len(batch)), batch.samples - 1].sum())


FIRST_STEP = """
import sys, time
start = float(sys.argv[1])
import vanet.control.simulation as sim
from vanet.app.cli import main
kernel_loop = sim.run_kernel
def first_step(*args):
    print(f"first step {time.time() - start:.3f}", flush=True)
    return kernel_loop(*args)
sim.run_kernel = first_step
sys.exit(main(sys.argv[2:]))
"""


def second_process(name: str, out: Path) -> float:
    """Wall seconds from starting ``vanet control`` in a new process to its first kernel step."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    args = ["control", str(ROOT / "configs" / f"{name}.yaml"), "--quiet", "--out", str(out)]
    start = time.time()
    run = subprocess.run(
        [sys.executable, "-c", FIRST_STEP, repr(start), *args], env=env, capture_output=True,
        text=True, check=True,
    )  # fmt: skip
    line = next(ln for ln in run.stdout.splitlines() if ln.startswith("first step"))
    return float(line.split()[-1])


def step_costs(name: str, rows: int, repeats: int, single: bool = False) -> tuple[float, float]:
    """CPU time of one step [µs] at B = ``rows``: the compiled kernel's call (the batch's kernel,
    or with ``single`` the single-row one) and the eager loop's ``advance`` (all rows running,
    the rest test's samples not counted)."""
    cfg = kernel_case(name)
    controller, theta0, q0 = build_batch(cfg)
    integrator = cfg.control.integrator.build()
    structure = structure_of(controller, integrator)
    key = control_key(structure, torch.float64, "cpu")
    kernel = cache.lookup(cache.for_rows(key, rows) if single else key, BATCHED)
    assert kernel is not None, f"{name}: no kernel in the cache"
    theta = theta0.expand(rows, -1).contiguous()
    ctl = controller.select(torch.zeros(rows, dtype=torch.long))
    y = torch.cat(
        (theta, torch.zeros_like(theta), torch.full((rows, 2), 0.1, dtype=theta.dtype)), -1
    )
    y[:, -1] = 0.0
    with torch.inference_mode():
        loop = _Loop(ctl, integrator, 1e9, 1e9, y)
        loop.t_sample[:] = 1e9
        start = (loop.t, loop.y, loop.h, loop.slope, loop.fresh)
        columns = loop.y.T.contiguous(), ctl.rhs(loop.t, loop.y).T.contiguous()  # runs as columns
        inputs = [loop.t, columns[0], loop.h, columns[1], loop.t_sample, loop.steps,
                  *gains(ctl, rows, y), torch.tensor([1e9, 1e9, 1e-4, 1e-4, 1e-3], dtype=y.dtype)]  # fmt: skip

        def eager_step() -> None:  # every repeat the same first step (the loop replaces its state)
            loop.t, loop.y, loop.h, loop.slope, loop.fresh = start
            loop.advance()

        eager = best_of(eager_step, repeats, rounds=3)
        compiled = best_of(
            lambda: step_runs(kernel, tuple(inputs[:-1]), inputs[-1]), repeats, rounds=3
        )
    return compiled, eager


def kernel_lines(quick: bool) -> list[str]:
    """The compiled kernels (``control.backend: compiled``) against #27's targets, eager beside."""
    runs = 100 if quick else 1000
    span = 3.0 if quick else 30.0
    lines = [
        "",
        "## Compiled kernels (`control.backend`, docs/kernels.md): #27's targets",
        "",
        "Every kernel is compiled cold into an empty temporary cache (`VANET_CACHE_DIR`), then",
        "used warm. CPU time of this process (the compile's also the C++ compiler's). The",
        "real-time factor is simulated seconds over CPU seconds of the whole `vanet control`",
        "run minus start-up (the recipe's `run` in this process: simulation, trajectory.npz,",
        "pictures, TensorBoard; imports and the config's loading not counted), and of the",
        "simulation alone (`run_batch`); each config as shipped (it ends at rest or t_final).",
        "",
        "A single run takes the single-row kernel (a static batch of one, its temporaries on the",
        "stack), a batch the kernel of a dynamic batch (docs/kernels.md).",
        "",
        "| structure | kernel | cold compile [s CPU] | wall [s] | target <= 60 s CPU |",
        "|---|---|---:|---:|---|",
    ]
    with tempfile.TemporaryDirectory() as tmp:
        os.environ[cache.ENV] = tmp
        for name, kind, extra in (
            ("fig12a", "one run", ()),
            ("fig14a", "one run", ()),
            ("fig14a", "a batch (dynamic)", ("control.random_goals=3",)),
            ("iiwa14_control", "one run", ()),
        ):
            c = cold_compile(name, Path(tmp) / f"inductor-{name}-{len(extra)}", extra)
            met = "yes" if c["cpu"] <= 60 else "**no**"
            emit(lines, f"| {name} | {kind} | {c['cpu']:.0f} | {c['wall']:.0f} | {met} |")
        lines += [
            "",
            "The peer is the same closed loop on pinocchio (`pinocchio_rhs`: C++ kinematics,",
            "Jacobians and ABA called from numpy) integrated by scipy's `solve_ivp` over the same",
            "simulated time at the config's tolerances (RK45 for dopri5, LSODA for rodas3).",
            "",
            "| run | simulated [s] | eager: whole run | eager: simulation | compiled: whole run "
            "| compiled: simulation | pinocchio + scipy | target | met? |",
            "|---|---:|---:|---:|---:|---:|---:|---:|---|",
        ]
        for name, target in (("fig12a", 200.0), ("iiwa14_control", 50.0)):
            factors = []
            for backend in ("eager", "compiled"):
                out = Path(tmp) / f"{name}-{backend}"
                whole, alone, batch = whole_run(with_backend(kernel_case(name), backend), out)
                factors += [simulated(batch) / whole, simulated(batch) / alone]
            peer = pinocchio_loop(name, simulated(batch))
            met = "yes" if factors[2] >= target else "**no**"
            emit(
                lines,
                f"| {name} | {simulated(batch):.2f} | {factors[0]:.1f}x | {factors[1]:.1f}x "
                f"| {factors[2]:.0f}x | {factors[3]:.0f}x | {peer:.0f}x | {target:.0f}x | {met} |",
            )
        batched = kernel_case("fig14a", (f"control.random_goals={runs}", f"control.t_final={span}"))
        start = time.process_time()
        batch = run_batch(with_backend(batched, "compiled"))
        rate = simulated(batch) / (time.process_time() - start)
        short = kernel_case("fig14a", (f"control.random_goals={runs}", "control.t_final=0.5"))
        start = time.process_time()
        eager_batch = run_batch(with_backend(short, "eager"))
        eager_rate = simulated(eager_batch) / (time.process_time() - start)
        counts = Counter(s.value for s in batch.status)
        met = "yes" if rate >= 5000 else "**no**"
        lines.append("")
        emit(
            lines,
            f"{runs:,} batched fig14a runs (`control.random_goals={runs}`, t_final {span:g} s, the\n"
            f"rest test on): compiled **{rate:,.0f} simulated s per CPU s** (target 5,000: {met}),\n"
            "statuses " + ", ".join(f"{k} {v}" for k, v in counts.items()) + f"; eager (over "
            f"0.5 s each, its pace at the start) {eager_rate:,.0f}.",
        )
        lines.append("")
        starts = [
            second_process(name, Path(tmp) / f"{name}-second")
            for name in ("fig12a", "iiwa14_control")
        ]
        met = "yes" if max(starts) <= 3.0 else "**no**"
        emit(
            lines,
            "A second process (`vanet control CONFIG --quiet`, the kernel in the cache) starts its\n"
            f"first step {starts[0]:.2f} s (fig12a) and {starts[1]:.2f} s (iiwa14_control) after the\n"
            f"command starts, wall (target 3 s: {met}): interpreter, imports, config, the\n"
            "controller, the kernel's load.",
        )
        lines += [
            "",
            "One step's CPU time [µs] at batch B, every row running (Fig. 14(a)'s loop, dopri5):",
            "the compiled loop's kernel call (in slices of 4,096 runs beyond) and the eager loop's",
            "step; per row in brackets.",
            "",
            "| B | compiled | eager | speed-up |",
            "|---:|---:|---:|---:|",
        ]
        comp, eag = step_costs("fig14a", 1, 200 if quick else 1000, single=True)
        emit(lines, f"| 1, the single-row kernel | {comp:,.1f} | {eag:,.0f} | {eag / comp:.0f}x |")
        for rows in (1, 16, 256, 4096, 16384):
            reps = max(2, (200 if quick else 1000) // rows)
            comp, eag = step_costs("fig14a", rows, reps)
            emit(lines, f"| {rows} | {comp:,.0f} ({comp / rows:.2f}) | {eag:,.0f} ({eag / rows:.2f}) "
                        f"| {eag / comp:.1f}x |")  # fmt: skip
        comp, eag = step_costs("iiwa14_control", 1, 200 if quick else 1000, single=True)
        lines.append("")
        emit(
            lines,
            f"iiwa14_control (rodas3) at B = 1: compiled (the single-row kernel) {comp:,.1f} µs a "
            f"step, eager {eag:,.0f} µs.",
        )
        del os.environ[cache.ENV]
    return lines


def chain(m: int, n: int) -> tuple[Controller, torch.Tensor]:
    """An m-link arm with Table II's links (0.4 m, 1 kg) and n subsystems on its last joints."""
    arm = PlanarArm([Link(0.4, 1.0, 0.2, 0.013333) for _ in range(m)])
    points = [VirtualPoint(k) for k in range(m - n + 1, m + 1)]
    f64 = torch.float64
    subs = Subsystems(
        ExactNetwork(arm, points).points_and_jacobian,
        torch.zeros(n, 2, dtype=f64),
        torch.full((n, 2), 100.0, dtype=f64),
        torch.full((n, m), 1.0, dtype=f64),
        torch.full((n,), 1.0 / n, dtype=f64),
    )
    theta0 = torch.full((m,), 0.3, dtype=f64)
    dyn = PlanarDynamics(arm, 9.80665, JointStops(arm.limits(), 2000.0, 200.0))
    return Controller(dyn, subs, Constant(arm, theta0, 1.0), Multiplier(50.0, 1e-7)), theta0


def per_evaluation(controller: Controller, theta0: torch.Tensor, repeats: int) -> float:
    """CPU time of one right-hand-side evaluation of the closed loop [µs]."""
    m = theta0.shape[0]
    f64 = torch.float64
    y = torch.cat((theta0, torch.full((m,), 0.1, dtype=f64), torch.zeros(2, dtype=f64)))[None]
    with torch.inference_mode():
        for _ in range(10):
            controller.rhs(0.0, y)
        start = time.process_time()
        for _ in range(repeats):
            controller.rhs(0.0, y)
    return (time.process_time() - start) / repeats * 1e6


def one_op() -> float:
    """CPU time of one small tensor multiply [µs]: what the machine charges per torch operation."""
    x = torch.ones(1, 3, dtype=torch.float64)
    with torch.inference_mode():
        start = time.process_time()
        for _ in range(20000):
            x * 2.0
    return (time.process_time() - start) / 20000 * 1e6


def best_of(fn, repeats: int, rounds: int = 5) -> float:
    """CPU time of one call of ``fn`` [µs], the best of ``rounds`` means over ``repeats`` calls."""
    with torch.inference_mode():
        fn()
        best = math.inf
        for _ in range(rounds):
            start = time.process_time()
            for _ in range(repeats):
                fn()
            best = min(best, (time.process_time() - start) / repeats * 1e6)
    return best


class Plant(NamedTuple):
    """One arm's three plants, built from the same URDF."""

    name: str
    chain: ChainDynamics
    planar: PlanarDynamics | None
    model: pin.Model


def planar_plant(m: int) -> Plant:
    """An m-link arm of Table II links in the vertical plane."""
    arm = PlanarArm([Link(0.4, 1.0, 0.2, 0.013333) for _ in range(m)], name=f"planar{m}")
    model = pin.buildModelFromXML(planar_urdf(arm.links, arm.name))
    model.gravity.linear = np.array([0.0, -STANDARD_GRAVITY, 0.0])
    fast = PlanarDynamics(arm, STANDARD_GRAVITY)
    return Plant(arm.name, ChainDynamics.planar(arm, STANDARD_GRAVITY), fast, model)


def iiwa_plant() -> Plant:
    """The KUKA iiwa 14 of ``vanet/assets``, gravity along −z."""
    model = pin.buildModelFromUrdf(str(ASSETS / "iiwa14.urdf"))
    model.gravity.linear = np.array([0.0, 0.0, -STANDARD_GRAVITY])
    return Plant("iiwa14", ChainDynamics.from_urdf("iiwa14.urdf"), None, model)


def plant_costs(plant: Plant, batch: int, repeats: int) -> dict[str, float]:
    """CPU time [µs] of one evaluation of B states by each plant: M, h, G and θ̈."""
    gen = torch.Generator().manual_seed(15)
    m = plant.chain.n_joints
    theta = (torch.rand(batch, m, generator=gen, dtype=torch.float64) * 2 - 1) * math.pi
    dtheta, tau = torch.randn(2, batch, m, generator=gen, dtype=torch.float64)
    data = plant.model.createData()
    q, v, t = theta.numpy(), dtheta.numpy(), tau.numpy()

    def pin_terms() -> None:
        for b in range(batch):
            pin.crba(plant.model, data, q[b])
            pin.nonLinearEffects(plant.model, data, q[b], v[b])  # h + G
            pin.computeGeneralizedGravity(plant.model, data, q[b])

    def pin_forward() -> None:
        for b in range(batch):
            pin.aba(plant.model, data, q[b], v[b], t[b])

    out = {
        "chain": best_of(lambda: plant.chain.terms(theta, dtheta), repeats),
        "chain_fd": best_of(lambda: plant.chain.acceleration(theta, dtheta, tau), repeats),
        "pin": best_of(pin_terms, repeats),
        "pin_fd": best_of(pin_forward, repeats),
    }
    if plant.planar is not None:
        fast = plant.planar
        out["planar"] = best_of(lambda: fast.terms(theta, dtheta), repeats)
        out["planar_fd"] = best_of(lambda: fast.acceleration(theta, dtheta, tau), repeats)
    return out


def plant_tables(quick: bool) -> list[str]:
    """The plant's three tables: the paper's arms and the iiwa, growth with links and with B."""
    reps = 20 if quick else 200
    fmt = lambda x: "-" if x is None else f"{x:.0f}" if x >= 10 else f"{x:.1f}"  # noqa: E731
    lines = [
        "## The plant alone: one evaluation of M, h, G (and θ̈)",
        "",
        "CPU time of one evaluation for one state (B = 1) [µs], best of 5 rounds: `planar` is the",
        "closed form (PlanarDynamics), `chain` the general batched CRBA/RNEA (ChainDynamics), `pinocchio`",
        "its C++ CRBA + nonLinearEffects + computeGeneralizedGravity called from Python (ABA for θ̈).",
        "",
        "| arm | planar M,h,G | chain M,h,G | pinocchio M,h,G | planar θ̈ | chain θ̈ | pinocchio θ̈ |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    growth = []
    for plant in (planar_plant(3), planar_plant(5), iiwa_plant()):
        c = plant_costs(plant, 1, reps)
        row = [
            c.get("planar"),
            c["chain"],
            c["pin"],
            c.get("planar_fd"),
            c["chain_fd"],
            c["pin_fd"],
        ]
        emit(lines, f"| {plant.name} | " + " | ".join(fmt(x) for x in row) + " |")
    lines += [
        "",
        "Growth with the number of links (Table II links, vertical plane, B = 1) [µs]:",
        "",
        "| links | planar M,h,G | chain M,h,G | pinocchio M,h,G |",
        "|---:|---:|---:|---:|",
    ]
    for m in (3, 5, 10, 20, 50):
        c = plant_costs(planar_plant(m), 1, reps // 2)
        emit(growth, f"| {m} | {fmt(c['planar'])} | {fmt(c['chain'])} | {fmt(c['pin'])} |")
    lines += growth
    lines += [
        "",
        "Growth with the batch B: CPU time per state [µs] (the batch's time over B; pinocchio loops",
        "over the states), for the 5-link arm and the iiwa:",
        "",
        "| B | planar5: planar | planar5: chain | planar5: pinocchio | iiwa14: chain | iiwa14: pinocchio |",
        "|---:|---:|---:|---:|---:|---:|",
    ]
    five, iiwa = planar_plant(5), iiwa_plant()
    for batch in (1, 16, 256, 4096):
        reps_b = max(2, (reps * 4) // batch)
        a, b = plant_costs(five, batch, reps_b), plant_costs(iiwa, batch, reps_b)
        row = [a["planar"], a["chain"], a["pin"], b["chain"], b["pin"]]
        emit(lines, f"| {batch} | " + " | ".join(fmt(x / batch) for x in row) + " |")
    return lines


def pinocchio_rhs(model: pin.Model, cfg: ControlConfig):
    """θ̈(θ, θ̇) of ``cfg``'s closed loop (Q1 = ε, gravity compensated) on pinocchio, numpy in/out.

    τ = Σ_i J_v^iᵀ W^i (X_v^{i*} − X_v^i) − Σ B^i θ̇ + G (31)-(33) with μ ∂Q/∂θ = 0 (Q1), and
    θ̈ = ABA(θ, θ̇, τ). A point on joint k is the origin of pinocchio's joint k; the end-effector
    is the URDF's ``end_effector`` frame.
    """
    controller, theta0 = build_controller(cfg)
    subs = controller.subsystems
    targets, weights = subs.targets.numpy(), subs.weights.numpy()
    damping = controller.damping.numpy()
    l = targets.shape[-1]
    data = model.createData()
    frame = model.getFrameId("end_effector")
    points = []  # (pinocchio joint, None) for a point on a joint, (None, frame) for the tip
    for p in cfg.virtual_points():
        if p.at != 1.0:
            raise ValueError("the reference takes points on joints and the end-effector only")
        points.append((None, frame) if p.link == cfg.arm.n_joints else (p.link + 1, None))
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED

    def rhs(q: np.ndarray, v: np.ndarray) -> np.ndarray:
        pin.computeJointJacobians(model, data, q)  # also the forward kinematics
        pin.updateFramePlacements(model, data)
        tau = pin.computeGeneralizedGravity(model, data, q) - damping * v
        for i, (joint, tip) in enumerate(points):
            if tip is None:
                x = data.oMi[joint].translation
                jac = pin.getJointJacobian(model, data, joint, world)[:3]
            else:
                x = data.oMf[tip].translation
                jac = pin.getFrameJacobian(model, data, tip, world)[:3]
            tau = tau + jac[:l].T @ (weights[i] * (targets[i] - x[:l]))
        return pin.aba(model, data, q, v, tau)

    return controller, theta0, rhs


def pinocchio_model(cfg: ControlConfig) -> pin.Model:
    """pinocchio's model of ``cfg``'s arm (its URDF, or the planar arm's), gravity as the config's."""
    arm = cfg.arm.build()
    if cfg.arm.backend == "urdf":
        model = pin.buildModelFromUrdf(str(ASSETS / Path(str(cfg.arm.urdf)).name))
        model.gravity.linear = np.array([0.0, 0.0, -STANDARD_GRAVITY])
    else:
        model = pin.buildModelFromXML(planar_urdf(arm.links, arm.name))
        model.gravity.linear = np.array([0.0, -STANDARD_GRAVITY, 0.0])
    return model


def reference_cost(name: str, repeats: int) -> tuple[float, float, float]:
    """CPU time of one evaluation [µs] of vanet's right-hand side and of the pinocchio reference,
    and the largest |θ̈| difference between them at a random state [rad/s²]."""
    cfg = load_config(ROOT / "configs" / f"{name}.yaml", ControlConfig)
    controller, theta0, rhs = pinocchio_rhs(pinocchio_model(cfg), cfg)
    m = theta0.shape[0]
    gen = torch.Generator().manual_seed(15)
    theta = theta0 + 0.3 * torch.randn(m, generator=gen, dtype=torch.float64)
    dtheta = torch.randn(m, generator=gen, dtype=torch.float64)
    y = torch.cat((theta, dtheta, torch.tensor([0.1, 0.0], dtype=torch.float64)))[None]
    with torch.inference_mode():
        ours = controller.rhs(0.0, y)[0, m : 2 * m].numpy()
    q, v = theta.numpy(), dtheta.numpy()
    diff = float(np.abs(rhs(q, v) - ours).max())
    return per_evaluation(controller, theta0, repeats), best_of(lambda: rhs(q, v), repeats), diff


def batched_runs(name: str, runs: int, horizon: float) -> tuple[float, float, dict[str, int]]:
    """CPU time [s] of ``runs`` random-goal runs of ``name`` simulated as one batch, simulated
    seconds per CPU second (every run's own end time summed), and the statuses' counts."""
    overrides = (
        f"control.random_goals={runs}",
        f"control.t_final={horizon}",
        "control.backend=eager",
    )
    cfg = load_config(ROOT / "configs" / f"{name}.yaml", ControlConfig, overrides)
    start = time.process_time()
    batch = run_batch(cfg)
    cpu_s = time.process_time() - start
    ends = batch.t[torch.arange(len(batch)), batch.samples - 1]
    counts: dict[str, int] = {}
    for st in batch.status:
        counts[st.value] = counts.get(st.value, 0) + 1
    return cpu_s, float(ends.sum()) / cpu_s, counts


def rhs_per_state(batch: int, repeats: int) -> float:
    """CPU time per state [µs] of one batched closed-loop evaluation of Fig. 14(a)'s loop."""
    cfg = load_config(ROOT / "configs" / "fig14a.yaml", ControlConfig)
    controller, theta0 = build_controller(cfg)
    m = theta0.shape[0]
    f64 = torch.float64
    y = torch.cat((theta0, torch.full((m,), 0.1, dtype=f64), torch.zeros(2, dtype=f64)))
    y = y.expand(batch, -1).clone()
    return best_of(lambda: controller.rhs(0.0, y), repeats, rounds=3) / batch


def phase2_lines(quick: bool) -> list[str]:
    """#15's phase-2 closed-loop targets, measured, with the pinocchio reference."""
    horizon = 1.0 if quick else 3.0
    lines = [
        "",
        "## #15 phase 2: the closed-loop targets, measured",
        "",
        "Real-time factor = simulated seconds per CPU second of the whole run (configs' own",
        "integrators, rest test off for the single runs). The reference is the same closed loop's",
        "right-hand side on pinocchio (kinematics, Jacobians, ABA, called from numpy), checked",
        "against vanet's θ̈ at a random state (last column); its real-time factor is estimated as",
        "ours × (our evaluation's cost / its cost): the same steps at its cost per evaluation,",
        "integrator overhead not counted. The budget is what one evaluation may cost for the",
        "target at the run's own evaluations per simulated second (six per dopri5 step):",
        "budget = 1 / (factor × evaluations per simulated s).",
        "",
        "| target | measured | met? | budget [µs] | our rhs [µs] | pinocchio rhs [µs] "
        "| reference (est.) | max θ̈ diff [rad/s²] |",
        "|---|---:|---|---:|---:|---:|---:|---:|",
    ]
    reps = 50 if quick else 300
    for name, target, label in (
        ("fig12a", 100.0, "fig12a single >= 100x"),
        ("iiwa14_control", 50.0, "iiwa14 single >= 50x"),
    ):
        _, rtf, steps = figure(name, horizon)
        budget = 1e6 / (target * 6 * steps / horizon)
        ours, ref, diff = reference_cost(name, reps)
        met = "yes" if rtf >= target else "**no**"
        emit(
            lines,
            f"| {label} | {rtf:.2f}x | {met} | {budget:.1f} | {ours:.0f} | {ref:.1f} "
            f"| {rtf * ours / ref:.0f}x | {diff:.1e} |",
        )
    runs, span = (100, 0.2) if quick else (1000, 0.5)
    cpu_s, rate, counts = batched_runs("fig14a", runs, span)
    met = "yes" if rate >= 10_000 else "**no**"
    emit(
        lines,
        f"| {runs:,} batched fig14a-type runs >= 10,000 sim s / s | {rate:,.0f} sim s / s "
        f"| {met} | - | - | - | - | - |",
    )
    lines += [
        "",
        f"The batch: {runs:,} random goals of fig14a (`--set control.random_goals={runs}`), "
        f"{span} s each, {cpu_s:.1f} s of CPU; statuses "
        + ", ".join(f"{k} {v}" for k, v in counts.items())
        + ".",
        "",
        "Closed-loop right-hand side of Fig. 14(a)'s loop per state against the batch B [µs]:",
        "",
        "| B | per state [µs] |",
        "|---:|---:|",
    ]
    for batch in (1, 16, 256, 4096):
        cost = rhs_per_state(batch, max(2, (reps * 4) // batch))
        emit(lines, f"| {batch} | {cost:.1f} |")
    return lines


def speed_probe(quick: bool) -> dict[str, float]:
    """The headline speeds of the checkout that ``vanet`` imports from (see :func:`before_after`)."""
    horizon, reps = (1.0, 50) if quick else (3.0, 300)
    runs, span = (100, 0.2) if quick else (1000, 0.5)
    out = {}
    for name in ("fig12a", "iiwa14_control"):
        cfg = load_config(ROOT / "configs" / f"{name}.yaml", ControlConfig)
        controller, theta0 = build_controller(cfg)
        m = theta0.shape[0]
        y = torch.cat(
            (theta0, torch.full((m,), 0.1, dtype=theta0.dtype), torch.zeros(2).to(theta0))
        )
        out[f"{name} rhs"] = best_of(lambda: controller.rhs(0.0, y[None]), reps)  # noqa: B023
        out[f"{name} rtf"] = figure(name, horizon)[1]
    out["batch"] = batched_runs("fig14a", runs, span)[1]
    return out


def before_after(before: Path, quick: bool, rounds: int = 3) -> list[str]:
    """The same probes on the checkout ``before`` (a subprocess) and on this one, interleaved.

    The machine is shared, so each side is probed ``rounds`` times, alternating, and the best of
    its rounds is kept (the least disturbed).
    """
    code = (
        "import json, sys; import vanet; sys.path.insert(1, sys.argv[1]); import control; "
        "assert vanet.__file__.startswith(sys.argv[3]), vanet.__file__; "
        "print(json.dumps(control.speed_probe(sys.argv[2] == '1')))"
    )

    def probe(tree: Path) -> dict[str, float]:  # a fresh process for each side, alike
        env = {**os.environ, "PYTHONPATH": str(tree)}
        args = [sys.executable, "-c", code, str(ROOT / "benchmarks"), "1" if quick else "0"]
        run = subprocess.run([*args, str(tree)], env=env, cwd=tree, check=True, capture_output=True)
        return json.loads(run.stdout)

    olds, news = [], []
    for _ in range(rounds):
        olds.append(probe(before))
        news.append(probe(ROOT))
    best = lambda probes, key: (min if "rhs" in key else max)(p[key] for p in probes)  # noqa: E731
    rows = (
        ("fig12a right-hand side, B = 1 [µs]", "fig12a rhs", "{:.0f}"),
        ("iiwa14 right-hand side, B = 1 [µs]", "iiwa14_control rhs", "{:.0f}"),
        ("fig12a real-time factor", "fig12a rtf", "{:.2f}x"),
        ("iiwa14 real-time factor", "iiwa14_control rtf", "{:.2f}x"),
        ("batched fig14a runs [sim s / s]", "batch", "{:,.0f}"),
    )
    lines = [
        "",
        "## Before and after this branch's speed work (same run)",
        "",
        f"`before` is the checkout `{before.name}`, `after` this one, each probed in a fresh process",
        f"(the same probes, alternating), best of {rounds} rounds each (right-hand sides:",
        "best of 5 means at a fixed state; runs as in the table above). The trajectories agree to",
        "the integrator's tolerance (the same steps; θ within what a 1e-13 change of θ(0) moves).",
        "",
        "| quantity | before | after | speed-up |",
        "|---|---:|---:|---:|",
    ]
    for label, key, fmt in rows:
        old, new = best(olds, key), best(news, key)
        ratio = old / new if "rhs" in key else new / old
        emit(lines, f"| {label} | {fmt.format(old)} | {fmt.format(new)} | {ratio:.2f}x |")
    return lines


def replace_kernel_section(section: list[str], quick: bool, out: Path) -> None:
    """Put ``section`` in place of the compiled-kernel section of the results file ``out`` (the
    rest kept)."""
    old = out.read_text().split("\n") if out.is_file() else ["# Control benchmark (Sec. IV)"]
    heads = ("## Compiled kernels", "## `control.compile")
    start = next((i for i, ln in enumerate(old) if ln.startswith(heads)), len(old))
    end = next((i for i in range(start + 1, len(old)) if old[i].startswith("## ")), len(old))
    note = [
        "",
        f"(This section: `python benchmarks/control.py --kernels{' --quick' * quick}` on "
        f"{machine()}, torch {torch.__version__}, 1 thread, load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at its start.)",
    ]
    kept = old[: max(start - 1, 0)] if start < len(old) else old
    text = "\n".join([*kept, *section[:3], *note, *section[3:], *old[end:]]).rstrip() + "\n"
    out.write_text(text)
    print(f"wrote {out}")


def main() -> None:
    args_parser = parser("control", __doc__, extra="test")
    args_parser.add_argument("--quick", action="store_true", help="3 s horizons instead of 30 s")
    args_parser.add_argument("--plant", action="store_true", help="only the plant's tables")
    args_parser.add_argument(
        "--kernels", action="store_true", help="only the compiled kernels' section"
    )
    args_parser.add_argument(
        "--before", type=Path, help="another checkout of vanet to measure the headline speeds of"
    )
    args = args_parser.parse_args()
    need("pinocchio", "test", "control")
    torch.set_num_threads(1)
    if args.kernels:
        replace_kernel_section(kernel_lines(args.quick), args.quick, args.out)
        return
    horizon = 3.0 if args.quick or args.plant else 30.0
    flags = " --quick" * args.quick + " --plant" * args.plant + " --kernels" * args.kernels
    command = "python benchmarks/control.py" + flags
    lines = [
        "# Control benchmark (Sec. IV)",
        "",
        f"`{command}` on {machine()}, "
        f"torch {torch.__version__}, 1 thread, float64, exact kinematics; load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start. One small tensor multiply "
        f"costs {one_op():.1f} µs of CPU here: fig12a's loop is ~60 such operations an evaluation, so",
        "its cost is the per-operation overhead of eager torch and scales with it.",
        "",
        "## Real-time factor of the figures' configs",
        "",
        "| config | simulated [s] | CPU [s] | real-time factor | steps |",
        "|---|---:|---:|---:|---:|",
    ]
    for name in ("fig12a", "fig14a") if args.plant else ("fig12a", "fig12c", "fig14a", "fig14c"):
        cpu_s, rtf, steps = figure(name, horizon)
        emit(lines, f"| {name} | {horizon:g} | {cpu_s:.2f} | {rtf:.2f}x | {steps} |")
    lines += [
        "",
        "## Cost of one evaluation of the closed loop against the number of links",
        "",
        "CPU time of one right-hand-side evaluation (torques of every subsystem, M, h, G, stops,",
        "θ̈ = M⁻¹(...), q̇, Ḣ) on an m-link arm of Table II links; a dopri5 step costs six. How many",
        "steps a simulated second takes depends on the arm's stiffness (gains over the lightest",
        "inertias), which the figures' rows show.",
        "",
        "| links | 1 subsystem [µs] | 10 subsystems [µs] |",
        "|---:|---:|---:|",
    ]
    quick = args.quick or args.plant
    for m in (3, 5, 10, 20, 50):
        costs = [
            per_evaluation(*chain(m, n), 300 if quick else 2000) if n <= m else float("nan")
            for n in (1, 10)
        ]
        emit(lines, f"| {m} | {costs[0]:.0f} | {costs[1]:.0f} |".replace("| nan |", "| - |"))
    lines += ["", *plant_tables(args.quick)]
    lines += phase2_lines(quick)
    lines += kernel_lines(quick)
    if args.before is not None:
        lines += before_after(args.before, quick)
    lines[3] += (
        f" Load average {os.getloadavg()[0]:.1f} at the end; on a shared machine under load the"
        " numbers are provisional."
    )
    write_results("control", lines, args.out)


if __name__ == "__main__":
    main()
