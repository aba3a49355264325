"""One step of the closed-loop simulation as a kernel: an integrator attempt, accept/reject, the rest test.

:func:`step_function` is, for one :class:`~vanet.kernels.control_structure.ControlStructure`, the
numeric part of one iteration of :func:`vanet.control.simulate_batch` on every run of a batch of
running runs, as a pure function of tensors (:data:`INPUTS` -> :data:`OUTPUTS`):

1. the slope f(t, y) where the method does not hand it on (FSAL: dopri5, bosh3);
2. h cut to end at t_final; one attempt of the integrator: the explicit methods by their own
   :meth:`~vanet.integrators.ODEIntegrator.attempt` on the kernel's right-hand side
   (:func:`vanet.kernels.control_rhs.rhs`), the Rosenbrock methods (:func:`rosenbrock_attempt`)
   with ∂f/∂y by the same forward differences as the eager loop (:func:`slope_and_jacobian`);
3. each run accepts where its error is <= 1 (``torch.where``), the next step from
   :class:`~vanet.integrators.StepSize`;
4. at an accepted step that reaches the run's next sample time, the rest test of
   :meth:`vanet.control.simulation._Loop.sample` (max |θ̇_j| and |δ| below their tolerances, the
   last point within the goal tolerance; the time cap) and the next sample time;
5. one code per run (:data:`CODES`) and two flags: whether a run reached a sample, and whether
   one ended or failed, so that the loop syncs once per step and acts only when it must.

Every batched input and output has the batch on its last axis (a state is a column of y), so
that every loop of the kernel runs over the batch innermost (:mod:`vanet.kernels.control_plant`).

The kernel key (:func:`control_key`) is the structure, the dtype, the device type and a dynamic
batch: one compiled kernel serves one run or any batch of runs of that structure.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from vanet.integrators import ODE_INTEGRATORS
from vanet.integrators.stepsize import _tolerance, _weighted
from vanet.integrators.tableaux import ROSENBROCK
from vanet.kernels.control_plant import identity, times
from vanet.kernels.control_rhs import Gains, rest_probe, rhs
from vanet.kernels.control_structure import ControlStructure, is_rosenbrock
from vanet.kernels.key import TAIL_OPTION, KernelKey, source_digest
from vanet.kernels.unrolled import inverse

#: The kernel's inputs, in order: a batch of B runs, each one a column (the batch last);
#: ``settings`` is shared.
INPUTS = (
    "t",  # (B,) times [s]
    "y",  # (d, B) states (θ, θ̇, q, D)
    "h",  # (B,) the steps to try [s]
    "slope",  # (d, B) f(t, y) (read by FSAL methods only)
    "t_sample",  # (B,) each run's next sample time [s]
    "steps",  # (B,) int64 accepted steps so far
    *Gains._fields,  # the runs' gains (vanet.kernels.control_rhs.Gains)
    "settings",  # (5,) t_final, record_dt, rest_velocity, rest_delta, goal_tolerance
)
#: Each input's batch axis (the last), False for the shared settings.
BATCHED = tuple(False if name == "settings" else -1 for name in INPUTS)
#: The kernel's outputs, in order.
OUTPUTS = ("t", "y", "h", "slope", "t_sample", "steps", "code", "flags")

#: A run's code after a step: rejected (0), accepted (1), at a sample and running on (2), at a
#: sample and at rest at the goal (3) or elsewhere (4), at the time cap (5); the failures: a
#: non-finite error (-1), a rejected step below dt_min (-2), a non-finite state at a sample (-3).
CODES = {
    "rejected": 0,
    "accepted": 1,
    "sampled": 2,
    "at_goal": 3,
    "at_rest_elsewhere": 4,
    "time_cap": 5,
    "non_finite": -1,
    "step_too_small": -2,
    "diverged": -3,
}

#: The modules whose source defines the kernel (their digest is in the key).
MODULES = (
    "vanet.kernels.control_step",
    "vanet.kernels.control_rhs",
    "vanet.kernels.control_plant",
    "vanet.kernels.control_structure",
    "vanet.kernels.control_chain",
    "vanet.kernels.unrolled",
    "vanet.integrators.ode_integrators",
    "vanet.integrators.stepsize",
    "vanet.integrators.tableaux",
)
source_digest(MODULES)  # their sources as imported (above), for every key of this process


class BlockSolve:
    """Solves of G k = r, G = I/(γ h) − J, for the closed loop's Jacobian J (d, d, B).

    The state is y = (θ, θ̇, q, D) with P the m indices of θ: the rows of θ are θ̇ itself and no
    rate reads D, so J_PP = 0, J_{·D} = 0 exactly (also in the eager forward differences, which
    see no change there). With a = 1/(γ h) and R the m + 1 indices of (θ̇, q), eliminating
    k_P = (r_P + J_PR k_R)/a leaves

    .. math::  (a 1 − J_RR − J_RP J_PR / a) k_R = r_R + J_RP r_P / a,
               k_D = (r_D + J_DP k_P + J_DR k_R) / a,

    an (m + 1)-square system, inverted once (:func:`vanet.kernels.unrolled.inverse`) and solved
    for every stage by a product: the same solution as the eager loop's LU of the whole d × d
    matrix, to rounding. The batch is last, as in every control kernel.
    """

    def __init__(self, jac: torch.Tensor, a: torch.Tensor, m: int):
        self.a, self.m = a, m
        r = slice(m, 2 * m + 1)
        self.j_rp, self.j_pr = jac[r, :m], jac[:m, r]
        self.j_d = jac[-1, : 2 * m + 1]  # D's row over (P, R)
        eye = identity(m + 1, jac)
        reduced = eye * a - jac[r, r] - times(self.j_rp, self.j_pr) / a
        self.inverse = inverse(reduced)

    def solve(self, rhs: torch.Tensor) -> torch.Tensor:
        """The solution k (d, B) of G k = ``rhs`` (d, B)."""
        m, a = self.m, self.a
        r_p, r_r, r_d = rhs[:m], rhs[m : 2 * m + 1], rhs[-1]
        k_r = (self.inverse * (r_r + (self.j_rp * r_p[None]).sum(1) / a)[None]).sum(1)
        k_p = (r_p + (self.j_pr * k_r[None]).sum(1)) / a
        k_d = (r_d + (self.j_d * torch.cat((k_p, k_r), 0)).sum(0)) / a
        return torch.cat((k_p, k_r, k_d[None]), 0)


def rosenbrock_attempt(
    s: ControlStructure,
    f: Callable[[torch.Tensor], torch.Tensor],
    y: torch.Tensor,
    h: torch.Tensor,
    slope: torch.Tensor,
    jac: torch.Tensor,
) -> tuple[torch.Tensor, torch.Tensor]:
    """One attempt of a Rosenbrock method per column: (y_new (d, B), scaled error (B,)), as :class:`~vanet.integrators.Rosenbrock`.

    Stage i solves G k_i = f(y + Σ_{j<i} a_ij k_j) + Σ_{j<i} (c_ij / h) k_j by :class:`BlockSolve`.
    """
    tab = ROSENBROCK[s.integrator]
    _, rtol, atol, _ = s.tolerances
    solver = BlockSolve(jac, 1 / (tab.gamma * h), s.m)
    k: list[torch.Tensor] = []
    for i in range(len(tab.m)):
        a = tab.a[i - 1] if i else ()
        stage = f(y + _weighted(1.0, a, k)) if any(a) else slope
        if i:
            stage = stage + _weighted(1.0, tab.c[i - 1], k) / h
        k.append(solver.solve(stage))
    y_new = y + _weighted(1.0, tab.m, k)
    error = solver.solve(_weighted(1.0, tab.e, k)) / (tab.gamma * h)
    scale = _tolerance(y, y_new, atol, rtol)
    return y_new, (error / scale).square().mean(0).sqrt()


def slope_and_jacobian(
    s: ControlStructure, y: torch.Tensor, gains: Gains
) -> tuple[torch.Tensor, torch.Tensor]:
    """f(y) (d, B) and ∂f/∂y (d, d, B) by forward differences, from one evaluation of (d + 1) B columns.

    :func:`vanet.integrators.jacobian_by_differences` with f(y) evaluated beside the perturbed
    states: column j of state b is (f(y_b + δ_j e_j) − f(y_b)) / δ_j, δ_j = √ε max(|y_bj|, 1).
    """
    d, b = y.shape
    step = torch.finfo(y.dtype).eps ** 0.5 * y.abs().clamp_min(1.0)  # (d, B)
    eye = identity(d, y)
    moved = (y[:, None] + eye * step[None]).reshape(d, d * b)  # column j B + b: y_b moved along e_j
    both = Gains(*(torch.cat((g, g.repeat(*(1,) * (g.ndim - 1), d)), -1) for g in gains))
    rates = rhs(s, torch.cat((y, moved), -1), both)
    slope = rates[:, :b]
    return slope, (rates[:, b:].reshape(d, d, b) - slope[:, None]) / step[None]


def _next_sample(t: torch.Tensor, record_dt: torch.Tensor, t_final: torch.Tensor) -> torch.Tensor:
    """The next multiple of record_dt after t, at most t_final (``_Loop._next_sample``)."""
    return (record_dt * (torch.floor(t / record_dt + 1e-9) + 1)).clamp_max(t_final)


def step_function(s: ControlStructure) -> Callable[..., tuple[torch.Tensor, ...]]:
    """The kernel of one step for the structure ``s``: ``(*INPUTS) -> OUTPUTS`` (module docstring)."""
    integrator = ODE_INTEGRATORS[s.integrator](*s.tolerances)
    rosenbrock = is_rosenbrock(s)
    tab = integrator.tableau
    fsal = not rosenbrock and tab.e is not None and len(tab.e) > len(tab.b)
    dt_min = s.tolerances[3]

    def step(t, y, h, slope, t_sample, steps, *rest):
        gains, settings = Gains(*rest[:-1]), rest[-1]
        t_final, record_dt, rest_velocity, rest_delta, goal_tolerance = settings.unbind()

        def f(_t, state):
            return rhs(s, state, gains)

        h = torch.minimum(h, t_final - t)  # only the last step is cut, to end at t_final
        new_slope = None
        if rosenbrock:  # the slope at y and the Jacobian by differences in one evaluation
            slope, jac = slope_and_jacobian(s, y, gains)
            y_try, error = rosenbrock_attempt(s, lambda x: f(t, x), y, h, slope, jac)
        else:
            if not fsal:  # the slope at y (rejected runs get the same value again)
                slope = f(t, y)
            attempt = integrator.attempt(f, t, y, h, slope, state_axis=0)
            y_try, error, new_slope = attempt.y, attempt.error, attempt.slope
        ok = error <= 1.0
        h_next = integrator.resize(h, error)
        y = torch.where(ok, y_try, y)
        t = torch.where(ok, t + h, t)
        if new_slope is not None:  # FSAL: an accepted step's last stage is the next slope
            slope = torch.where(ok, new_slope, slope)
        reached = ok & (t >= t_sample * (1 - 1e-12))
        still, norm, gap = rest_probe(s, y, gains)
        rest = reached & (still < rest_velocity) & (norm < rest_delta)
        capped = reached & ~rest & (t >= t_final * (1 - 1e-12))
        code = ok.to(torch.int32)
        for mask, name in (
            (reached, "sampled"),
            (rest & (gap < goal_tolerance), "at_goal"),
            (rest & ~(gap < goal_tolerance), "at_rest_elsewhere"),
            (capped, "time_cap"),
            (reached & ~torch.isfinite(y).all(0), "diverged"),
            (~ok & (h_next < dt_min), "step_too_small"),
            (error.isnan(), "non_finite"),
        ):
            code = torch.where(mask, CODES[name], code)
        t_sample = torch.where(reached, _next_sample(t, record_dt, t_final), t_sample)
        flags = torch.stack(
            ((code >= CODES["sampled"]).any(), ((code >= CODES["at_goal"]) | (code < 0)).any())
        )
        return t, y, h_next, slope, t_sample, steps + ok.to(steps.dtype), code, flags

    return step


#: inductor options of the dynamic batch's kernel: the remainders of its loops over the batch
#: (B mod 16 runs) in scalar code. Vectorized remainders double the C++ (fig14a: 136 s of CPU to
#: compile against 81 s) and run slower at a batch of one (254 µs a step against 136 µs); a whole
#: vector's runs cost the same either way (2.2 µs a run at B = 256).
OPTIONS = {TAIL_OPTION: False}


def control_key(s: ControlStructure, dtype: torch.dtype, device: str) -> KernelKey:
    """The kernel's key in the cache: the structure, dtype, device type and a dynamic batch."""
    return KernelKey("control.step", s.description(), dtype, device, None, MODULES, OPTIONS)


def example_inputs(s: ControlStructure, dtype: torch.dtype, device: str, rows: int = 2) -> tuple:
    """Inputs of the kernel's shapes (``rows`` runs, >= 2 for the dynamic batch), for compiling."""

    def full(shape: tuple[int, ...], value: float) -> torch.Tensor:
        return torch.full(shape, value, dtype=dtype, device=device)

    return (
        full((rows,), 0.0),
        full((s.d, rows), 0.0),
        full((rows,), 1e-3),
        full((s.d, rows), 0.0),
        full((rows,), 0.0),
        torch.zeros(rows, dtype=torch.int64, device=device),
        full((s.n, s.l, rows), 0.0),
        full((s.n, s.l, rows), 1.0),
        full((s.m, rows), 1.0),
        full((rows,), 50.0),
        full((rows,), 1e-7),
        full((s.m, rows), 0.0),
        torch.tensor([1.0, 0.01, 1e-4, 1e-4, 1e-3], dtype=dtype, device=device),
    )


__all__ = [
    "BATCHED",
    "CODES",
    "INPUTS",
    "MODULES",
    "OPTIONS",
    "OUTPUTS",
    "BlockSolve",
    "control_key",
    "example_inputs",
    "rosenbrock_attempt",
    "slope_and_jacobian",
    "step_function",
]
