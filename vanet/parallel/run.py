"""One rank's share of a generation run: a block of subsystems, or a shard of the goals."""

from __future__ import annotations

import dataclasses
import itertools
import os
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import torch
import torch.distributed as dist

from vanet.errors import ExchangeError, VanetError
from vanet.generation import Generator, Trajectory
from vanet.io import save_npz
from vanet.parallel.allreduce import DistributedExchange
from vanet.parallel.group import STARTUP, Rank, gather, partition, process_group
from vanet.parallel.shards import Heartbeat, merge_batches, wait_for_all

#: How work is split across ranks.
SPLITS = ("subsystems", "goals")

#: ``build(*args, subsystems=..., goals=..., exchange=...) -> (Generator, θ(0) (B, m))``.
Build = Callable[..., tuple[Generator, torch.Tensor]]


@dataclasses.dataclass(frozen=True)
class RankResult:
    """What a rank of :func:`generate` reports.

    Attributes:
        trajectory: The whole run's trajectory (every rank's copy with ``subsystems``; rank 0's
            merged batch with ``goals``, None on the other ranks).
        rank: The rank.
        subsystems: The subsystems (0-based) this rank computes.
        held: The labels of the virtual end-points whose networks this rank holds.
        goals: The batch elements this rank solved.
        parameters: Number of network parameters this rank holds.
        seconds: Wall time of the generation on this rank [s].
        exchange_seconds: Of which in collectives [s] (waiting for the others included).
        exchange_calls: Collectives.
    """

    trajectory: Trajectory | None
    rank: int
    subsystems: tuple[int, ...]
    held: tuple[str, ...]
    goals: range
    parameters: int
    seconds: float
    exchange_seconds: float
    exchange_calls: int


def generate(
    build: Build,
    args: Sequence[Any],
    labels: Sequence[str],
    batch: int,
    split: str = "subsystems",
    timeout: float = 30.0,
    partial: str | os.PathLike | None = None,
    progress: bool = False,
    device: str | None = None,
) -> RankResult:
    """Run this process's share of a generation (in a rank of :func:`spawn` or torchrun).

    ``subsystems``: rank r builds only the subsystems of block r of :func:`partition` (``build``
    selects them from the network) and exchanges sums with the other ranks every step; each
    rank keeps its own copy of θ, u and Λ. ``goals``: rank r solves shard r of the batch
    in-process; the shards are merged on rank 0.

    Args:
        build: Builds the generator of the given subsystems and goals (module level, picklable).
        args: Its positional arguments (e.g. the resolved config).
        labels: A name per subsystem (n = len(labels)), for messages.
        batch: B, the number of batch elements of the whole run.
        split: ``subsystems`` or ``goals``.
        timeout: T [s]: a lost rank ends the others within T.
        partial: Directory where the lowest surviving rank saves the trajectory up to a loss
            (``trajectory.npz``), or None.
        progress: Show a progress bar on rank 0.
        device: ``cpu``, ``cuda`` or None (auto).

    Raises:
        ExchangeError: A rank was lost; the message names its subsystems (or goals) and, with
            ``partial``, where the partial trajectory is.
    """
    if split not in SPLITS:
        raise VanetError(f"split: must be one of {', '.join(SPLITS)}, got {split!r}")
    me = Rank.from_env()
    n = len(labels)
    blocks = partition(n if split == "subsystems" else batch, me.world, split)
    mine = blocks[me.rank]
    show = progress and me.rank == 0
    traj: Trajectory | None
    with process_group(timeout, device) as group:
        start = time.perf_counter()
        if split == "subsystems":
            exchange: DistributedExchange | None = DistributedExchange(group, blocks, labels)
            gen, theta0 = build(*args, subsystems=mine, exchange=exchange)
            _to_device(gen, group.device)
            # The first collective waits T/2 from here: every rank has built its networks.
            gather(group.store, "built", me, max(STARTUP, timeout), "building its subsystems")
            try:
                traj = gen.run(theta0.to(group.device), progress=show)
            except ExchangeError as exc:
                traj = getattr(exc, "partial", None)  # set by Generator.run
                raise _saved(exc, traj, partial, me.rank, "trajectory") from None
        else:
            exchange = None
            with Heartbeat(group.store, me.rank, min(1.0, timeout / 8)):
                gen, theta0 = build(*args, goals=mine)
                _to_device(gen, group.device)
                traj = gen.run(theta0.to(group.device), progress=show)
                try:
                    wait_for_all(group, "shards", blocks)
                except ExchangeError as exc:
                    name = f"goals{mine.start + 1}-{mine.stop}"
                    raise _saved(exc, traj, partial, me.rank, name) from None
        seconds = time.perf_counter() - start
        if split == "goals":
            shards: list[Any] | None = [None] * me.world if me.rank == 0 else None
            dist.gather_object(_to_cpu(traj), shards, dst=0)
            traj = merge_batches(shards) if shards is not None else None
    return RankResult(
        trajectory=_to_cpu(traj) if traj is not None else None,
        rank=me.rank,
        subsystems=tuple(mine) if split == "subsystems" else tuple(range(n)),
        held=tuple(p.label(g.network.n_joints) for g in gen.groups for p in g.network.points),
        goals=mine if split == "goals" else range(batch),
        parameters=sum(p.numel() for g in gen.groups for p in g.network.parameters()),
        seconds=seconds,
        exchange_seconds=exchange.seconds if exchange else 0.0,
        exchange_calls=exchange.calls if exchange else 0,
    )


def _saved(
    exc: ExchangeError, traj: Trajectory | None, where, rank: int, name: str
) -> ExchangeError:
    """``exc`` with where its partial trajectory went, saved by the lowest surviving rank.

    With ``subsystems`` every survivor holds the same trajectory (all subsystems, up to the last
    complete exchange), so one writes it; with ``goals`` each survivor writes its own shard.
    """
    lost = getattr(exc, "lost", ())
    first_alive = next(r for r in itertools.count() if r not in lost)
    writes = name != "trajectory" or rank == first_alive
    if traj is None or where is None or not writes:
        return exc
    path = Path(where) / f"{name}.npz"
    path.parent.mkdir(parents=True, exist_ok=True)
    save_npz(path, traj.arrays(), meta={"error": str(exc), "saved_by_rank": rank})
    steps = int(traj.steps.max())
    err = ExchangeError(f"{exc}; partial trajectory ({steps} steps) saved to {path}")
    err.lost = lost  # type: ignore[attr-defined]  # read by spawn()
    return err


def _to_device(gen: Generator, device: torch.device) -> None:
    for g in gen.groups:
        g.network.to(device)


def _to_cpu(traj: Trajectory) -> Trajectory:
    """A copy with every tensor on the CPU (to send it to another process)."""
    return traj.to("cpu")
