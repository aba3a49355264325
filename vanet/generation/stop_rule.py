r"""When a batch element's motion ends, and with which status: one pure function of tensors.

The paper's convergence trajectory ends at the equilibrium of the whole system: V (9) "decreases
monotonically until |δ| = 0" (Sec. III-B). With ``solver.stop: rest`` (the default) an element
ends there, at the first of

1. *every* subsystem at its target within ``tol``, preferences (``hold``, ``base``) included: Σ_k E^k
   → 0, so λ → ∞ by (6) and |δ| → 0, the paper's end (Sec. III-A: "when the denominator of (6)
   approaches zero, the Lagrangian multiplier goes to infinity");
2. V's stationary point at the current Λ, reached in finite s: A → ∞ (the scale-free Â above
   ``trap_gain``) or a step that collapses below ``min_step`` (docs/generation.md §3); p small there
   is a balance of the pulls and the posture term, p held by ḡ' → 0 at the joint limits is a trap;
3. δ ≈ 0 against Σ_k E^k (|δ| <= ``stationary_tol`` Σ_k E^k: no joint motion lowers E to first
   order, a point stretched toward a goal out of reach);

or at the cap, ``max_steps`` accepted steps. The status then says where it rests: ``converged``
(every *required* point within ``tol``), ``stationary`` (at rest short of a required target,
case 2 with p small or case 3), ``local_minimum`` (case 2 with p held by the limits) or
``max_steps`` (the cap came first). What is not followed: in case 1 the set of postures that keep
every point at its target is left free, and the flow would go on moving along it toward the
posture nearest θ(0) as λ → ∞; the steps cannot follow that motion at a reasonable cost
(docs/generation.md §3, "Where a run ends").

``solver.stop: goal`` is vanet's early stop (the rule of earlier versions, kept as an option): an
element ends as soon as every required point is within ``tol`` (``converged``), whatever the other
subsystems and the posture term still do; the other verdicts are the same.

Either way the first s at which every required point is within ``tol`` is recorded
(:attr:`vanet.generation.Trajectory.arrival`).
"""

from __future__ import annotations

import torch

from vanet.generation.solver import CODES, Status

#: Status codes (indices of :data:`vanet.generation.solver.CODES`).
CONVERGED, STATIONARY, TRAP, LIMIT = (
    CODES.index(st)
    for st in (Status.CONVERGED, Status.STATIONARY, Status.LOCAL_MINIMUM, Status.MAX_STEPS)
)
#: The stop rules of ``solver.stop``.
STOPS = ("rest", "goal")


def verdict(
    error: torch.Tensor,
    optional: torch.Tensor,
    delta: torch.Tensor,
    sum_e: torch.Tensor,
    at_rest: torch.Tensor,
    blocked: torch.Tensor,
    steps: torch.Tensor,
    h: torch.Tensor,
    s: torch.Tensor,
    *,
    stop: str,
    tol: float,
    stationary_tol: float,
    min_step: float,
    eta: float,
    max_steps: int,
) -> tuple[torch.Tensor, torch.Tensor]:
    """The status code each element would end with now (-1: keep going), and who has arrived.

    Args:
        error: (B, n) each point's distance from its target in its weighted coordinates [m].
        optional: (n,) the points that need not reach their targets (preferences).
        delta: (B,) |δ|.
        sum_e: (B,) Σ_k E^k.
        at_rest: (B,) Â above the trap threshold (A → ∞).
        blocked: (B,) the free part of p is not small (held by the limits).
        steps: (B,) accepted steps so far.
        h: (B,) the next step size (0 before the first step).
        s: (B,) the time variable.
        stop: ``rest`` or ``goal`` (:data:`STOPS`).
        tol: Goal tolerance [m].
        stationary_tol: δ ≈ 0 when |δ| <= ``stationary_tol`` Σ_k E^k.
        min_step: A step η h below ``min_step`` (1 + η s) means the flow is at rest.
        eta: η of (4) and (6).
        max_steps: The cap on accepted steps.

    Returns:
        ``(code, arrived)``: (B,) status codes (-1 where the element goes on) and (B,) booleans,
        every required point within ``tol`` at this state.
    """
    arrived = ((error <= tol) | optional).all(-1)
    zero = delta <= stationary_tol * sum_e  # δ ≈ 0: A → 0
    eta_h, eta_s = (h, s) if eta == 1.0 else (eta * h, eta * s)
    stuck = (h > 0) & (eta_h < min_step * (1 + eta_s))
    rest = at_rest | stuck  # A → ∞ (or the step collapses): V cannot decrease
    code = torch.where(steps >= max_steps, LIMIT, -1)
    code = torch.where(rest & blocked, TRAP, code)
    if stop == "goal":  # later tests win: converged over stationary over a trap over the cap
        code = torch.where((rest & ~blocked) | zero, STATIONARY, code)
        return torch.where(arrived, CONVERGED, code), arrived
    every = (error <= tol).all(-1)  # Σ E^k → 0: λ → ∞ (6), |δ| → 0
    code = torch.where((rest & ~blocked) | zero | every, STATIONARY, code)
    at_target = arrived & (code != LIMIT) & (code >= 0)
    return torch.where(at_target, CONVERGED, code), arrived
