"""The seam where subsystems exchange what they computed (Fig. 4(a): all subsystems interact).

A *holder* is one frozen network together with the subsystems it serves (one per process in the
distributed setting, one or more in-process). Each holder computes partial sums over its own
subsystems from its own network; the exchange adds the partial sums of all holders. Everything the
motion equations (4)-(6) need is such a sum (Σ λ^k δ^k, Σ δ^k, Σ E^k, Σ λ^k E^k), so the exchange
is the only place where subsystems meet. Per-subsystem values that are recorded or checked (E^k,
the points X_v^k, their errors) are gathered in subsystem order.

:class:`InProcessExchange` holds every holder in one process. ``vanet.parallel.DistributedExchange``
(one block of subsystems per rank, an all-reduce per round) implements the same contract; a
generator whose holders are one rank's block learns the whole system's size and its block's place
from :meth:`Exchange.layout`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Sequence

import torch


class Exchange(ABC):
    """How per-holder partial results become the whole system's."""

    @abstractmethod
    def layout(self, local: int) -> tuple[int, int]:
        """Where the ``local`` subsystems held here sit in the whole system.

        Returns:
            (n, first): the whole system's number of subsystems, the index of the first local one.
        """

    @abstractmethod
    def sum(self, partials: Sequence[torch.Tensor]) -> torch.Tensor:
        """The sum over all holders of their partial sums.

        Args:
            partials: One (B, c) tensor per local holder.

        Returns:
            (B, c) sum over every holder of the system.
        """

    @abstractmethod
    def gather(self, parts: Sequence[torch.Tensor]) -> torch.Tensor:
        """Per-subsystem values of all holders, concatenated in subsystem order.

        Args:
            parts: One (B, n_h, ...) tensor per local holder.

        Returns:
            (B, n, ...) values of every subsystem.
        """

    def gather_many(self, *parts: Sequence[torch.Tensor]) -> tuple[torch.Tensor, ...]:
        """:meth:`gather` of each argument (one round where communication is involved)."""
        return tuple(self.gather(p) for p in parts)

    def sum_and_gather(
        self, partials: Sequence[torch.Tensor], *parts: Sequence[torch.Tensor]
    ) -> tuple[torch.Tensor, ...]:
        """:meth:`sum` of ``partials`` and :meth:`gather` of each of ``parts``, in one round."""
        return (self.sum(partials), *self.gather_many(*parts))


class InProcessExchange(Exchange):
    """Every holder lives in this process: sums and concatenations of tensors."""

    def layout(self, local: int) -> tuple[int, int]:
        """All ``local`` subsystems are the whole system: (local, 0)."""
        return local, 0

    def sum(self, partials: Sequence[torch.Tensor]) -> torch.Tensor:
        """Σ over the local holders: ``[(B, c)] -> (B, c)``."""
        total = partials[0]
        for p in partials[1:]:
            total = total + p
        return total

    def gather(self, parts: Sequence[torch.Tensor]) -> torch.Tensor:
        """Concatenate along the subsystem dimension: ``[(B, n_h, ...)] -> (B, n, ...)``."""
        return parts[0] if len(parts) == 1 else torch.cat(list(parts), dim=1)
