"""One fused step of the closed loop for a fixed batch, eager or compiled (``control.compile``).

:func:`fused_step` is the whole numeric part of one iteration of the simulation loop as one
function of tensors: the slope where the method needs it, the integrator's attempt, each row's
accept/reject, the next step size, and the flags the loop needs (a failed row, a row due for a
sample) reduced to one (2,) tensor, so that the loop syncs with the host once per step. It acts on
the whole batch every step: rows that have ended are masked (``active``), never gathered, so the
shapes never change and the function compiles once per simulation.

:func:`compile_step` compiles it with ``torch.compile`` (inductor, C++ on the CPU, whole graph,
static shapes). Two decompositions make the graph fuse into C++ loops instead of library calls:
the mass matrix's solve as an unrolled Cholesky factorisation (M is symmetric positive definite;
the only such solve of the loop) and the cumulative sums of the planar arms as sums of a
triangular mask. The eager function (``compile: false``) is the reference the tests compare with
:mod:`vanet.control.simulation`'s loop; the compiled one is checked against it in
``benchmarks/control.py``. Compiling takes minutes of CPU (gcc), so it pays for long runs only.
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from vanet.control.law import Controller
from vanet.integrators import ODEIntegrator

#: The fused step: (t, y, h, slope, active, t_sample, t_final) -> (t, y, h_next, slope, ok,
#: error, reached, flags).
StepFunction = Callable[..., tuple[torch.Tensor, ...]]


def hands_on_slope(integrator: ODEIntegrator) -> bool:
    """Whether an accepted attempt gives the slope at its new state (FSAL: dopri5, bosh3)."""
    tab = integrator.tableau
    return not integrator.needs_jacobian and tab.e is not None and len(tab.e) > len(tab.b)


def fused_step(controller: Controller, integrator: ODEIntegrator) -> StepFunction:
    """The step of every row of a batch of runs (what ``_Loop.advance`` does, without gathering).

    The returned function takes t (B,), y (B, d), h (B,), slope (B, d) (f(t, y), used only by
    methods that hand on their slope), active (B,) bool (the running runs), t_sample (B,) (each
    run's next sample time) and t_final (B,) (each run's end), and returns the new t, y, the next
    h, the slope, ok (B,) (the rows that accepted), the scaled error (B,), reached (B,) (the rows
    at their sample time) and flags (2,) bool: (a running row failed: a non-finite error or a
    rejected step below ``dt_min``; a row reached its sample time). Times are tensors, not
    constants, so that a compiled step serves every horizon.
    """
    fsal = hands_on_slope(integrator)

    def step(t, y, h, slope, active, t_sample, t_final):
        if not fsal:  # the slope at y (recomputed for rejected rows too: the same value)
            slope = controller.rhs(t, y)
        h = torch.minimum(h, t_final - t)  # only the last step is cut, to end at t_final
        jac = controller.jacobian(t, y, slope) if integrator.needs_jacobian else None
        attempt = integrator.attempt(controller.rhs, t, y, h, slope, jac)
        error = attempt.error
        passed = error <= 1.0
        h_next = integrator.resize(h, error)
        failed = active & (error.isnan() | (~passed & (h_next < integrator.dt_min)))
        ok = passed & active
        y = torch.where(ok[:, None], attempt.y, y)
        t = torch.where(ok, t + h, t)
        if attempt.slope is not None:  # FSAL: an accepted step's last stage is the next slope
            slope = torch.where(ok[:, None], attempt.slope, slope)
        reached = ok & (t >= t_sample * (1 - 1e-12))
        flags = torch.stack((failed.any(), reached.any()))
        return t, y, h_next, slope, ok, error, reached, flags

    return step


# ----------------------------------------------------------------------------------------------
# Compilation: decompositions into loops that inductor fuses


def cholesky_solve(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """The solution x of A x = b for symmetric positive definite A, by an unrolled Cholesky.

    A is (B, m, m), b (B, m), x (B, m).

    Element-wise operations only (m is small: the arm's joints), so inductor fuses it into the
    loop's C++ kernels instead of calling LAPACK per evaluation.
    """
    m = a.shape[-1]
    low: dict[tuple[int, int], torch.Tensor] = {}
    for j in range(m):
        s = a[..., j, j]
        for k in range(j):
            s = s - low[j, k] * low[j, k]
        low[j, j] = s.sqrt()
        for i in range(j + 1, m):
            s = a[..., i, j]
            for k in range(j):
                s = s - low[i, k] * low[j, k]
            low[i, j] = s / low[j, j]
    z: list[torch.Tensor] = []
    for i in range(m):  # L z = b
        s = b[..., i]
        for k in range(i):
            s = s - low[i, k] * z[k]
        z.append(s / low[i, i])
    x: list[torch.Tensor] = [z[0]] * m
    for i in reversed(range(m)):  # Lᵀ x = z
        s = z[i]
        for k in range(i + 1, m):
            s = s - low[k, i] * x[k]
        x[i] = s / low[i, i]
    return torch.stack(x, -1)


def _solve_ex(a, b, *, left=True, check_errors=False):
    """``aten._linalg_solve_ex`` for the mass matrix: (x, LU, pivots, info) with x by Cholesky.

    Only x is used by the loop (the LU factors and pivots are placeholders the graph drops).
    """
    vector = b.ndim == a.ndim - 1
    x = cholesky_solve(a, b if vector else b[..., 0])
    x = x if vector else x[..., None]
    pivots = torch.zeros(a.shape[:-1], dtype=torch.int32, device=a.device)
    info = torch.zeros(a.shape[:-2], dtype=torch.int32, device=a.device)
    return x, a, pivots, info


def masked_cumsum(x: torch.Tensor, dim: int, dtype=None) -> torch.Tensor:
    """``torch.cumsum`` as a sum against a lower-triangular mask (element-wise and a reduction)."""
    dim = dim % x.ndim
    n = x.shape[dim]
    mask = torch.ones(n, n, dtype=x.dtype, device=x.device).tril()  # [i, k] = k <= i
    moved = x.movedim(dim, -1)
    return (moved[..., None, :] * mask).sum(-1).movedim(-1, dim)


#: inductor's settings for the loop: C++ wrapper (no Python between kernels), small products
#: as loops, buffers realised early (the unrolled solve would otherwise be recomputed inline).
INDUCTOR = {
    "cpp_wrapper": True,
    "decompose_mem_bound_mm": True,
    "realize_opcount_threshold": 4,
    "realize_reads_threshold": 1,
    "realize_acc_reads_threshold": 1,
}


def _backend(graph, example_inputs):
    """The inductor backend with :data:`INDUCTOR` and the two decompositions of this module."""
    from torch._inductor.compile_fx import compile_fx
    from torch._inductor.decomposition import select_decomp_table

    table = dict(select_decomp_table())
    table[torch.ops.aten._linalg_solve_ex.default] = _solve_ex
    table[torch.ops.aten.cumsum.default] = masked_cumsum
    return compile_fx(graph, example_inputs, config_patches=INDUCTOR, decompositions=table)


def compile_step(step: StepFunction) -> StepFunction:
    """``step`` compiled (fullgraph, static shapes); compiled on its first call."""
    return torch.compile(step, fullgraph=True, dynamic=False, backend=_backend)


__all__ = ["cholesky_solve", "compile_step", "fused_step", "hands_on_slope", "masked_cumsum"]
