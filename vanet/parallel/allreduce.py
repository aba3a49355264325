"""The exchange across ranks: one all-reduce per round of sums and records, and the roll call.

"The joint angle of the actual arm ... can be computed through exchanging the steepest descent
direction δ^k of the error function among subsystems" (Sec. III-B). The ranks all-reduce their
partial sums (Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k, Σ λ^k J^kᵀW^kJ^k) and per-subsystem records in
one round per flow evaluation (:class:`DistributedExchange`), so every copy follows the same law
with the same bits. A failed collective calls the roll (:func:`~vanet.parallel.group.roll_call`) to name the lost
ranks.
"""

from __future__ import annotations

import itertools
import time
from collections.abc import Callable, Sequence
from typing import Any

import torch
import torch.distributed as dist

from vanet.errors import ExchangeError
from vanet.generation.exchange import Exchange
from vanet.parallel.group import Group, _reason, describe_block, roll_call

#: Numbers of the roll calls of this process (the same sequence on every rank).
_ROLLS = itertools.count()


class DistributedExchange(Exchange):
    """Holders in several ranks: one all-reduce per round of sums and records.

    The contract of :class:`~vanet.generation.exchange.InProcessExchange` across processes. A round
    (:meth:`sum_and_gather`) all-reduces one flat buffer: this rank's sum over its holders, and
    each record placed in a zero-filled (B, n, ...) tensor at this rank's subsystems. Every rank
    fills only its own subsystems, so the all-reduce adds each record to zeros and the records
    arrive exactly; every rank gets the same bits, so the copies of θ, u and Λ stay identical.

    Args:
        group: The joined group.
        owners: The subsystems each rank holds, in rank order, contiguous and covering 0 .. n-1
            (:func:`partition`).
        labels: A name per subsystem for error messages (``VirtualPoint.label``).

    Attributes:
        seconds: Time spent in collectives so far [s] (the exchange's share of a step).
        calls: Collectives so far.
    """

    def __init__(self, group: Group, owners: Sequence[range], labels: Sequence[str] | None = None):
        self.group = group
        self.owners = tuple(owners)
        if len(self.owners) != group.me.world:
            raise ValueError(f"{len(self.owners)} blocks of subsystems for {group.me.world} ranks")
        self.n = self.owners[-1].stop
        self.labels = labels
        self.seconds = 0.0
        self.calls = 0
        self._roll = f"roll{next(_ROLLS)}"

    @property
    def mine(self) -> range:
        """The subsystems this rank holds."""
        return self.owners[self.group.me.rank]

    def layout(self, local: int) -> tuple[int, int]:
        """(n, first) of this rank's block; ``local`` must be its size."""
        if local != len(self.mine):
            raise ValueError(
                f"rank {self.group.me.rank} holds {len(self.mine)} subsystems, not {local}"
            )
        return self.n, self.mine.start

    def sum(self, partials: Sequence[torch.Tensor]) -> torch.Tensor:
        """Σ over this rank's holders, all-reduced over the ranks: ``[(B, c)] -> (B, c)``."""
        return self._round(partials, ())[0]

    def gather(self, parts: Sequence[torch.Tensor]) -> torch.Tensor:
        """Every rank's ``(B, n_r, ...)`` values, in subsystem order: ``(B, n, ...)``."""
        return self._round(None, (parts,))[0]

    def gather_many(self, *parts: Sequence[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        """:meth:`gather` of each argument in one all-reduce."""
        return self._round(None, parts)

    def sum_and_gather(
        self, partials: Sequence[torch.Tensor], *parts: Sequence[torch.Tensor]
    ) -> tuple[torch.Tensor, ...]:
        """:meth:`sum` and :meth:`gather` of each of ``parts`` in one all-reduce."""
        return self._round(partials, parts)

    def _round(self, partials, parts) -> tuple[torch.Tensor, ...]:
        local = [p[0] if len(p) == 1 else torch.cat(list(p), dim=1) for p in parts]
        pieces = []
        if partials is not None:
            total = partials[0]
            for p in partials[1:]:
                total = total + p
            pieces.append(total)
        first, last = self.mine.start, self.mine.stop
        for rec in local:
            if rec.shape[1] != last - first:
                raise ValueError(f"rank holds {last - first} subsystems, got {rec.shape[1]}")
            full = rec.new_zeros((rec.shape[0], self.n, *rec.shape[2:]))
            full[:, first:last] = rec
            pieces.append(full)
        dtype = pieces[0].dtype if pieces[0].is_floating_point() else torch.float64
        flat = torch.cat([p.reshape(-1).to(dtype) for p in pieces])
        self._collective(dist.all_reduce, flat)
        out, at = [], 0
        for p in pieces:
            out.append(flat[at : at + p.numel()].view(p.shape).to(p.dtype))
            at += p.numel()
        return tuple(out)

    def _collective(self, op: Callable[..., Any], *args: Any) -> None:
        start = time.perf_counter()
        try:
            op(*args)
        except RuntimeError as exc:  # gloo/nccl: a peer closed its connection or timed out
            raise self._lost(exc) from exc
        finally:
            self.seconds += time.perf_counter() - start
            self.calls += 1

    def _lost(self, exc: RuntimeError) -> ExchangeError:
        """The roll call after a failed collective: who did not report within T/2."""
        g = self.group
        wait = g.timeout / 2
        lost = roll_call(g.store, self._roll, g.me.rank, g.me.world, wait)
        reason = _reason(exc)
        if lost is None:
            return ExchangeError(
                f"rank {g.me.rank}: the exchange failed ({reason}) and the store is unreachable"
            )
        if not lost:
            return ExchangeError(f"the exchange failed on every rank ({reason})")
        who = "; ".join(f"rank {r} ({describe_block(self.owners[r], self.labels)})" for r in lost)
        err = ExchangeError(f"lost {who}: no answer within {wait:g} s ({reason})")
        err.lost = tuple(lost)  # type: ignore[attr-defined]  # read by spawn()
        return err
