r"""The priority composition of the subsystems' pulls (``solver.composition: priority``; beyond the paper).

The paper composes the subsystems by a weighted sum, p = Σ_k λ^k δ^k + [θ(0) − θ] (4): its
equilibrium is a compromise in which every preference (a ``hold`` or ``base`` planner) and the
posture term pull against each other, so a held point stays off its target by ∝ 1/(λ w) even
where the goal would let it stay exactly (``docs/redundancy.md``). The priority composition keeps
the paper's subsystems, their δ^k (12) and the sums they exchange, and orders them in four
levels (:func:`levels`): the keep-off subsystems (virtual end-points of a potential-field planner
without a goal, which only push away from obstacles) first, the required subsystems (goals)
second, the preferences third, the posture term last. Each level acts in what the levels above
leave free:

.. math::
    q_ℓ = ḡ' \sum_{k ∈ ℓ} λ^k δ^k, \quad K_ℓ = ḡ' \Big(\sum_{k ∈ ℓ} λ^k J^{kT} W^k J^k\Big) ḡ',
    \quad q_3 = ḡ' [θ(0) − θ], \quad K_3 = ḡ'^2,

    Π_{<ℓ} = \Big(I + \sum_{j<ℓ} K_j/ε_j\Big)^{-1}, \quad ε_j = ε \, \mathrm{tr}(K_j)/m,

    du/ds = η \Big(q_0 + \sum_{ℓ=1}^{3} Π_{<ℓ} q_ℓ\Big), \qquad dλ^k/ds = 0,

in the input units' coordinates u (ḡ' = the output function's slope (24), zero for a fixed joint
(26)), so that the motion θ̇ = ḡ' u̇ of a lower level leaves the higher levels' points where they
are to first order: Π_{<ℓ} is the damped projector onto the null space of the Jacobians of every
level above ℓ. The keep-off level's block K_0 is restricted to each point's pull direction n
(λ^k W^k (J^{kT} n)(J^{kT} n)^T, :func:`_normal_block`): what it holds is the point's distance
from the obstacle, so the lower levels may move the point across its pull but not toward the
obstacle (a point outside every obstacle's influence pulls by 0 and blocks nothing). ε
(:data:`DAMPING`) damps each projector relative to its own level's scale: directions where a
level's Jacobian has singular values below √ε of its typical ones count as free (a
singularity-robust priority, as Chiaverini 1997).

Equilibrium (q̃ = 0, exact projectors, no keep-off pull): the components of q̃ in the mutually
orthogonal subspaces vanish separately, so q_1 = 0 (the required points at their targets),
Π_{<2} q_2 = 0 (the preferences at their constrained optimum: no motion that keeps the required
points lowers Σ λ^k E^k of the preferences) and Π_{<3} q_3 = 0 (the posture closest to θ(0) among
those) — the lexicographic optimum, reached where the paper's composition leaves a compromise.

With ``solver.required_direction: least-squares`` (ours) the required level's pull is its
damped least-squares direction q_1 ← κ (K_1 + μ I)^{-1} q_1 (κ = tr K_1/m, :func:`least_squares`),
with the matching stiffness κ (K_1 + μ I)^{-1} K_1 in the step and the rest verdict (the
projectors keep K_1: what the level holds does not change). The gradient δ turns the base joint
most and sweeps the end-effector round the base on an arc; the least-squares direction moves it
straight toward its target, the path of the classic methods. It vanishes where q_1 does, so the
equilibria are those above.

What replaces the paper's Lyapunov function: V (9) does not decrease along this flow (a lower
level may raise it). A step is accepted where the local error is within the path tolerance (as in
the paper's composition) and the *merit* does not increase: the largest required point's error,
floored at half the goal tolerance (so that the required points may wander within half their
tolerance while the lower levels move), plus :data:`TIE` times the preferences' Σ λ^k E^k once
every required point is within half the tolerance. Where keep-off subsystems are present the
error term is also capped at the tolerance: around an obstacle a required point may have to
recede from its goal before it can reach it, so there only the keep-off level and the local
error decide. The merit is what the trajectory's ``V`` records in this mode. The gain is A = 1
(the pulls themselves set the speed: the inverse-distance schedule makes a goal's pull constant,
Sec. III-C.2), and the multipliers stay at λ(0) (their law (6) makes the paper's penalties exact
as Σ E → 0; here the projection does that).

The verdicts (:mod:`vanet.generation.stop_rule`): at rest when the Gauss-Newton step of the
composed field, which points at its equilibrium, would move no point farther than :data:`REST`
of the goal tolerance, or when the step collapses; held by the joint limits when some moving
joint's output-function slope has vanished (cos u < :data:`AT_LIMIT`) while a required point is
off. At rest with every required point within the tolerance is ``converged``; at rest short of it
is ``stationary`` (or ``local_minimum`` when held by the limits), never ``converged``.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

#: ε of the projectors' damping, relative to each level's mean eigenvalue (tr K_ℓ / m).
DAMPING = 1e-10
#: μ of the required level's damped least-squares direction (``required_direction:
#: least-squares``), relative to its mean eigenvalue: singular values below 0.1 of the typical
#: one are damped (as in Wampler 1986; Nakamura & Hanafusa 1986).
LEAST_SQUARES_DAMPING = 1e-2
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


def _scaled(k: torch.Tensor, eye: torch.Tensor) -> torch.Tensor:
    """K/ε with ε = DAMPING tr(K)/m (0 where K = 0), for (B, m, m) K."""
    m = k.shape[-1]
    eps = DAMPING * k.diagonal(dim1=-2, dim2=-1).sum(-1) / m
    safe = torch.where(eps > 0, eps, torch.ones_like(eps))
    return torch.where((eps > 0)[:, None, None], k / safe[:, None, None], 0 * eye)


def least_squares(
    q: torch.Tensor, k: torch.Tensor, eye: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """A level's pull ``q`` (B, m) turned into its damped least-squares direction, and its stiffness.

    With K = ``k`` (B, m, m) the level's Gauss-Newton block, κ = tr(K)/m its mean eigenvalue and
    μ = :data:`LEAST_SQUARES_DAMPING` κ:

        d = κ (K + μ I)^{-1} q,     ∂d/∂u ≈ −κ (K + μ I)^{-1} K,

    so that J d ∝ the weighted errors for a full-rank J (the points move straight toward their
    targets, to first order) at the gradient's speed where K is isotropic (K = κ I:
    d = q / (1 + :data:`LEAST_SQUARES_DAMPING`)), and the implicit step's Newton limit,
    (κ (K + μ I)^{-1} K)^{-1} d = K^{-1} q, is the gradient field's own. Where K = 0, (0, 0).
    """
    m = q.shape[-1]
    kappa = k.diagonal(dim1=-2, dim2=-1).sum(-1) / m
    safe = torch.where(kappa > 0, kappa, torch.ones_like(kappa))
    shifted = k + (LEAST_SQUARES_DAMPING * safe)[:, None, None] * eye
    both = torch.linalg.solve(shifted, torch.cat((q[..., None], k), -1))
    gain = torch.where(kappa > 0, kappa, torch.zeros_like(kappa))[:, None, None]
    return (gain * both[..., :1])[..., 0], gain * both[..., 1:]


def levels(group) -> torch.Tensor:
    """(n_h,) each subsystem's level: 0 keeps off obstacles, 1 required, 2 a preference."""
    return torch.tensor(
        [0 if pl.avoids else (1 if pl.required else 2) for pl in group.planners], dtype=torch.long
    )


def _normal_block(group, kin, lam, targets, weights, mask) -> torch.Tensor:
    """Σ_k λ^k δ^k δ^kᵀ / (2 E^k) over the masked subsystems, (B, m, m): λ^k W^k (J^kᵀ n)(J^kᵀ n)ᵀ.

    For a point pulled along a unit vector n with isotropic W this is its Gauss-Newton block
    restricted to the pull's direction: a lower level may move the point across its pull, not
    along it (the distance to an obstacle, not the point, is what a keep-off subsystem holds).
    """
    e = targets - kin.points  # (B, n_h, l)
    we = weights * e
    delta = torch.einsum("bklm,bkl->bkm", kin.jacobian, we)  # δ^k, (B, n_h, m)
    energy = 0.5 * (we * e).sum(-1)
    scale = torch.where(energy > 0, lam * mask / (2 * energy.clamp_min(1e-300)), 0.0)
    return torch.einsum("bk,bkm,bkn->bmn", scale, delta, delta)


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
    blocks, energies, errors = [], [], []
    for g, kin, sl, (targets, weights) in zip(motion.groups, kins, motion.slices, plans):
        lv = levels(g).to(y.device)
        mine = []
        for ell in range(3):
            mask = (lv == ell).to(y.dtype)
            part = g.contribution(kin, lam[:, sl] * mask, targets, weights)
            mine.append(part.sums)
        mask0 = (lv == 0).to(y.dtype)
        normal = _normal_block(g, kin, lam[:, sl], targets, weights, mask0)
        blocks.append(torch.cat((*mine, normal.flatten(1)), -1))
        energies.append(part.E)
        errors.append(part.error)
    sums, energy, error = motion.exchange.sum_and_gather(blocks, energies, errors)
    width = (sums.shape[-1] - m * m) // 3
    theta = motion.output(u)
    scaled = motion.output.slope(u) * free  # ḡ' with the fixed joints' ḡ'_j = 0 (26)
    eye = motion.eye(m, y)
    sandwich = scaled[:, :, None] * scaled[:, None, :]
    pulls, gns = [], []
    for ell in range(3):
        block = sums[:, ell * width : (ell + 1) * width]
        pulls.append(scaled * block[:, :m])
        gn = sums[:, 3 * width :] if ell == 0 else block[:, 2 * m + 2 :]
        gns.append(sandwich * gn.reshape(-1, m, m))
    pulls.append(scaled * (theta0 - theta))  # the posture term, last
    gns.append(torch.diag_embed(scaled * scaled))
    stiffness = list(gns)  # each level's Gauss-Newton ∂u̇/∂u (the projectors use gns)
    if opt.required_direction == "least-squares":
        pulls[1], stiffness[1] = least_squares(pulls[1], gns[1], eye)
    sum_e = sums[:, 2 * m]
    # Π_<ℓ = (I + Σ_{j<ℓ} K_j/ε_j)^{-1}: each level in what the levels above leave free.
    composed = pulls[0]
    above = torch.zeros_like(eye.expand_as(gns[0]))
    projectors = []
    for ell in range(1, 4):
        above = above + _scaled(gns[ell - 1], eye)
        lu = torch.linalg.lu_factor_ex(eye + above)[:2]
        composed = composed + torch.linalg.lu_solve(*lu, pulls[ell][..., None])[..., 0]
        projectors.append(lu)
    ydot = torch.cat((composed, torch.zeros_like(lam)), -1)
    if opt.eta != 1.0:
        ydot = opt.eta * ydot
    gathered = motion.exchange.gather([levels(g)[None] for g in motion.groups])[0]
    gathered = gathered.to(error.device)
    required = gathered == 1
    if not bool(required.any()):
        required = gathered >= 1
    worst = torch.where(required, error, torch.zeros_like(error)).amax(-1)
    preferred = (torch.where(gathered == 2, energy, torch.zeros_like(energy)) * lam).sum(-1)
    if bool((gathered == 0).any()):  # around obstacles a required point may have to recede
        merit = worst.clamp(0.5 * opt.tol, opt.tol)
    else:
        merit = worst.clamp_min(0.5 * opt.tol)
    merit = merit + TIE * preferred * (worst <= 0.5 * opt.tol)
    if not full:
        return Composed(ydot, merit, sum_e)
    # Gauss-Newton of the composed field: each level's block restricted to where it acts.
    gauss_newton = gns[0]
    for ell in range(1, 4):
        proj = torch.linalg.lu_solve(*projectors[ell - 1], eye.expand_as(gns[0]))
        gauss_newton = gauss_newton + proj @ stiffness[ell] @ proj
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
