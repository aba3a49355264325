"""The simulation loop on a compiled kernel: one kernel call a step, one host sync a step.

:func:`run_kernel` takes over the running runs of an eager loop (:class:`vanet.control.simulation._Loop`,
whose samples, statuses and step counts it fills in exactly as the eager loop would) and steps them
with the kernel of :mod:`vanet.kernels.control_step`, which does the integrator's attempt, each
run's accept/reject, the next step and sample times and the rest test. The host reads two flags a
step and acts only when a run reached a sample (it keeps the step's outputs, copied where the
kernel reuses its output buffers, gathered into samples once at the end) or ended or failed: it
sets the statuses and drops the runs that ended, so that the kernel (whose batch is dynamic)
works on the running runs only — the tail of a batch costs what its running runs cost. The
kernel holds a run's state as a column (its batch last): the runs' rows are turned once at the
start, and the samples back into rows as they are kept.
"""

from __future__ import annotations

from typing import Any

import torch

from vanet.control.control_result import Status
from vanet.control.law import Controller
from vanet.control.options import ControlOptions
from vanet.errors import VanetError

#: Up to this many running rows a step's outputs are kept whole (gathered once at the end).
KEEP_WHOLE = 64
#: The most runs one kernel call steps: a larger batch is stepped in slices of this many, which
#: keep a step's arrays within the CPU's caches (Fig. 14(a)'s step: 2.6 µs a run at B = 4,096,
#: 7.8 µs at 16,384 in one call; benchmarks/results/control.md). Each run's step is its own, so
#: slicing changes nothing in it.
SLICE = 4096
#: The statuses of the kernel's end codes (:data:`vanet.kernels.control_step.CODES`).
ENDS = {3: Status.AT_GOAL, 4: Status.AT_REST_ELSEWHERE, 5: Status.TIME_CAP}


def gains(controller: Controller, b: int, like: torch.Tensor) -> list[torch.Tensor]:
    """The kernel's gain inputs for every run of a batch of ``b``, the batch last (shared gains repeated).

    As :class:`vanet.kernels.control_rhs.Gains`: targets, weights (n, l, b), damping (m, b),
    γ_max, α (b,) and θ(0) (m, b).
    """
    subs, mult = controller.subsystems, controller.multiplier

    def columns(value: Any, ndim: int) -> torch.Tensor:
        v = torch.as_tensor(value, dtype=like.dtype, device=like.device)
        v = v.expand(b, *v.shape) if v.ndim == ndim else v  # (b, ...)
        return v.movedim(0, -1).contiguous()

    return [
        columns(subs.targets, 2),
        columns(subs.weights, 2),
        columns(controller.damping, 1),
        columns(mult.gamma_max, 0),
        columns(mult.alpha, 0),
        columns(controller.potential.theta0, 1),
    ]


def hands_on_slope(integrator) -> bool:
    """Whether an accepted attempt gives the slope at its new state (FSAL: dopri5, bosh3)."""
    tab = integrator.tableau
    return not integrator.needs_jacobian and tab.e is not None and len(tab.e) > len(tab.b)


def run_kernel(loop, kernel, options: ControlOptions, bar) -> None:
    """Step the running runs of ``loop`` with ``kernel`` until every one has ended.

    Args:
        loop: The eager loop's state (its running runs are taken over; its samples, statuses
            and steps are filled in).
        kernel: The compiled step (:func:`vanet.kernels.control_step.step_function`).
        options: The simulation's options (the rest tests).
        bar: The progress bar (updated at samples).
    """
    ctl: Controller = loop.controller
    rows = loop.running.nonzero()[:, 0]
    t, h, start = loop.t[rows], loop.h[rows], loop.y[rows]
    y = start.T.contiguous()  # the kernel's layout: a run per column
    if not hands_on_slope(loop.integrator):
        slope = torch.zeros_like(y)  # the kernel computes its own
    elif bool(loop.fresh[rows].all()):
        slope = loop.slope[rows].T.contiguous()
    else:
        slope = ctl.select(rows).rhs(t, start).T.contiguous()
    t_sample, steps = loop.t_sample[rows], loop.steps[rows]
    extra = [g[..., rows].contiguous() for g in gains(ctl, loop.y.shape[0], y)]
    settings = torch.tensor(
        [loop.t_final, loop.record_dt, *options.tests], dtype=y.dtype, device=y.device
    )
    samples: list[tuple[torch.Tensor, ...]] = []  # (rows, code, t, y) of the steps with a sample
    copy = getattr(kernel, "reuses_outputs", False)  # the next call overwrites its outputs
    try:
        while True:
            t, y, h, slope, t_sample, steps, code, flags = step_runs(
                kernel, (t, y, h, slope, t_sample, steps, *extra), settings
            )
            sampled, acted = flags.tolist()
            if not sampled and not acted:
                continue
            if copy:
                samples.append((rows, code.clone(), t.clone(), y.T.clone()))
            elif len(rows) <= KEEP_WHOLE:
                samples.append((rows, code, t, y.T))
            else:  # a large batch: only its sampled runs are kept
                hit = code >= 2
                samples.append((rows[hit], code[hit], t[hit], y[:, hit].T))
            if not acted:
                continue
            if bool((code < 0).any()):
                _raise(loop, rows, code, t)
            ended = code >= 3
            for k in ended.nonzero()[:, 0].tolist():
                loop.status[int(rows[k])] = ENDS[int(code[k])]
            loop.steps[rows[ended]] = steps[ended]
            loop.running[rows[ended]] = False
            keep = ~ended
            if not bool(keep.any()):
                return
            rows, t, h, t_sample, steps = (v[keep] for v in (rows, t, h, t_sample, steps))
            y, slope = y[:, keep].contiguous(), slope[:, keep].contiguous()
            extra = [g[..., keep].contiguous() for g in extra]
            if options.progress:
                bar.update(float(t.min()) - bar.n)
    finally:
        _record(loop, samples)


def step_runs(kernel, batched: tuple[torch.Tensor, ...], settings: torch.Tensor) -> tuple:
    """One step of every run: one kernel call, or one a slice of :data:`SLICE` runs, joined."""
    b = batched[0].shape[-1]
    if b <= SLICE:
        return kernel(*batched, settings)
    parts = [
        kernel(*(v[..., i : i + SLICE].contiguous() for v in batched), settings)
        for i in range(0, b, SLICE)
    ]
    *outputs, flags = zip(*parts)
    return (*(torch.cat(o, -1) for o in outputs), torch.stack(flags).any(0))


def _record(loop, samples: list[tuple[torch.Tensor, ...]]) -> None:
    """Append the sampled rows of the kernel's steps to the loop's samples, in one gather."""
    if not samples:
        return
    rows, code, t, y = (torch.cat(parts) for parts in zip(*samples))
    hit = code >= 2
    loop.samples.append((rows[hit], t[hit], y[hit]))


def _raise(loop, rows: torch.Tensor, code: torch.Tensor, t: torch.Tensor) -> None:
    """The eager loop's error for the first failing run: non-finite, too small a step, diverged."""
    for value in (-1, -2, -3):
        hit = (code == value).nonzero()[:, 0]
        if len(hit) == 0:
            continue
        k = int(hit[0])
        where, at = loop._where(int(rows[k])), f"{float(t[k]):.6g}"  # noqa: SLF001 - its own loop
        if value == -1:
            raise VanetError(f"integrator: non-finite state{where} at t = {at} s")
        if value == -2:
            dt_min = loop.integrator.dt_min
            raise VanetError(f"integrator: step below {dt_min:g} s{where} at t = {at} s")
        raise VanetError(f"the simulation{where} diverged at t = {at} s (try a smaller dt)")


__all__ = ["ENDS", "KEEP_WHOLE", "SLICE", "gains", "hands_on_slope", "run_kernel", "step_runs"]
