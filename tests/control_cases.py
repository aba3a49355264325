"""The control kernels' shared cases: closed loops of the shipped configs, random states, runs.

Used by tests/test_control_kernels.py (the kernels run eagerly) and tests/test_control_compiled.py
(compiled).
"""

from __future__ import annotations

import dataclasses

import torch
from conftest import CONFIGS

from vanet.app.config import load_config
from vanet.app.recipes.control_recipe import ControlConfig, build_batch
from vanet.control import Controller
from vanet.control.compiled_loop import gains
from vanet.control.control_backend import Plan
from vanet.control.simulation import _simulate
from vanet.kernels.control_step import step_function
from vanet.kernels.control_structure import structure_of

F64 = torch.float64


def closed_loop(
    name: str, overrides=()
) -> tuple[ControlConfig, Controller, torch.Tensor, torch.Tensor]:
    cfg = load_config(CONFIGS / f"{name}.yaml", ControlConfig, overrides)
    controller, theta0, q0 = build_batch(cfg)
    return cfg, controller, theta0, q0


def random_states(
    controller, theta0, q0, seed: int = 0, speed: float = 1.0, spread: float = 0.3
) -> torch.Tensor:
    """States ``spread`` [rad] around θ(0) with velocities of order ``speed`` [rad/s], one per run."""
    gen = torch.Generator().manual_seed(seed)
    b, m = theta0.shape
    theta = theta0 + spread * torch.randn(b, m, generator=gen, dtype=F64)
    dtheta = speed * torch.randn(b, m, generator=gen, dtype=F64)
    return torch.cat((theta, dtheta, q0[:, None], torch.zeros(b, 1, dtype=F64)), -1)


def attempt_inputs(cfg, controller, y):
    """The kernel's inputs for one attempt from the states ``y`` (B, d) (no sample due), as columns."""
    b = y.shape[0]
    c = cfg.control
    settings = torch.tensor(
        [c.t_final, c.record_dt, c.rest_velocity, c.rest_delta, 1e-3], dtype=F64
    )
    slope = controller.rhs(None, y)
    h = torch.full((b,), 2e-4, dtype=F64)
    far = torch.full((b,), 1e9, dtype=F64)
    return (torch.zeros(b, dtype=F64), y.T.contiguous(), h, slope.T.contiguous(), far,
            torch.zeros(b, dtype=torch.long), *gains(controller, b, y), settings)  # fmt: skip


class Nudged(Controller):
    """The reference closed loop with every rate one ulp larger: f (1 + 2⁻⁵²)."""

    def rhs(self, t, y):
        return super().rhs(t, y) * (1 + 2.0**-52)

    def select(self, rows):
        c = super().select(rows)
        return Nudged(c.dynamics, c.subsystems, c.potential, c.multiplier)


def kernel_run(cfg: ControlConfig, backend_kernel=True, nudged=False):
    """A run through the kernel loop (its step function run eagerly), or through the eager loop."""
    controller, theta0, q0 = build_batch(cfg)
    if nudged:
        controller = Nudged(
            controller.dynamics, controller.subsystems, controller.potential, controller.multiplier
        )
    integrator = cfg.control.integrator.build()
    options = dataclasses.replace(cfg.control.options(), backend="eager")
    plan = Plan(options, controller, integrator, theta0)
    if backend_kernel:
        structure = structure_of(controller, integrator)
        plan.kernel = step_function(structure)
    return _simulate(controller, theta0, q0, integrator, options, None, plan)
