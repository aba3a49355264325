"""The closed loop's right-hand side (31)-(43) as a pure tensor function of the state and the gains.

:func:`rhs` is :meth:`vanet.control.law.Controller.rhs` written for one
:class:`~vanet.kernels.control_structure.ControlStructure` (the plant and points of
:mod:`vanet.kernels.control_plant`):

.. math::  δ = Σ_i J_v^{iT} W^i (X_v^{i*} − X_v^i)                                   (33)
           θ̈ = M⁻¹ (δ − n μ ∂Q/∂θ − B θ̇ − h + τ_stops)                            (27), (31)-(32)
           q̇ = −α |δ| / Q (scaled) or μ̇ / γ'(q), μ̇ = −α |δ| / Q (as printed)           (42)
           Ḋ = θ̇ᵀ B θ̇ − n Q μ̇ + the stops' dissipation                               (39)

with μ = γ_max σ(q) (40)-(41) and M⁻¹ by an unrolled Cholesky factorisation
(:mod:`vanet.kernels.unrolled`). Everything that varies between runs is in :class:`Gains` (one
column per column of the state); the structure's constants are Python floats. :func:`rest_probe` is the
simulation's rest test at a state. The batch is the last axis of every tensor
(:mod:`vanet.kernels.control_plant`).
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vanet.kernels.control_chain import chain_kinematics, chain_plant
from vanet.kernels.control_plant import (
    Kinematics,
    constant,
    planar_kinematics,
    planar_plant,
    stops,
)
from vanet.kernels.control_structure import ControlStructure
from vanet.kernels.unrolled import cholesky_solve


class Gains(NamedTuple):
    """What varies between the runs of one structure, the batch (N) last as in every kernel.

    Attributes:
        targets: (n, l, N) X_v^{i*} [m].
        weights: (n, l, N) diagonals of W^i [N/m].
        damping: (m, N) the diagonal of B = Σ_i B^i [N m s/rad].
        gamma_max: (N,) γ_max.
        alpha: (N,) α of (42).
        theta0: (m, N) θ(0) of the potential Q2 [rad].
    """

    targets: torch.Tensor
    weights: torch.Tensor
    damping: torch.Tensor
    gamma_max: torch.Tensor
    alpha: torch.Tensor
    theta0: torch.Tensor


def kinematics(s: ControlStructure, theta: torch.Tensor) -> Kinematics:
    """The subsystems' points and Jacobians, and the plant's frames, at θ (m, N)."""
    return planar_kinematics(s, theta) if s.plant == "planar" else chain_kinematics(s, theta)


def plant(
    s: ControlStructure, frames: tuple, dtheta: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """M (m, m, N) and h (m, N) at the frames of :func:`kinematics` and θ̇ (m, N)."""
    if s.plant == "planar":
        return planar_plant(s, frames, dtheta)
    return chain_plant(s, frames, dtheta)


def delta(kin: Kinematics, gains: Gains) -> torch.Tensor:
    """δ = Σ_i J_v^{iT} W^i (X_v^{i*} − X_v^i) (33), (m, N)."""
    force = gains.weights * (gains.targets - kin.points)  # (n, l, N)
    return (kin.jacobian * force[:, :, None]).sum((0, 1))


def _manipulability(joints: torch.Tensor, m: int) -> tuple[torch.Tensor, torch.Tensor]:
    """The manipulability w = √det(J Jᵀ) of the end-effector (N,) and ∂w/∂θ (m, N).

    ∂w/∂θ is :meth:`vanet.control.potentials.Manipulability.gradient`'s closed form, with
    d_j = X − P_{j−1}, c_ij = d_i × d_j and G_ij = d_i · d_j; ``joints`` (m + 1, 2, N).
    """
    d = joints[-1:] - joints[:-1]  # (m, 2, N)
    jx, jy = -d[:, 1], d[:, 0]  # the end-effector's Jacobian, columns turned by 90 degrees
    det = (jx * jx).sum(0) * (jy * jy).sum(0) - (jx * jy).sum(0) ** 2
    g = (d[:, None] * d[None]).sum(-2)  # (m, m, N)
    c = d[:, None, 0] * d[None, :, 1] - d[:, None, 1] * d[None, :, 0]
    i, j, k = (range(m),) * 3
    inner = [[[float(a < q <= b) for q in k] for b in j] for a in i]  # (i, j, k)
    outer = [[[float(a < b < q) for q in k] for b in j] for a in i]
    inner_t, outer_t = constant(inner, d), constant(outer, d)
    gt = g.transpose(0, 1)  # [k, i] -> [i, k]
    dw = (
        ((c * g)[:, :, None] * inner_t).sum((0, 1))
        + (c[:, :, None] * outer_t * gt[:, None]).sum((0, 1))
        - (c[:, :, None] * (inner_t + outer_t) * gt[None]).sum((0, 1))
    )
    w = (0.5 * (c * c).sum((0, 1))).sqrt()  # c is antisymmetric: Σ_{i<j} = ½ Σ_{i,j}
    return det.clamp_min(0.0).sqrt(), -dw / w


def potential(
    s: ControlStructure, theta: torch.Tensor, kin: Kinematics, gains: Gains
) -> tuple[torch.Tensor, torch.Tensor | None]:
    """Q(θ) (N,) and ∂Q/∂θ (m, N) (None for the constant Q1, whose term is skipped)."""
    if s.potential == "constant":
        return torch.full_like(theta[0], s.epsilon), None
    if s.potential == "joint-displacement":
        diff = gains.theta0 - theta
        return 0.5 * (diff * diff).sum(0) + s.epsilon, theta - gains.theta0
    w, grad = _manipulability(kin.frames[1], s.m)
    return s.bound + s.epsilon - w, grad


def rhs(s: ControlStructure, y: torch.Tensor, gains: Gains) -> torch.Tensor:
    """ẏ = (θ̇, θ̈, q̇, Ḋ) of the closed loop: ``(2m + 2, N) -> (2m + 2, N)`` (module docstring)."""
    m, n = s.m, s.n
    theta, dtheta, q = y[:m], y[m : 2 * m], y[2 * m]
    kin = kinematics(s, theta)
    mass, coriolis = plant(s, kin.frames, dtheta)
    d = delta(kin, gains)
    mu = gains.gamma_max * torch.sigmoid(q)
    pot, grad = potential(s, theta, kin, gains)
    friction = gains.damping * dtheta  # B θ̇
    net = d - friction - coriolis
    if grad is not None:
        net = net - n * mu * grad
    norm = (d * d).sum(0).sqrt()
    slope = mu * (1 - mu / gains.gamma_max)
    if s.scaled:  # a = α γ'(q)
        dq = -gains.alpha * norm / pot
        dmu = slope * dq
    else:  # a = α
        dmu = -gains.alpha * norm / pot
        dq = dmu / slope
    dissipation = (friction * dtheta).sum(0) - n * pot * dmu
    contact = stops(s, theta, dtheta)
    if contact is not None:
        net, dissipation = net + contact[0], dissipation + contact[1]
    ddtheta = cholesky_solve(mass, net)
    return torch.cat((dtheta, ddtheta, torch.stack((dq, dissipation), 0)), 0)


def rest_probe(
    s: ControlStructure, y: torch.Tensor, gains: Gains
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """At states y (2m + 2, N): max |θ̇_j|, |δ| and the last point's distance to its target, each (N,)."""
    m = s.m
    kin = kinematics(s, y[:m])
    d = delta(kin, gains)
    gap = kin.points[-1] - gains.targets[-1]
    return y[m : 2 * m].abs().amax(0), (d * d).sum(0).sqrt(), (gap * gap).sum(0).sqrt()


__all__ = ["Gains", "delta", "kinematics", "plant", "potential", "rest_probe", "rhs"]
