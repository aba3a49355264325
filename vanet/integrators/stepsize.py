"""The step-size controller of every adaptive integrator, and the sums their steps share."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import torch

# ----------------------------------------------------------------------------------------------
# The step-size controller (the tableaux are in :mod:`vanet.integrators.tableaux`)


def _weighted(h: Any, weights: Sequence[float], ks: Sequence[torch.Tensor]) -> torch.Tensor:
    """The increment h Σ_i w_i k_i over the non-zero weights (h a number or a (B, 1) tensor)."""
    terms = [w * k for w, k in zip(weights, ks) if w != 0.0]
    total = terms[0] if terms else torch.zeros_like(ks[0])
    for term in terms[1:]:
        total = total + term
    return h * total


def _tolerance(y: torch.Tensor, y_new: torch.Tensor, atol: float, rtol: float) -> torch.Tensor:
    """The error scale atol + rtol max(|y|, |y_new|), elementwise."""
    return atol + rtol * torch.maximum(y.abs(), y_new.abs())


#: The step-size controller's safety factor and its bounds on the change of the step.
SAFETY, SHRINK, GROW = 0.9, 0.2, 5.0


@dataclasses.dataclass(frozen=True)
class StepSize:
    """The step-size controller of every adaptive integrator: h_next = h · factor(err).

    factor = clamp(0.9 err^(−1/p), 0.2, 5), with err the scaled local error (accept when <= 1)
    and p the order of the embedded solution plus one.

    Args:
        order: p.
    """

    order: int

    def factor(self, error: torch.Tensor) -> torch.Tensor:
        """The factor for each of a batch of errors (B,)."""
        return (SAFETY * error.clamp_min(1e-10) ** (-1.0 / self.order)).clamp(SHRINK, GROW)

    def scalar_factor(self, error: float) -> float:
        """The factor for one error (in Python floats)."""
        return min(GROW, max(SHRINK, SAFETY * error ** (-1.0 / self.order))) if error > 0 else GROW
