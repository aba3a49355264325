r"""Equilibrium mode: steps as large as V (9) allows, for users who want only the final posture.

The path mode follows the flow (4)-(6) within the path tolerance. In equilibrium mode the local
error is not tested: every step is accepted where V does not increase (the same test as in the path
mode), grows by :data:`GROWTH` after an accepted step and shrinks by ``GROWTH²`` after a rejected
one. With the linearly implicit Euler step (I - hS) Δu = h u̇, S ≈ ∂u̇/∂u = -η A ḡ'(Σ λ^k J^kᵀ W^k
J^k + I) ḡ', large steps tend to the Newton limit

.. math::
    Δu → -S^{-1} u̇ = ḡ'^{-1} (Σ λ^k J^kᵀ W^k J^k + I)^{-1} p, \qquad
    ḡ' Δu → (Σ λ^k J^kᵀ W^k J^k + I)^{-1} p,

the Gauss-Newton step on V in θ at fixed Λ, damped by the posture term ½|θ(0) - θ|² and, for
finite h, by 1/h (a Levenberg-Marquardt path from the flow's direction to the Newton step). The
verdicts that end the motion are those of the path mode.
"""

from __future__ import annotations

from typing import Any

import torch

from vanet.integrators import Integrator, Problem, Proposal

#: Factor by which a step grows after it was accepted (it shrinks by its square after a rejection).
GROWTH = 10.0


class EquilibriumSteps:
    """An integrator's steps without the path tolerance, sized by V alone.

    Args:
        base: The integrator whose step is taken (``implicit-euler``: the Newton limit above).
    """

    order_low = None

    def __init__(self, base: Integrator):
        self.base = base
        self.decrease = base.decrease

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """The base step of size ``h`` (B,), with no error estimate."""
        return self.base.step(problem, y, at, h)._replace(error=torch.zeros_like(h))

    def resize(self, h: torch.Tensor, error: torch.Tensor, accepted: torch.Tensor) -> torch.Tensor:
        """``GROWTH`` h after an accepted step, h / ``GROWTH²`` after a rejected one."""
        return torch.where(accepted, GROWTH * h, h / GROWTH**2)
