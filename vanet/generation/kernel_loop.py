"""The generator's loop on a compiled kernel: chunks of iterations, one host sync per chunk.

:func:`run` drives the working set with a kernel of :mod:`vanet.kernels.flow_kernel`
(:attr:`~vanet.kernels.flow_spec.FlowSpec.chunk` iterations a call), keeps the record rows it
returns, and compacts the set to its running elements when fewer than ``compact`` of it still run,
as the eager loop does. The start (θ(0) checked, y(0)) is the eager loop's
(:meth:`Generator.initial`); the planners of the initial point (hold) are reset there too.
:func:`resume` takes over an eager run where it stands (``solver.backend: auto``). The trajectory
is assembled once, at the end, in the eager record's layout.
"""

from __future__ import annotations

from typing import Any

import torch

from vanet.arms import rotations
from vanet.generation.kernel_spec import inputs
from vanet.generation.solver import CODES, RUNNING
from vanet.generation.trajectory import Fields, Recorder, Trajectory
from vanet.kernels.flow_columns import to_kernel
from vanet.kernels.flow_spec import FlowSpec
from vanet.planning.planners import HoldPlanner
from vanet.progress import bar as progress_bar


def shapes(spec: FlowSpec, kernel: bool = True) -> dict[str, tuple[int, ...]]:
    """The fields of a row and their shapes, the kernel's or (without ``kernel``) the record's.

    The kernel's points are :attr:`FlowSpec.point_width` wide.
    """
    n, l = spec.n, spec.l
    return {
        "s": (),
        "theta": (spec.m,),
        "points": (n, spec.point_width if kernel else l),
        "V": (),
        "E": (n,),
        "lam": (n,),
        "A": (),
        "delta": (),
        "targets": (n, l),
        "weights": (n, l),
    }


def run(generator: Any, kernel, spec: FlowSpec, theta0, lambda0, progress: bool, compact: float):
    """:meth:`Generator.run`'s loop on ``kernel`` from θ(0).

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
        steps (B,), the status codes (B,) and the arrivals (B,).
    """
    b = theta0.shape[0]
    y, fixed = generator.initial(theta0, lambda0)
    group = generator.groups[0]
    if any(isinstance(pl, HoldPlanner) for pl in group.planners):
        group.reset(group.kinematics(generator.motion.output(y[:, : spec.m])).points)
    state = [to_kernel(y), *_start(b, theta0)]
    ids = state[-1]
    fixed_inputs = [theta0, (~fixed).to(theta0.dtype), *inputs(group, b, theta0)]
    fixed_inputs = [to_kernel(t) for t in fixed_inputs]
    rows = Rows(generator.solver.record, b, spec)
    return _drive(kernel, spec, ids, state[:-1], fixed_inputs, rows, None, progress, compact)


#: The last batch size, dtype and device :func:`_start` was asked for, and its tensors.
_STARTS: dict[tuple, tuple[torch.Tensor, ...]] = {}


def _start(b: int, like: torch.Tensor) -> tuple[torch.Tensor, ...]:
    """The state at s = 0 without y, and the working set's ids (B,).

    s, h (B,) 0, steps (B,) 0 and codes (B,) running (int64), fresh (B,) True, arrivals (B,) nan.

    A kernel never writes its inputs and the loop writes only the kernel's outputs, so these are
    made once per B, dtype and device (a loop that asks for one motion at a time reuses them).
    """
    key = (b, like.dtype, like.device)
    entry = _STARTS.get(key)
    if entry is None:
        steps = torch.zeros(b, dtype=torch.long, device=like.device)
        entry = (
            like.new_zeros(b), like.new_zeros(b), steps, torch.full_like(steps, RUNNING),
            torch.ones(b, dtype=torch.bool, device=like.device),
            like.new_full((b,), torch.nan), torch.arange(b, device=like.device),
        )  # fmt: skip
        _STARTS.clear()
        _STARTS[key] = entry
    return entry


def resume(generator: Any, kernel, spec: FlowSpec, eager: Any, progress: bool, compact: float):
    """:func:`run`, from where the eager loop's run ``eager`` stands.

    ``eager`` holds the working set, record, steps, codes and arrivals; returns what :func:`run`
    returns, for the whole run.
    """
    batch = eager.batch
    b = eager.codes.shape[0]
    theta0 = batch.theta0
    group = generator.groups[0]
    state = [batch.y, batch.s, batch.h, batch.steps, batch.code, batch.fresh, batch.arrival]
    planned = [t.index_select(0, batch.ids) for t in inputs(group, b, theta0)]
    state = [to_kernel(t) for t in state]
    fixed_inputs = [to_kernel(t) for t in (theta0, batch.free, *planned)]
    rows = Rows(generator.solver.record, b, spec)
    rows.seed(eager.record)
    whole = [eager.steps, eager.codes, eager.arrival]
    return _drive(kernel, spec, batch.ids, state, fixed_inputs, rows, whole, progress, compact)


def _drive(kernel, spec, ids, state, fixed_inputs, rows, whole, progress, compact):
    """The kernel's loop over the working set ``ids`` (W,) of a batch of B.

    ``whole``: the batch's steps, codes and arrivals (B,), written where the set's elements leave
    it; None: ``ids`` is the whole batch in order (they are made when the set is first
    compacted). Where the set was never compacted, what is returned is the kernel's last
    outputs, which its next call may overwrite: read them first.
    """
    # The kernel reads its inputs (the batch last, flow_columns.to_kernel) as dense row-major
    # arrays: no strides are checked.
    b = len(ids) if whole is None else whole[0].shape[0]
    # A batch counts its goals done (a total, hence the time left); one motion its iterations.
    bar = progress_bar(
        desc="generation", total=b if b > 1 else None, unit="goal" if b > 1 else "it",
        enabled=progress,
    )  # fmt: skip
    width = len(ids)
    copy = getattr(kernel, "reuses_outputs", False)  # the next call overwrites its outputs
    try:
        while True:
            out = kernel(*state, *fixed_inputs)
            state = out[:7]
            rows.add(ids, out[7].clone() if copy else out[7])
            running = int(out[8])
            if progress:
                bar.update(spec.chunk if b == 1 else b - running - bar.n)
                bar.set_postfix(running=running)
            if running == 0:
                break
            if running < compact * width:
                if whole is None:
                    whole = [state[3].new_empty(b), state[4].new_empty(b), state[6].new_empty(b)]
                whole[0][ids], whole[1][ids], whole[2][ids] = state[3], state[4], state[6]
                keep = (state[4] == RUNNING).nonzero()[:, 0]
                ids = ids.index_select(0, keep)
                width = len(ids)
                state = [t.index_select(-1, keep) for t in state]
                fixed_inputs = [t.index_select(-1, keep) for t in fixed_inputs]
    finally:
        bar.close()
    if whole is None:  # the whole batch, in order (never compacted)
        return rows, state[3], state[4], state[6]
    whole[0][ids], whole[1][ids], whole[2][ids] = state[3], state[4], state[6]
    return rows, *whole


class Rows:
    """The record rows of a run, kept per kernel call and assembled once at the end.

    Args:
        mode: ``full`` (every recorded row) or ``final`` (each element's first and last).
        size: B.
        spec: The kernel's structure (its row: :func:`shapes`).
    """

    def __init__(self, mode: str, size: int, spec: FlowSpec):
        self.mode, self.size, self.spec = mode, size, spec
        #: [ids (W,), recorded (K, W) or None, the rows (each (K_i, W, F)), in the kernel's
        #: layout]: consecutive kernel calls on one working set are one part; a kernel's part has
        #: its recorded flags as its rows' last column (F + 1) until joined
        self.parts: list[list] = []

    def add(self, ids: torch.Tensor, rows: torch.Tensor) -> None:
        """The kernel's rows (K, F + 1, W) of K iterations of the elements ``ids`` (W,).

        Each is recorded where its last field is 1 (:mod:`vanet.kernels.flow_kernel`).
        """
        last = self.parts[-1] if self.parts else None
        if last is not None and last[3] and last[0] is ids:
            last[2].append(rows)
        else:
            self.parts.append([ids, None, [rows], True])

    def _joined(self) -> list[tuple[torch.Tensor, torch.Tensor, torch.Tensor, bool]]:
        """The parts, each (ids, recorded (K, W), rows (K, W, F), in the kernel's layout).

        One concatenation per part: one solve of 26 iterations is one part.
        """
        out = []
        for ids, recorded, blocks, kernel in self.parts:
            x = blocks[0] if len(blocks) == 1 else torch.cat(blocks)
            if recorded is None:  # a kernel's (K, F + 1, W): its flags are the last field
                x = x.transpose(1, 2)
                recorded, x = x[..., -1].to(torch.bool), x[..., :-1]  # 0 or 1
            out.append((ids, recorded, x, kernel))
        return out

    def seed(self, record: Recorder) -> None:
        """Begin with what an eager loop recorded (its rows come first, in its layout)."""
        if not record.shapes:
            return
        if record.mode == "full":
            ids, rows = record.ids[: record.used], record.rows[: record.used]
            self.parts.append(
                [ids, torch.ones_like(ids, dtype=torch.bool)[None], [rows[None]], False]
            )
            return
        both = record.rows.view(record.size, 2, -1)
        every = torch.arange(record.size, device=record.count.device)
        for slot in (0, 1):  # each element's first row, then its last so far
            has = record.count > slot
            ids = every[has]
            self.parts.append([ids, has[has][None], [both[ids, slot][None]], False])

    def trajectory(
        self, steps: torch.Tensor, codes: torch.Tensor, arrival: torch.Tensor, backend: str,
        reason: str = "",
    ) -> Trajectory:  # fmt: skip
        """The :class:`Trajectory`: the recorded rows in iteration order, element after element.

        ``reason``: why ``backend`` ran (:attr:`Trajectory.backend_reason`).
        """
        parts = self._joined()
        whole = len(parts) == 1 and parts[0][3] and len(parts[0][0]) == self.size
        if self.mode == "full" and whole:
            # one working set of the whole batch, in order (no compaction): its rows (K, W, F)
            # element after element where recorded
            _, recorded, x, _ = parts[0]
            rows = to_record(self.spec, x.transpose(0, 1)[recorded.t()])
            return self._trajectory(rows, recorded.sum(0), steps, codes, arrival, backend, reason)
        ids = torch.cat([i.expand(r.shape[0], -1).reshape(-1) for i, r, _, _ in parts])
        keep = torch.cat([r.reshape(-1) for _, r, _, _ in parts])
        blocks = [to_record(self.spec, x.flatten(0, 1)) if k else x.flatten(0, 1)
                  for _, _, x, k in parts]  # fmt: skip
        rows = torch.cat(blocks)[keep]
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
        return self._trajectory(rows, counts, steps, codes, arrival, backend, reason)

    def _trajectory(self, rows, counts, steps, codes, arrival, backend, reason) -> Trajectory:
        """The :class:`Trajectory` of the record rows (R, F), element after element.

        ``rows`` is a new tensor, made outside the loop's inference mode (an ordinary tensor).
        """
        data = Fields(rows, shapes(self.spec, kernel=False))
        status = tuple(CODES[c] for c in codes.tolist())
        # copies made here, outside the loop's inference mode: ordinary tensors for the caller
        return Trajectory(data, counts, steps.clone(), status, arrival.clone(), backend, reason)


def to_record(spec: FlowSpec, rows: torch.Tensor) -> torch.Tensor:
    """The kernel's rows (R, F) in the record's layout.

    On pose coordinates (p, R) becomes (p, φ = log R), and a free orientation's target φ* is the
    point's own φ (as its planner plans it); elsewhere the layouts are the same.
    """
    if spec.kinematics != "pose":
        return rows
    data = dict(Fields(rows, shapes(spec)))
    points = data["points"]
    phi = rotations.log(points[..., 3:].unflatten(-1, (3, 3)))
    data["points"] = torch.cat((points[..., :3], phi), -1)
    targets = data["targets"].clone()
    for i, fixed in enumerate(spec.anchored):
        if not fixed[3]:
            targets[:, i, 3:] = phi[:, i]
    data["targets"] = targets
    return torch.cat([v.reshape(len(rows), -1) for v in data.values()], -1)
