r"""Equilibrium mode: steps as large as V (9) allows, for users who want only the final posture.

The path mode follows the flow (4)-(6) within the path tolerance. In equilibrium mode the local
error is not tested: a step is accepted where V does not increase (the path mode's test), grows by
:data:`GROWTH` after an accepted step and shrinks by ``GROWTH²`` after a rejected one. The step is
the linearly implicit Euler step (I - hS) Δu = h u̇ with S ≈ ∂u̇/∂u = -η A ḡ'(Σ λ^k J^kᵀ W^k J^k +
I) ḡ', which for large h tends to its Newton limit

.. math::
    Δu → -S^{-1} u̇, \qquad ḡ' Δu → (Σ λ^k J^kᵀ W^k J^k + I)^{-1} p,

the Gauss-Newton step on V in θ at fixed Λ, damped by the posture term ½|θ(0) - θ|² and, for
finite h, by 1/h (a Levenberg-Marquardt path from the flow's direction to the Newton step). The
multipliers follow (6) explicitly, Δλ = h dλ/ds, but at most double in one step (the rate (6) is a
slope at the step's start, meaningless for h → ∞). The verdicts that end the motion are the path
mode's.

The end differs from the path mode's where the task leaves the posture free (a redundant arm
converges anywhere on the set of postures that reach the goal within ``tol``: the path mode where
its path enters that set, this mode where its large steps do); where the equilibrium is unique (a
least-squares point) both end there. ``benchmarks/results/generation.md`` measures both.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import torch

from vanet.integrators import ImplicitEuler, Problem, Proposal

#: Factor by which a step grows after it was accepted (it shrinks by its square after a rejection).
GROWTH = 10.0


class EquilibriumSteps:
    """Linearly implicit Euler steps without the path tolerance, sized by V alone.

    Args:
        atol: Passed to :class:`~vanet.integrators.ImplicitEuler` (its estimate is not used).
        rtol: Likewise.
    """

    order_low = None
    decrease = 0.0

    def __init__(self, atol: float = 1e-3, rtol: float = 1e-3):
        self.base = ImplicitEuler(atol, rtol)

    def step(self, problem: Problem, y: torch.Tensor, at: Any, h: torch.Tensor) -> Proposal:
        """The implicit Euler step of size ``h`` (B,), λ at most doubled, no error estimate."""
        c = problem.control
        lam_dot = torch.minimum(at.ydot[:, c:], y[:, c:] / h[:, None])  # h λ̇ <= λ (h = 0: λ̇)
        at = dataclasses.replace(at, ydot=torch.cat((at.ydot[:, :c], lam_dot), -1))
        return self.base.step(problem, y, at, h)._replace(error=torch.zeros_like(h))

    def resize(self, h: torch.Tensor, error: torch.Tensor, accepted: torch.Tensor) -> torch.Tensor:
        """``GROWTH`` h after an accepted step, h / ``GROWTH²`` after a rejected one."""
        return torch.where(accepted, GROWTH * h, h / GROWTH**2)
