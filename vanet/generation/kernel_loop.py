"""The generator's loop on a compiled kernel: chunks of iterations, one host sync per chunk.

:func:`run` drives the working set with a kernel of :mod:`vanet.kernels.flow_kernel`
(:attr:`~vanet.kernels.flow_spec.FlowSpec.chunk` iterations a call), keeps the record rows it
returns, and compacts the set to its running elements when fewer than ``compact`` of it still run,
as the eager loop does. The start (θ(0) checked, y(0)) is the eager loop's
(:meth:`Generator.initial`); the planners of the initial point (hold) are reset there too. The
trajectory is assembled once, at the end, in the eager record's layout.
"""

from __future__ import annotations

from typing import Any

import torch

from vanet.arms import rotations
from vanet.generation.kernel_spec import inputs
from vanet.generation.solver import CODES, RUNNING
from vanet.generation.trajectory import Trajectory
from vanet.kernels.flow_spec import FlowSpec
from vanet.planning.planners import HoldPlanner
from vanet.progress import bar as progress_bar


def shapes(spec: FlowSpec) -> dict[str, tuple[int, ...]]:
    """The kernel's row: the record's fields and their shapes (points: :attr:`FlowSpec.point_width`)."""
    n, l = spec.n, spec.l
    return {
        "s": (),
        "theta": (spec.m,),
        "points": (n, spec.point_width),
        "V": (),
        "E": (n,),
        "lam": (n,),
        "A": (),
        "delta": (),
        "targets": (n, l),
        "weights": (n, l),
    }


def run(generator: Any, kernel, spec: FlowSpec, theta0, lambda0, progress: bool, compact: float):
    """:meth:`Generator.run`'s loop on ``kernel``: the trajectory's rows, steps and codes.

    Args:
        generator: The :class:`~vanet.generation.Generator` (its start and its groups).
        kernel: ``kernel(*tensors) -> sequence of tensors``, the chunk of ``spec``.
        spec: The kernel's structure.
        theta0: (B, m) θ(0).
        lambda0: λ(0) as :meth:`Generator.run` takes it.
        progress: Show a progress bar.
        compact: Compact the working set when fewer than this fraction of it still run.

    Returns:
        A :class:`Rows` (what :meth:`Rows.trajectory` turns into the trajectory), the accepted
        steps (B,) and the status codes (B,).
    """
    b = theta0.shape[0]
    y, fixed = generator.initial(theta0, lambda0)
    group = generator.groups[0]
    if any(isinstance(pl, HoldPlanner) for pl in group.planners):
        group.reset(group.kinematics(generator.motion.output(y[:, : spec.m])).points)
    ids = torch.arange(b, device=theta0.device)
    s = theta0.new_zeros(b)
    steps = torch.zeros(b, dtype=torch.long, device=theta0.device)
    state = [y, s, torch.zeros_like(s), steps, torch.full_like(steps, RUNNING)]
    state.append(torch.ones(b, dtype=torch.bool, device=theta0.device))
    fixed_inputs = [theta0, (~fixed).to(theta0.dtype).contiguous(), *inputs(group, b, theta0)]
    codes, steps = state[4].clone(), steps.clone()
    rows = Rows(generator.solver.record, b, spec)
    bar = progress_bar(desc="generation", enabled=progress)
    try:
        while True:
            out = kernel(*state, *fixed_inputs)
            state = list(out[:6])
            rows.add(ids, out[7], out[6])
            running = int(out[8])
            if progress:
                bar.update(spec.chunk)
                bar.set_postfix(running=running)
            if running == 0:
                break
            if running < compact * len(ids):
                codes[ids], steps[ids] = state[4], state[3]
                keep = (state[4] == RUNNING).nonzero()[:, 0]
                ids = ids.index_select(0, keep)
                state = [t.index_select(0, keep) for t in state]
                fixed_inputs = [t.index_select(0, keep) for t in fixed_inputs]
    finally:
        bar.close()
    codes[ids], steps[ids] = state[4], state[3]
    return rows, steps, codes


class Rows:
    """The record rows of a kernel's run, kept per call and assembled once at the end.

    Args:
        mode: ``full`` (every recorded row) or ``final`` (each element's first and last).
        size: B.
        spec: The kernel's structure (its row: :func:`shapes`).
    """

    def __init__(self, mode: str, size: int, spec: FlowSpec):
        self.mode, self.size, self.spec, self.shapes = mode, size, spec, shapes(spec)
        self.parts: list[tuple[torch.Tensor, torch.Tensor, torch.Tensor]] = []

    def add(self, ids: torch.Tensor, recorded: torch.Tensor, rows: torch.Tensor) -> None:
        """The rows (K, W, F) of K iterations of the elements ``ids`` (W,), ``recorded`` (K, W)."""
        self.parts.append((ids, recorded, rows))

    def trajectory(self, steps: torch.Tensor, codes: torch.Tensor, backend: str) -> Trajectory:
        """The :class:`Trajectory`: the recorded rows in iteration order, element after element."""
        ids = torch.cat([i.expand(r.shape[0], -1).reshape(-1) for i, r, _ in self.parts])
        keep = torch.cat([r.reshape(-1) for _, r, _ in self.parts])
        rows = torch.cat([x.flatten(0, 1) for _, _, x in self.parts])[keep]
        ids = ids[keep]
        if self.mode == "final":  # each element's first and last row
            at = torch.arange(len(ids), device=ids.device)
            first = torch.full((self.size,), len(ids), device=ids.device)
            first = first.scatter_reduce(0, ids, at, "amin")
            last = torch.full_like(first, -1).scatter_reduce(0, ids, at, "amax")
            counts = torch.bincount(ids, minlength=self.size).clamp_max(2)
            pick = torch.stack((first, last), 1)[torch.arange(2) < counts[:, None]]
            rows = rows[pick]
        else:
            counts = torch.bincount(ids, minlength=self.size)
            if self.size > 1:
                rows = rows[torch.sort(ids, stable=True).indices]
        data, at_col = {}, 0
        for name, shape in self.shapes.items():
            width = 1
            for d in shape:
                width *= d
            data[name] = rows[:, at_col : at_col + width].reshape(-1, *shape)
            at_col += width
        if self.spec.kinematics == "pose":
            data.update(_pose_coordinates(self.spec, data["points"], data["targets"]))
        status = tuple(CODES[c] for c in codes.tolist())
        return Trajectory(data, counts, steps.clone(), status, backend)


def _pose_coordinates(spec: FlowSpec, points: torch.Tensor, targets: torch.Tensor) -> dict:
    """The recorded pose coordinates: (p, R) (R, n, 12) rows as (p, φ = log R) (R, n, 6); a
    free orientation's target φ* is the point's own φ (as its planner plans it)."""
    phi = rotations.log(points[..., 3:].unflatten(-1, (3, 3)))
    targets = targets.clone()
    for i, fixed in enumerate(spec.anchored):
        if not fixed[3]:
            targets[:, i, 3:] = phi[:, i]
    return {"points": torch.cat((points[..., :3], phi), -1), "targets": targets}
