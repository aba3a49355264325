r"""The priority composition of the subsystems' pulls (``solver.composition: priority``; beyond the paper).

The paper composes the subsystems by a weighted sum, p = Σ_k λ^k δ^k + [θ(0) − θ] (4): its
equilibrium is a compromise in which every preference (a ``hold`` or ``base`` planner) and the
posture term pull against each other, so a held point stays off its target by ∝ 1/(λ w) even
where the goal would let it stay exactly (``docs/redundancy.md``). The priority composition keeps
the paper's subsystems, their δ^k (12) and the sums they exchange, and orders them in three
levels: the required subsystems (goals) first, the preferences second, the posture term last.
Each level acts in what the levels above leave free:

.. math::
    q_ℓ = ḡ' \sum_{k ∈ ℓ} λ^k δ^k, \quad K_ℓ = ḡ' \Big(\sum_{k ∈ ℓ} λ^k J^{kT} W^k J^k\Big) ḡ',
    \quad q_3 = ḡ' [θ(0) − θ], \quad K_3 = ḡ'^2,

    Π_1 = (I + K_1/ε_1)^{-1}, \quad Π_{12} = (I + K_1/ε_1 + K_2/ε_2)^{-1}, \quad
    ε_ℓ = ε \, \mathrm{tr}(K_ℓ)/m,

    du/ds = η (q_1 + Π_1 q_2 + Π_{12} q_3), \qquad dλ^k/ds = 0,

in the input units' coordinates u (ḡ' = the output function's slope (24), zero for a fixed joint
(26)), so that the motion θ̇ = ḡ' u̇ of a lower level leaves the higher levels' points where they
are to first order: Π_1 is the damped projector onto the null space of the required points'
Jacobians (K_1's), Π_12 onto that of every point's. ε (:data:`DAMPING`) damps each projector
relative to its own level's scale: directions where a level's Jacobian has singular values below
√ε of its typical ones count as free (a singularity-robust priority, as Chiaverini 1997).

Equilibrium (q̃ = 0, exact projectors): the components of q̃ in the three mutually orthogonal
subspaces vanish separately, so q_1 = 0 (the required points at their targets), Π_1 q_2 = 0 (the
preferences at their constrained optimum: no motion that keeps the required points lowers
Σ λ^k E^k of the preferences) and Π_12 q_3 = 0 (the posture closest to θ(0) among those) — the
lexicographic optimum, reached where the paper's composition leaves a compromise.

What replaces the paper's Lyapunov function: V (9) does not decrease along this flow (a lower
level may raise it). A step is accepted where the local error is within the path tolerance (as in
the paper's composition) and the *merit* does not increase: the largest required point's error,
floored at half the goal tolerance (so that the required points may wander within half their
tolerance while the lower levels move). The merit is what the trajectory's ``V`` records in this
mode. The gain is A = 1 (the pulls themselves set the speed: the inverse-distance schedule makes a
goal's pull constant, Sec. III-C.2), and the multipliers stay at λ(0) (their law (6) makes the
paper's penalties exact as Σ E → 0; here the projection does that).

The verdicts are the paper's (:mod:`vanet.generation.stop_rule`) with the composed pull in place of
p: at rest when |q̃| falls below 1/√``trap_gain`` of |q_1| + |q_2| + |q_3| (the scale-free Â of the
paper's composition) or the step collapses; held by the joint limits when some moving joint's
output-function slope has vanished (cos u < :data:`AT_LIMIT`) while a required point is off.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

#: ε of the projectors' damping, relative to each level's mean eigenvalue (tr K_ℓ / m).
DAMPING = 1e-10
#: A moving joint whose cos u is below this sits at a limit of the output function (24).
AT_LIMIT = 1e-3
#: At rest when the composed field's Gauss-Newton step would move no point farther than this
#: fraction of the goal tolerance ``tol``.
REST = 0.1
#: The merit's tie-break [m per unit of Σ λ^k E^k]: the preferences' energy, so small a term that
#: it decides only between states whose required points are all within half the tolerance.
TIE = 1e-9


class Verdicts(NamedTuple):
    """What the step and the verdict need beyond the slope (B elements).

    Attributes:
        stiff: (B, m, m) the Gauss-Newton ∂u̇/∂u of the composed field.
        at_rest: (B,) bool: its Gauss-Newton step would move no point by :data:`REST` ``tol``.
        blocked: (B,) bool: a moving joint at a limit while a required point is off.
        size: (B,) |du/ds| / η (recorded as ``delta``).
        E: (B, n) weighted squared errors (7).
        error: (B, n) each point's distance from its target in its weighted coordinates [m].
    """

    stiff: torch.Tensor
    at_rest: torch.Tensor
    blocked: torch.Tensor
    size: torch.Tensor
    E: torch.Tensor
    error: torch.Tensor


class Composed(NamedTuple):
    """The priority composition at one state (B elements).

    Attributes:
        ydot: (B, m + n_local) (du/ds, dΛ/ds = 0).
        merit: (B,) the acceptance merit (recorded as ``V``).
        sum_e: (B,) Σ_k E^k.
        verdicts: The rest of a full evaluation (None for a step's proposal).
    """

    ydot: torch.Tensor
    merit: torch.Tensor
    sum_e: torch.Tensor
    verdicts: Verdicts | None = None


def _projector(k: torch.Tensor, eye: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """K/ε with ε = DAMPING tr(K)/m (0 where K = 0), for (B, m, m) K: and the scale ε (B,)."""
    m = k.shape[-1]
    eps = DAMPING * k.diagonal(dim1=-2, dim2=-1).sum(-1) / m
    safe = torch.where(eps > 0, eps, torch.ones_like(eps))
    return torch.where((eps > 0)[:, None, None], k / safe[:, None, None], 0 * eye), eps


def compose(motion, y, kins, theta0, free, plans, full: bool) -> Composed:
    """The priority composition at state y = (u, Λ) (``full``: every field, else the slope's).

    Args:
        motion: The :class:`~vanet.generation.flow.Motion` (holders, output function, solver,
            exchange).
        y: (B, m + n_local) input-unit states and the held subsystems' multipliers.
        kins: Each holder's kinematics at θ = ḡ(u).
        theta0: (B, m) θ(0).
        free: (B, m) 1 for the joints that move, 0 for the fixed ones (26).
        plans: Each holder's (targets, weights), (B, n_h, l) each.
        full: Every field (else ydot, merit and sum_e: what a step's proposal needs).
    """
    opt = motion.solver
    m = theta0.shape[-1]
    u, lam = y[:, :m], y[:, m:]
    parts = []
    for g, kin, sl, (targets, weights) in zip(motion.groups, kins, motion.slices, plans):
        req = g.required.to(device=y.device, dtype=y.dtype)  # (n_h,)
        first = g.contribution(kin, lam[:, sl] * req, targets, weights)
        second = g.contribution(kin, lam[:, sl] * (1 - req), targets, weights)
        parts.append((first, second))
    width = parts[0][0].sums.shape[-1]
    sums, energy, error = motion.exchange.sum_and_gather(
        [torch.cat((a.sums, b.sums), -1) for a, b in parts],
        [a.E for a, _ in parts],
        [a.error for a, _ in parts],
    )
    one, two = sums[:, :width], sums[:, width:]
    sum_e = one[:, 2 * m]
    theta = motion.output(u)
    slope = motion.output.slope(u)
    scaled = slope * free  # ḡ' with the fixed joints' ḡ'_j = 0 (26)
    eye = motion.eye(m, y)

    def level(block: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        q = scaled * block[:, :m]
        gn = block[:, 2 * m + 2 :].reshape(-1, m, m)
        return q, scaled[:, :, None] * gn * scaled[:, None, :]

    q1, k1 = level(one)
    q2, k2 = level(two)
    q3 = scaled * (theta0 - theta)
    r1, _ = _projector(k1, eye)
    r2, _ = _projector(k2, eye)
    lu1 = torch.linalg.lu_factor_ex(eye + r1)[:2]
    lu12 = torch.linalg.lu_factor_ex(eye + r1 + r2)[:2]
    p2 = torch.linalg.lu_solve(*lu1, q2[..., None])[..., 0]  # Π_1 q_2
    p3 = torch.linalg.lu_solve(*lu12, q3[..., None])[..., 0]  # Π_12 q_3
    composed = q1 + p2 + p3
    ydot = torch.cat((composed, torch.zeros_like(lam)), -1)
    if opt.eta != 1.0:
        ydot = opt.eta * ydot
    required = motion.exchange.gather([g.required[None] for g in motion.groups])[0]
    required = required.to(error.device)
    if not bool(required.any()):
        required = torch.ones_like(required)
    worst = torch.where(required, error, torch.zeros_like(error)).amax(-1)
    preferred = (torch.where(required, torch.zeros_like(energy), energy) * lam).sum(-1)
    merit = worst.clamp_min(0.5 * opt.tol) + TIE * preferred
    if not full:
        return Composed(ydot, merit, sum_e)
    # Gauss-Newton of the composed field: each level's block restricted to where it acts.
    proj1 = torch.linalg.lu_solve(*lu1, eye.expand_as(k1))
    proj12 = torch.linalg.lu_solve(*lu12, eye.expand_as(k1))
    k3 = torch.diag_embed(scaled * scaled)
    gauss_newton = k1 + proj1 @ k2 @ proj1 + proj12 @ k3 @ proj12
    stiff = -(opt.eta * gauss_newton)
    size = torch.linalg.vector_norm(composed, dim=-1)
    # At rest: the Gauss-Newton step of the composed field, which points at its equilibrium,
    # would move no point by more than REST of the goal tolerance.
    ridge = 1e-12 * gauss_newton.diagonal(dim1=-2, dim2=-1).sum(-1).clamp_min(1e-300)
    newton = torch.linalg.solve(gauss_newton + ridge[:, None, None] * eye, composed)
    moved = [
        torch.linalg.vector_norm(kin.jacobian @ (scaled * newton)[:, None, :, None], dim=-2)
        for kin in kins
    ]
    reach = motion.exchange.gather([mv[..., 0] for mv in moved]).amax(-1)
    at_rest = reach <= REST * opt.tol
    at_limit = ((torch.cos(u).abs() < AT_LIMIT) & (free > 0)).any(-1)
    off = (torch.where(required, error, torch.zeros_like(error)) > opt.tol).any(-1)
    return Composed(
        ydot, merit, sum_e, Verdicts(stiff, at_rest, at_limit & off, size, energy, error)
    )
