"""Parallel and distributed subsystems on ``torch.distributed`` (Fig. 4(a), Sec. III-B).

"The joint angle of the actual arm ... can be computed through exchanging the steepest descent
direction δ^k of the error function among subsystems" (Sec. III-B). Here the subsystems live in
several processes (*ranks*): rank r owns a contiguous block of subsystems (:func:`partition`),
builds only their networks (:meth:`~vanet.networks.base.KinematicsNetwork.select`) and keeps its
own copy of u, θ = ḡ(u) and its subsystems' λ^k. The ranks all-reduce their partial sums
(Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k, Σ λ^k J^kᵀW^kJ^k) and per-subsystem records in one round per
flow evaluation (:class:`DistributedExchange`), so every copy follows the same law with the same
bits and the copies stay identical, as the analysis of Sec. III-B assumes (θ^1 = ... = θ^n).

A second kind of parallelism shards many independent goals across ranks (:func:`partition` of
the batch); each rank solves its shard in-process and the shards are merged into one trajectory
(:func:`merge_batches`).

Ranks are started by :func:`spawn` (loopback only: ``vanet generate CONFIG --nproc N``) or by
``torchrun``; either way :func:`process_group` joins them (gloo on CPU, nccl on CUDA) through the
store at ``MASTER_ADDR:MASTER_PORT``, which outlives any rank (the spawner's or torchrun's agent).
:func:`generate` is one rank's share of a run.

Faults. With ``timeout`` T, a collective waits T/2 for the other ranks (joining the group waits
up to :data:`STARTUP`); a rank that sees it fail (a peer died: at once; a peer stalled: after
T/2) calls the roll: every surviving rank reports in the store, and whoever has not reported
within another T/2 is lost. The survivors raise :class:`~vanet.errors.ExchangeError` naming the
lost ranks' subsystems T/2 after a death and T after the first collective a stalled rank misses,
and the lowest survivor saves the trajectory so far; each rank exits once it has reported and
:func:`spawn` kills the lost ones at once, so no process outlives it. See ``docs/parallel.md``.

The package, by seam: :mod:`~vanet.parallel.group` (ranks, the process group, who owns what,
the roll call),
:mod:`~vanet.parallel.allreduce` (the all-reduce and what a failed one tells),
:mod:`~vanet.parallel.shards` (heartbeats and the merge of sharded goals),
:mod:`~vanet.parallel.supervisor` (the loopback spawner) and :mod:`~vanet.parallel.run` (one
rank's share of a generation).
"""

from vanet.parallel.allreduce import DistributedExchange, roll_call
from vanet.parallel.group import STARTUP, Group, Rank, describe_block, partition, process_group
from vanet.parallel.run import SPLITS, Build, RankResult, generate
from vanet.parallel.shards import Heartbeat, merge_batches, wait_for_all
from vanet.parallel.supervisor import spawn

__all__ = [
    "SPLITS",
    "STARTUP",
    "Build",
    "DistributedExchange",
    "Group",
    "Heartbeat",
    "Rank",
    "RankResult",
    "describe_block",
    "generate",
    "merge_batches",
    "partition",
    "process_group",
    "roll_call",
    "spawn",
    "wait_for_all",
]
