"""Speed of the distributed PTP control (Sec. IV): real-time factor and cost against the number of links.

Run ``python benchmarks/control.py`` (``--quick`` for shorter horizons); writes
``benchmarks/results/control.md``. The real-time factor is simulated seconds per CPU second, with
the configs' own integrator (dopri5, rtol 1e-6) and the rest test switched off so that every run
covers its whole horizon; times are the process's CPU time (the machine is shared). Target: >= 10x
real time for the 3-link arm of Fig. 12(a).
"""

from __future__ import annotations

import argparse
import os
import time

import torch
from _common import ROOT, emit, machine, write_results

from vanet.arms import Link, PlanarArm
from vanet.config import load_config
from vanet.control import Controller, Multiplier, Subsystems
from vanet.dynamics import JointStops, PlanarDynamics
from vanet.networks import ExactNetwork
from vanet.potentials import Constant
from vanet.runs.control import ControlConfig, run_config
from vanet.virtual import VirtualPoint

NO_REST = ("control.rest_velocity=1e-300", "control.rest_delta=1e-300")


def figure(name: str, horizon: float) -> tuple[float, float, int]:
    """CPU time [s], real-time factor and steps of a figure's config over ``horizon``."""
    overrides = (f"control.t_final={horizon}", *NO_REST)
    cfg = load_config(ROOT / "configs" / f"{name}.yaml", ControlConfig, overrides)
    start = time.process_time()
    result = run_config(cfg)
    wall = time.process_time() - start
    return wall, float(result.t[-1]) / wall, result.steps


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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 s horizons instead of 30 s")
    args = parser.parse_args()
    torch.set_num_threads(1)
    horizon = 3.0 if args.quick else 30.0
    lines = [
        "# Control benchmark (Sec. IV)",
        "",
        f"`python benchmarks/control.py{' --quick' if args.quick else ''}` on {machine()}, "
        f"torch {torch.__version__}, 1 thread, float64, exact kinematics; load average "
        f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores at the start. One small tensor multiply "
        f"costs {one_op():.1f} µs of CPU here: the loop is ~140 such operations an evaluation, so its",
        "cost is the per-operation overhead of eager torch and scales with it.",
        "",
        "## Real-time factor of the figures' configs",
        "",
        "| config | simulated [s] | CPU [s] | real-time factor | steps |",
        "|---|---:|---:|---:|---:|",
    ]
    for name in ("fig12a", "fig12c", "fig14a", "fig14c"):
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
    for m in (3, 5, 10, 20, 50):
        costs = [
            per_evaluation(*chain(m, n), 300 if args.quick else 2000) if n <= m else float("nan")
            for n in (1, 10)
        ]
        emit(lines, f"| {m} | {costs[0]:.0f} | {costs[1]:.0f} |".replace("| nan |", "| - |"))
    write_results("control", lines)


if __name__ == "__main__":
    main()
