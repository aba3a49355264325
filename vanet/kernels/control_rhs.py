"""The closed loop's right-hand side (31)-(43) as a pure tensor function of the state and the gains.

:func:`rhs` is :meth:`vanet.control.law.Controller.rhs` written entry by entry for one
:class:`~vanet.kernels.control_structure.ControlStructure` (the plant and points of
:mod:`vanet.kernels.control_plant`):

.. math::  δ = Σ_i J_v^{iT} W^i (X_v^{i*} − X_v^i)                                   (33)
           θ̈ = M⁻¹ (δ − n μ ∂Q/∂θ − B θ̇ − h + τ_stops)                            (27), (31)-(32)
           q̇ = −α |δ| / Q (scaled) or μ̇ / γ'(q), μ̇ = −α |δ| / Q (as printed)           (42)
           Ḋ = θ̇ᵀ B θ̇ − n Q μ̇ + the stops' dissipation                               (39)

with μ = γ_max σ(q) (40)-(41) and M⁻¹ by an unrolled Cholesky factorisation. Everything that
varies between runs is in :class:`Gains` (one row per row of the state); the structure's
constants are Python floats. :func:`rest_probe` is the simulation's rest test at a state.
"""

from __future__ import annotations

from typing import NamedTuple

import torch

from vanet.kernels import folding as fo
from vanet.kernels.control_plant import Kinematics, kinematics, plant, stops
from vanet.kernels.control_structure import ControlStructure
from vanet.kernels.unrolled import Columns, cholesky_solve


class Gains(NamedTuple):
    """What varies between the runs of one structure, one row per row of the state (N).

    Attributes:
        targets: (N, n, l) X_v^{i*} [m].
        weights: (N, n, l) diagonals of W^i [N/m].
        damping: (N, m) the diagonal of B = Σ_i B^i [N m s/rad].
        gamma_max: (N,) γ_max.
        alpha: (N,) α of (42).
        theta0: (N, m) θ(0) of the potential Q2 [rad].
    """

    targets: torch.Tensor
    weights: torch.Tensor
    damping: torch.Tensor
    gamma_max: torch.Tensor
    alpha: torch.Tensor
    theta0: torch.Tensor

    def repeated(self, times: int) -> Gains:
        """Every row ``times`` times in a row (the rows of a Jacobian by differences)."""
        return Gains(*(g.repeat_interleave(times, 0) for g in self))


def delta(s: ControlStructure, kin: Kinematics, gains: Gains) -> list[fo.Entry]:
    """δ = Σ_i J_v^{iT} W^i (X_v^{i*} − X_v^i) (33), m entries."""
    terms: list[list[fo.Entry]] = [[] for _ in range(s.m)]
    for i, (x, jac) in enumerate(zip(kin.points, kin.jacobian)):
        for c in range(s.l):
            force = gains.weights[:, i, c] * fo.sub(gains.targets[:, i, c], x[c])
            for j in range(s.m):
                terms[j].append(fo.mul(jac[c][j], force))
    return [fo.add(*t) for t in terms]


def _norm(v: list[fo.Entry], like: torch.Tensor) -> torch.Tensor:
    return fo.tensor(fo.add(*(fo.mul(x, x) for x in v)), like).sqrt()


def _manipulability(s: ControlStructure, joints: list[fo.Vector], like: torch.Tensor):
    """The manipulability w = √det(J Jᵀ) of the end-effector and ∂w/∂θ (the closed form of Manipulability.gradient)."""
    m = s.m
    d = [fo.vsub(joints[-1], joints[j]) for j in range(m)]  # joint j+1 to the end-effector
    jx, jy = [fo.neg(v[1]) for v in d], [v[0] for v in d]
    xx, yy, xy = fo.dot(jx, jx), fo.dot(jy, jy), fo.dot(jx, jy)
    det = fo.tensor(fo.sub(fo.mul(xx, yy), fo.mul(xy, xy)), like)
    w_det = det.clamp_min(0.0).sqrt()
    g = [[fo.dot(d[i], d[j]) for j in range(m)] for i in range(m)]
    c = [
        [fo.sub(fo.mul(d[i][0], d[j][1]), fo.mul(d[i][1], d[j][0])) for j in range(m)]
        for i in range(m)
    ]
    dw = []
    for k in range(m):
        terms = []
        for i in range(m):
            for j in range(m):
                inner, outer = i < k <= j, i < j < k
                if inner:
                    terms.append(fo.mul(c[i][j], g[i][j]))
                if outer:
                    terms.append(fo.mul(c[i][j], g[k][i]))
                if inner or outer:
                    terms.append(fo.neg(fo.mul(c[i][j], g[k][j])))
        dw.append(fo.add(*terms))
    w = fo.tensor(fo.mul(0.5, fo.add(*(fo.mul(x, x) for row in c for x in row))), like).sqrt()
    return w_det, [fo.neg(x) / w for x in dw]


def potential(
    s: ControlStructure, theta: Columns, kin: Kinematics, gains: Gains
) -> tuple[torch.Tensor, list[fo.Entry] | None]:
    """Q(θ) (N,) and ∂Q/∂θ (m entries; None for the constant Q1, whose term is skipped)."""
    like = theta[0]
    if s.potential == "constant":
        return torch.full_like(like, s.epsilon), None
    if s.potential == "joint-displacement":
        diff = [gains.theta0[:, j] - theta[j] for j in range(s.m)]
        value = fo.tensor(fo.mul(0.5, fo.add(*(x * x for x in diff))), like) + s.epsilon
        return value, [theta[j] - gains.theta0[:, j] for j in range(s.m)]
    w, grad = _manipulability(s, kin.frames[1], like)
    return s.bound + s.epsilon - w, grad


def rhs(s: ControlStructure, y: torch.Tensor, gains: Gains) -> torch.Tensor:
    """ẏ = (θ̇, θ̈, q̇, Ḋ) of the closed loop: ``(N, 2m + 2) -> (N, 2m + 2)`` (module docstring)."""
    m, n = s.m, s.n
    theta, dtheta, q = list(y[:, :m].unbind(-1)), list(y[:, m : 2 * m].unbind(-1)), y[:, 2 * m]
    kin = kinematics(s, theta)
    mass, coriolis = plant(s, kin.frames, dtheta)
    d = delta(s, kin, gains)
    mu = gains.gamma_max * torch.sigmoid(q)
    pot, grad = potential(s, theta, kin, gains)
    friction = [gains.damping[:, j] * dtheta[j] for j in range(m)]
    net = [fo.sub(fo.sub(d[j], friction[j]), coriolis[j]) for j in range(m)]
    if grad is not None:
        pull = n * mu
        net = [fo.sub(net[j], fo.mul(pull, grad[j])) for j in range(m)]
    norm = _norm(d, q)
    slope = mu * (1 - mu / gains.gamma_max)
    if s.scaled:  # a = α γ'(q)
        dq = -gains.alpha * norm / pot
        dmu = slope * dq
    else:  # a = α
        dmu = -gains.alpha * norm / pot
        dq = dmu / slope
    dissipation = fo.tensor(fo.add(*(f * v for f, v in zip(friction, dtheta))), q) - n * pot * dmu
    contact = stops(s, theta, dtheta)
    if contact is not None:
        net = [fo.add(net[j], contact[0][j]) for j in range(m)]
        dissipation = dissipation + contact[1]
    full = [[fo.tensor(x, q) for x in row] for row in mass]
    ddtheta = cholesky_solve(full, [fo.tensor(x, q) for x in net])
    return torch.stack([*dtheta, *ddtheta, dq, dissipation], -1)


def rest_probe(
    s: ControlStructure, y: torch.Tensor, gains: Gains
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """At a state: max |θ̇_j| (N,), |δ| (N,) and the last point's distance to its target (N,)."""
    m = s.m
    theta = list(y[:, :m].unbind(-1))
    kin = kinematics(s, theta)
    norm = _norm(delta(s, kin, gains), y[:, 0])
    last = kin.points[-1]
    gap = [fo.sub(last[c], gains.targets[:, -1, c]) for c in range(s.l)]
    return y[:, m : 2 * m].abs().amax(-1), norm, _norm(gap, y[:, 0])


__all__ = ["Gains", "delta", "potential", "rest_probe", "rhs"]
